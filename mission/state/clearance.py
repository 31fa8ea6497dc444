"""How far the drone must keep from the ropes now: the cage's rope margin, the stand-off to hold and the speed
to approach at, from the gusts, the drone's tilt and the pose estimate's uncertainty.

All three are distances in front of the rope plane (camera to rope axis), from the mission's own numbers:

- the cage's *rope margin*: ``safety.cage.rope_margin_m`` plus the distance the drone needs to stop from
  its speed towards the ropes (``REACTION_S``, then braking at ``BRAKE_SHARE`` of the tilt's sideways
  authority, g tan(``drone.max_tilt_deg``); the rest is left to the gusts);
- the *hold stand-off*: the stage's stand-off, widened until the gusts' excursion
  (``GustEstimate.excursion_m``) and the position's uncertainty fit between it and the rope margin;
- the *approach speed*: the speed towards the ropes from which the drone still stops before the rope
  margin, whatever the gusts push.

And one distance along the row: where a row is wider than the view at the stand-off, how far from its middle
the camera aims for an end rope to be in view (``row_end_aim_m``): the climb films one end, the descent the other.

When the stand-off the gusts need no longer fits within ``safety.cage.fix_within_m`` (beyond it no sighting
corrects the position), the drone cannot hold off the ropes in these gusts: the Turbulence failsafe lands it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from mission.load import mission_file
from mission.state.gusts import GustEstimate
from mission.state.pose import PoseEstimate

if TYPE_CHECKING:
    from mission.load.mission_file import Mission

GRAVITY_M_S2 = 9.81
REACTION_S = 0.15
"""From a position that calls for braking to the thrust tilted against it: a tick, a frame, the attitude loop."""
BRAKE_SHARE = 0.5
"""Share of the tilt's sideways authority the margins count on for braking."""
POSITION_SIGMAS = 3.0
MAX_UNCERTAINTY_M = 0.05
"""The position's uncertainty widens the stand-off by at most this: a blind spell must not push the drone off
the ropes it needs to see again."""
HOLD_SLACK_M = 0.02
"""The hold stand-off keeps this much beyond the margin and the gusts' excursion, so holding does not trip the cage."""
FIX_SLACK_M = mission_file.FIX_SLACK_M
"""The hold stand-off keeps this much inside ``safety.cage.fix_within_m``, where sightings are fixes."""
MAX_APPROACH_M_S = 0.2
"""The fastest the drone closes on the ropes, however much room it has."""
END_ROPE_BEARING_DEG = 25.0
"""Bearing off the camera's axis out to which a pass aimed along a wide row keeps the end rope's axis, and within
which it keeps the row's middle: inside the 30 degrees within which the default set trusts its diameters, with
room for the gusts' sway (5 cm at 30 cm turns a rope's bearing by 9 degrees); at most ``END_ROPE_VIEW_SHARE``
of the half view through a narrower lens."""
END_ROPE_VIEW_SHARE = 0.75
"""Share of the view's half-width (as a tangent) past which no pass puts a rope's axis it aims to film."""


def row_end_aim_m(mission: "Mission", standoff_m: float) -> float:
    """How far from the rope row's middle, along it, a pass aims the camera at ``standoff_m`` (the climb towards
    rope 1, the descent towards the last rope): far enough for the end rope's axis to lie within
    ``END_ROPE_BEARING_DEG`` of the camera's axis, never so far that the row's middle lies beyond it; 0 for a
    row that fits centred."""
    ropes = mission.ropes
    half_row_m = (ropes.count - 1) * ropes.spacing_mm / 2000
    reach_tan = min(math.tan(math.radians(END_ROPE_BEARING_DEG)),
                    END_ROPE_VIEW_SHARE * math.tan(math.radians(mission.drone.camera.hfov_deg) / 2))
    reach_m = standoff_m * reach_tan
    return min(reach_m, max(0.0, half_row_m - reach_m))


class Clearance:
    """The flight's distances to keep from the ropes, from the mission, the pose estimate and the gust estimate."""

    def __init__(self, mission: "Mission", pose: PoseEstimate, gusts: GustEstimate) -> None:
        self.mission = mission
        self.pose = pose
        self.gusts = gusts
        self.authority_m_s2 = GRAVITY_M_S2 * math.tan(math.radians(mission.drone.max_tilt_deg))
        """The sideways acceleration the autopilot can command: g tan(max tilt)."""

    def distance_to_ropes_m(self) -> float:
        """The camera's distance to the rope plane, along the drone's heading, by the pose estimate."""
        return self.pose.rope_group_body_m()[0]

    def stopping_m(self, speed_m_s: float) -> float:
        """How far the drone travels before it stops from ``speed_m_s``."""
        speed_m_s = max(0.0, speed_m_s)
        return speed_m_s * REACTION_S + speed_m_s**2 / (2 * BRAKE_SHARE * self.authority_m_s2)

    def rope_margin_m(self, towards_ropes_m_s: float) -> float:
        """The cage's distance to keep in front of the rope plane, moving at ``towards_ropes_m_s`` towards it."""
        return self.mission.safety.cage.rope_margin_m + self.stopping_m(towards_ropes_m_s)

    def gust_standoff_m(self) -> float:
        """The closest stand-off the gusts allow: the rope margin plus their excursion, and some slack."""
        return self.mission.safety.cage.rope_margin_m + self.gusts.excursion_m() + HOLD_SLACK_M

    def largest_holdable_standoff_m(self) -> float:
        """The farthest stand-off at which sightings still correct the position."""
        return self.mission.safety.cage.fix_within_m - FIX_SLACK_M

    def whole_row_standoff_m(self) -> float | None:
        """The stand-off from which the camera sees the whole rope row and a spacing of wall beyond each end (its
        ends number the ropes when the pose cannot), or None when that is beyond where sightings correct the
        position."""
        ropes = self.mission.ropes
        half_view = math.tan(math.radians(self.mission.drone.camera.hfov_deg) / 2)
        needed_m = (ropes.count + 1) * ropes.spacing_mm / 1000 / 2 / half_view
        return needed_m if needed_m <= self.largest_holdable_standoff_m() else None

    def hold_standoff_m(self, standoff_m: float) -> float:
        """The stand-off to hold instead of ``standoff_m``: wider when the gusts (and the position's uncertainty)
        need the room, but never beyond where sightings still correct the position."""
        uncertainty_m = min(MAX_UNCERTAINTY_M, POSITION_SIGMAS * self.pose.position_sigma_m())
        needed_m = self.gust_standoff_m() + uncertainty_m
        return max(standoff_m, min(needed_m, self.largest_holdable_standoff_m()))

    def cannot_hold(self) -> bool:
        """True when the gusts, measured long enough to judge, need a stand-off the sightings cannot correct."""
        return self.gusts.settled() and self.gust_standoff_m() > self.largest_holdable_standoff_m()

    def approach_limit_m_s(self) -> float:
        """The speed towards the ropes from which the drone stops before the rope margin, gusts allowed for."""
        room_m = self.distance_to_ropes_m() - self.mission.safety.cage.rope_margin_m - self.gusts.excursion_m()
        if room_m <= 0:
            return 0.0
        braking_m_s2 = BRAKE_SHARE * self.authority_m_s2
        reacting_m_s2 = braking_m_s2 * REACTION_S
        speed_m_s = -reacting_m_s2 + math.sqrt(reacting_m_s2**2 + 2 * braking_m_s2 * room_m)  # room = v t + v^2 / 2a
        return min(MAX_APPROACH_M_S, speed_m_s)
