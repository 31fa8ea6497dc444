"""The pose estimate: where the drone is in the shaft, the one estimate the rope map, the cage, the search
and the stages all steer by.

Two horizontal frames: the take-off frame (metres, origin at the take-off spot, x to the right and y forward
as the camera looked at take-off) and the body frame (forward and right as the drone faces now). Yaw is
clockwise seen from above, from the take-off heading.

A Kalman filter on (x, y, bias forward, bias right): dead reckoning of the telemetry's body velocity less the
learned bias of that velocity, corrected by rope sightings. A sighting puts the drone at a known place,
because the ropes hang still where the technician said (``building.takeoff``). Pure dead reckoning drifts
tens of centimetres in half a minute, and its bias is the autopilot's own, so the drone drifts blind exactly
where the integration cannot see it; the bias learned in sight carries the estimate through a blind spell.

Sightings are not all alike:

- one frame's sighting moves nothing: each correction is the median of the last ``MEDIAN_OF`` sightings'
  disagreements with the estimate, so one misread frame (a dim torch reads a rope at 63 cm as 20) is outvoted;
- a median that disagrees by more than ``GATE_SIGMA`` standard deviations is rejected; when the medians
  keep disagreeing alike for ``RELOCALISE_S`` the estimate was wrong (the bias changed while the drone was
  blind) and jumps to them;
- beyond ``safety.cage.fix_within_m`` (where the distance model is not trusted), or with a range the distance
  plugin itself knows to worse than ``TRUSTED_RANGE_SIGMA``, a sighting counts little and never teaches the
  bias: a far rope misread short, alike frame after frame, must not move the drone, yet a wrong estimate must
  not keep the drone out of the trusted range for good either.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from typing import TYPE_CHECKING

import numpy as np

from mission.types import Telemetry

if TYPE_CHECKING:
    from mission.load.mission_file import Mission


def body_to_frame(yaw_rad: float, forward: float, right: float) -> np.ndarray:
    """A body-frame (forward, right) vector in the take-off frame."""
    sin_yaw, cos_yaw = math.sin(yaw_rad), math.cos(yaw_rad)
    return np.array([forward * sin_yaw + right * cos_yaw, forward * cos_yaw - right * sin_yaw])


def frame_to_body(yaw_rad: float, xy: np.ndarray) -> tuple[float, float]:
    """A take-off-frame vector as body-frame (forward, right) components."""
    sin_yaw, cos_yaw = math.sin(yaw_rad), math.cos(yaw_rad)
    return float(xy[0] * sin_yaw + xy[1] * cos_yaw), float(xy[0] * cos_yaw - xy[1] * sin_yaw)


PLACEMENT_M = 0.03
"""How well the technician's placement of the drone is known, before any sighting (one sigma)."""
BIAS_PRIOR_M_S = 0.02
"""Spread of the velocity estimate's bias before any sighting (optical flow: a few cm/s)."""
POSITION_NOISE_M_S = 0.01
"""White velocity error the dead reckoning integrates (telemetry noise, motion the velocity misses)."""
BIAS_DRIFT_M_S_PER_ROOT_S = 0.01
"""How fast the bias may wander."""
SAMPLE_VALID_S = 0.2
"""How long one velocity reading stands for the motion: a gap in the telemetry longer than this (a frozen link)
is dead-reckoned only this far; the rest of the gap is motion nobody measured."""
GAP_DRIFT_M_S = 0.1
"""Speed, one sigma, of the motion nobody measured during a telemetry gap (gusts against the autopilot's hold)."""
RANGE_NOISE_M = 0.01
RANGE_NOISE_PER_M = 0.04
UNTRUSTED_RANGE_NOISE_PER_M = 0.5
TRUSTED_RANGE_SIGMA = 0.08
"""Loosest range (relative standard deviation, as the distance plugin states it) that may teach the bias: a lone
thin rope 0.6 m away, ranged from its blurred width, read 25 % short frame after frame, and a filter that took
those for fixes learnt a 9 cm/s bias and flew the drone into the back wall (randomised demo shaft, seed 43)."""
LATERAL_NOISE_M = 0.008
LATERAL_NOISE_PER_M = 0.02
MEDIAN_OF = 5
MEDIAN_WINDOW_S = 0.6
"""Sightings older than this take no part in a median."""
OVERLAP = MEDIAN_OF / 2
"""Each sighting takes part in several medians: its noise is counted this many times over."""
GATE_SIGMA = 3.5
RELOCALISE_S = 1.5
RELOCALISE_SPREAD_M = 0.03
"""Rejected medians this close to one another for ``RELOCALISE_S`` move the estimate to them."""
HISTORY_S = 0.5
"""How far back the estimate is kept, to compare a sighting with the estimate at its frame's time."""


class PoseEstimate:
    """Position (take-off frame, m) and velocity-estimate bias (body forward, right; m/s), with their covariance."""

    def __init__(self, rope_group_xy_m: tuple[float, float], fix_within_m: float) -> None:
        self.rope_group_xy_m = np.array(rope_group_xy_m, dtype=float)
        self.fix_within_m = fix_within_m
        self.state = np.zeros(4)
        """(x, y, bias forward, bias right)."""
        self.covariance = np.diag([PLACEMENT_M**2, PLACEMENT_M**2, BIAS_PRIOR_M_S**2, BIAS_PRIOR_M_S**2])
        self.yaw_rad = 0.0
        self.fixes = 0
        """Corrections applied so far (relocalisations included)."""
        self.rejected = 0
        """Medians the gate turned away."""
        self.last_fix_s: float | None = None
        self._last_time_s: float | None = None
        self._gap_variance_m2 = 0.0
        """Variance of unmeasured motion already added for the current telemetry gap (``_widen_to``)."""
        self._travelled_m = np.zeros(2)
        """Dead reckoning summed since the start: the estimate at an earlier time is the estimate now, less what
        was travelled since."""
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._recent: list[tuple[float, np.ndarray, float, float]] = []
        """The latest sightings: (frame time, disagreement with the estimate then, distance, its stated sigma)."""
        self._disagreeing: list[tuple[float, np.ndarray]] = []
        """Rejected medians since the last accepted one: (time, median)."""

    @classmethod
    def from_mission(cls, mission: "Mission") -> "PoseEstimate":
        """An estimate that knows where the technician placed the drone in front of the ropes."""
        takeoff = mission.building.takeoff
        return cls((-takeoff.offset_m, takeoff.distance_m), mission.safety.cage.fix_within_m)

    @property
    def xy_m(self) -> np.ndarray:
        """Where the drone is, in the take-off frame."""
        return self.state[:2]

    @xy_m.setter
    def xy_m(self, xy_m: np.ndarray) -> None:
        self.state[:2] = xy_m

    @property
    def bias_m_s(self) -> np.ndarray:
        """The learned (forward, right) bias of the telemetry's body velocity."""
        return self.state[2:]

    def position_sigma_m(self) -> float:
        """The position's uncertainty: its larger standard deviation."""
        return float(math.sqrt(max(np.linalg.eigvalsh(self.covariance[:2, :2]))))

    def integrate_telemetry(self, telemetry: Telemetry) -> None:
        """Dead-reckon to the telemetry's time; a snapshot no newer than the last (a frozen or delayed link) adds nothing."""
        self.yaw_rad = telemetry.yaw_rad
        if self._last_time_s is not None and telemetry.time_s <= self._last_time_s:
            return
        if self._last_time_s is not None:
            self._predict(telemetry.time_s - self._last_time_s, telemetry)
        self._last_time_s = telemetry.time_s
        self._history.append((telemetry.time_s, self._travelled_m.copy()))
        while telemetry.time_s - self._history[0][0] > HISTORY_S:
            self._history.popleft()

    def _predict(self, dt_s: float, telemetry: Telemetry) -> None:
        """Dead-reckon ``dt_s`` on the telemetry's velocity. Over a gap longer than ``SAMPLE_VALID_S`` the reading
        stands for its last ``SAMPLE_VALID_S`` only: multiplied over a 3 s frozen link, one gust's velocity put the
        estimate 0.47 m past the rope plane margin and the cage backed the drone into the back wall. The unmeasured
        rest of the gap widens the estimate by ``GAP_DRIFT_M_S``, so the sightings after it are let in."""
        rotation = self._body_to_frame_matrix()
        measured_m_s = np.array([telemetry.velocity_forward_m_s, telemetry.velocity_right_m_s])
        measured_s = min(dt_s, SAMPLE_VALID_S)
        step_m = measured_s * rotation @ (measured_m_s - self.state[2:])
        self.state[:2] += step_m
        self._travelled_m += step_m
        transition = np.eye(4)
        transition[:2, 2:] = -measured_s * rotation
        unmeasured_m = GAP_DRIFT_M_S * (dt_s - measured_s)
        gap_variance_m2 = max(0.0, unmeasured_m**2 - self._gap_variance_m2)  # less what sightings in the gap added
        self._gap_variance_m2 = 0.0
        noise = np.diag([POSITION_NOISE_M_S**2 * dt_s + gap_variance_m2] * 2 + [BIAS_DRIFT_M_S_PER_ROOT_S**2 * dt_s] * 2)
        self.covariance = transition @ self.covariance @ transition.T + noise

    def _body_to_frame_matrix(self) -> np.ndarray:
        return np.column_stack([body_to_frame(self.yaw_rad, 1.0, 0.0), body_to_frame(self.yaw_rad, 0.0, 1.0)])

    def sighted_xy_m(self, distance_m: float, group_lateral_m: float) -> np.ndarray:
        """Where a sighting of the rope group, ``distance_m`` ahead and centred ``group_lateral_m`` right of the
        camera, puts the drone."""
        return self.rope_group_xy_m - body_to_frame(self.yaw_rad, distance_m, group_lateral_m)

    def observe_rope(self, distance_m: float, group_lateral_m: float, time_s: float, sigma_m: float | None = None) -> bool:
        """Take a sighting from the frame of ``time_s`` (``sigma_m``: the range's uncertainty as the distance plugin
        states it, None if it does not); True when it corrected the estimate."""
        dead_reckoned = self._dead_reckoned_to(time_s)
        if not dead_reckoned:
            self._widen_to(time_s)
        disagreement = self.sighted_xy_m(distance_m, group_lateral_m) - self._estimate_at(time_s)
        self._recent = [s for s in self._recent if time_s - s[0] <= MEDIAN_WINDOW_S][-(MEDIAN_OF - 1):]
        self._recent.append((time_s, disagreement, distance_m, 0.0 if sigma_m is None else sigma_m))
        if len(self._recent) < (MEDIAN_OF + 1) // 2:
            return False
        # medians of a handful: statistics' costs a fiftieth of numpy's, and gives the same values
        median = np.array([statistics.median(axis) for axis in zip(*(d for _t, d, _r, _s in self._recent))])
        distance_m = float(statistics.median(r for _t, _d, r, _s in self._recent))
        trusted = self._trusted(distance_m, float(statistics.median(s for _t, _d, _r, s in self._recent)))
        measured = self._sighting_covariance(distance_m, group_lateral_m, trusted)
        innovation_cov = self.covariance[:2, :2] + measured
        if float(median @ np.linalg.solve(innovation_cov, median)) > GATE_SIGMA**2:
            self.rejected += 1
            return trusted and self._relocalise_if_lost(time_s, median)
        self._disagreeing.clear()
        gain = self.covariance[:, :2] @ np.linalg.inv(innovation_cov)
        if not trusted or not dead_reckoned:
            gain[2:] = 0.0  # an untrusted range, or motion nobody measured, never teaches the bias
        self._correct(gain @ median, gain, measured, time_s)
        return True

    def _dead_reckoned_to(self, time_s: float) -> bool:
        """Whether the telemetry has carried the estimate to a frame taken at ``time_s`` (within ``SAMPLE_VALID_S``).
        Past it (a frozen link) the drone moves and the estimate does not, and a filter that took the sightings'
        growing disagreement for the velocity's bias learnt -4.5 cm/s from a 1.8 s freeze; blind in the next
        blackout it flew that bias 0.42 m into the back wall (randomised demo shaft, seed 15)."""
        return self._last_time_s is not None and time_s - self._last_time_s <= SAMPLE_VALID_S

    def _widen_to(self, time_s: float) -> None:
        """Widen the position for the motion nobody measured since the last telemetry, up to ``time_s`` (as
        ``_predict`` will for the whole gap), so that sightings in a frozen link are let in to place the drone."""
        if self._last_time_s is None:
            return
        unmeasured_m = GAP_DRIFT_M_S * max(0.0, time_s - self._last_time_s - SAMPLE_VALID_S)
        extra_m2 = unmeasured_m**2 - self._gap_variance_m2
        if extra_m2 > 0:
            self.covariance[:2, :2] += extra_m2 * np.eye(2)
            self._gap_variance_m2 += extra_m2

    def _correct(self, correction: np.ndarray, gain: np.ndarray, measured: np.ndarray, time_s: float) -> None:
        """Apply a correction (Joseph form: right for any gain) and take it out of the recent disagreements."""
        self.state += correction
        keep = np.eye(4) - gain @ np.eye(2, 4)
        self.covariance = keep @ self.covariance @ keep.T + gain @ measured @ gain.T
        self.covariance = (self.covariance + self.covariance.T) / 2
        self._recent = [(t, d - correction[:2], r, s) for t, d, r, s in self._recent]
        self.last_fix_s = time_s
        self.fixes += 1

    def _trusted(self, distance_m: float, sigma_m: float) -> bool:
        """Whether a range may teach the bias and relocalise: within ``fix_within_m``, and known to
        ``TRUSTED_RANGE_SIGMA`` by what its plugin states (0: it states nothing)."""
        return distance_m <= self.fix_within_m and sigma_m <= TRUSTED_RANGE_SIGMA * distance_m

    def _sighting_covariance(self, distance_m: float, group_lateral_m: float, trusted: bool) -> np.ndarray:
        """Covariance of one sighting's position in the take-off frame: range and lateral noise growing with the
        distance, an untrusted range (``_trusted``) barely counted."""
        per_m = RANGE_NOISE_PER_M if trusted else UNTRUSTED_RANGE_NOISE_PER_M
        range_sigma_m = RANGE_NOISE_M + per_m * distance_m
        lateral_sigma_m = (LATERAL_NOISE_M + LATERAL_NOISE_PER_M * distance_m
                           + abs(group_lateral_m) * range_sigma_m / max(distance_m, 0.05))
        rotation = self._body_to_frame_matrix()
        return OVERLAP * rotation @ np.diag([range_sigma_m**2, lateral_sigma_m**2]) @ rotation.T

    def _relocalise_if_lost(self, time_s: float, median: np.ndarray) -> bool:
        """Jump to the sightings when trusted medians have disagreed with the estimate, and agreed among
        themselves, for ``RELOCALISE_S``: the estimate is lost, not the sightings wrong."""
        self._disagreeing = [(t, m) for t, m in self._disagreeing if time_s - t <= 2 * RELOCALISE_S]
        self._disagreeing.append((time_s, median))
        medians = np.array([m for _t, m in self._disagreeing])
        if time_s - self._disagreeing[0][0] < RELOCALISE_S or float(np.max(np.std(medians, axis=0))) > RELOCALISE_SPREAD_M:
            return False
        correction = np.zeros(4)
        correction[:2] = np.median(medians, axis=0)
        self.state += correction
        self.covariance = np.diag([PLACEMENT_M**2, PLACEMENT_M**2, BIAS_PRIOR_M_S**2, BIAS_PRIOR_M_S**2])
        self._recent = [(t, d - correction[:2], r, s) for t, d, r, s in self._recent]
        self._disagreeing.clear()
        self.last_fix_s = time_s
        self.fixes += 1
        return True

    def _estimate_at(self, time_s: float) -> np.ndarray:
        """The position the estimate, as corrected now, puts the drone at ``time_s`` (a frame's exposure, up to
        a frame period before the telemetry): now, less the dead reckoning since."""
        then = [travelled for t_s, travelled in self._history if t_s <= time_s]
        if not then:
            return self.state[:2].copy()
        return self.state[:2] - (self._travelled_m - then[-1])

    def rope_group_body_m(self) -> tuple[float, float]:
        """Where the rope group is from the drone by the estimate: (ahead, to the right) as the drone faces now."""
        return frame_to_body(self.yaw_rad, self.rope_group_xy_m - self.xy_m)

    def rope_xy_m(self, distance_m: float, lateral_m: float) -> np.ndarray:
        """Where a rope seen ``distance_m`` ahead and ``lateral_m`` to the right of the camera is, in the take-off frame."""
        return self.xy_m + body_to_frame(self.yaw_rad, distance_m, lateral_m)

    def command_for_m_s(self, velocity_xy_m_s: np.ndarray) -> tuple[float, float]:
        """The body (forward, right) setpoint that moves the drone at ``velocity_xy_m_s`` despite the learned bias."""
        forward_m_s, right_m_s = frame_to_body(self.yaw_rad, velocity_xy_m_s)
        return forward_m_s + float(self.state[2]), right_m_s + float(self.state[3])
