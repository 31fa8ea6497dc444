"""The flight behaviours: take off, acquire the rope, track it upward, search for it, land, and the
failsafes' actions (hold, back off into the cage).

Each is a py_trees behaviour that reads the latest telemetry and perception from the blackboard, asks for
at most one command per tick by putting it on the blackboard (the executive clips it to the mission's limits,
sends it and records it), and never blocks. Time comes from the flight's clock. Landing commands are asked
for every tick: a command lost on a failing link is sent again. Positions come from the flight's one pose
estimate (``ctx.pose``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import py_trees
from py_trees.common import Access, Status

from mission.state.cage import CageBox
from mission.state.clearance import row_end_aim_m
from mission.tree.context import BLACKBOARD_COMMAND, BLACKBOARD_PERCEPTION, BLACKBOARD_TELEMETRY, FlightContext
from mission.state.pose import body_to_frame, frame_to_body
from mission.types import Command, PerceptionResult, Telemetry

LAND_HANDOVER_HEIGHT_M = 0.3
"""Below this height a descent hands over to the drone's own landing."""
CAGE_GAIN_PER_S = 1.0
"""Speed per metre of distance to the point the drone steers to inside the cage."""
CAGE_OVERSHOOT_M = 0.03
"""A back-off aims this far beyond the hysteresis, so that it ends."""
GUST_BACK_OFF_SIGMAS = 3.0
"""A back-off from a wall may go this many gust RMS velocities fast: faster than most gusts push."""
TAKEOFF_GAIN_PER_S = 2.0
"""Speed asked for per metre between the pose and the take-off spot while climbing to the hover height."""


def clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class FlightBehaviour(py_trees.behaviour.Behaviour):
    """Base: gives a behaviour the flight context, read access to telemetry and perception, and ``command()``."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name)
        self.ctx = ctx
        self.blackboard = self.attach_blackboard_client(name=name)
        self.blackboard.register_key(BLACKBOARD_TELEMETRY, access=Access.READ)
        self.blackboard.register_key(BLACKBOARD_PERCEPTION, access=Access.READ)
        self.blackboard.register_key(BLACKBOARD_COMMAND, access=Access.WRITE)

    @property
    def telemetry(self) -> Telemetry:
        return self.blackboard.get(BLACKBOARD_TELEMETRY)

    @property
    def perception(self) -> PerceptionResult | None:
        return self.blackboard.get(BLACKBOARD_PERCEPTION) if self.blackboard.exists(BLACKBOARD_PERCEPTION) else None

    def command(self, command: Command) -> None:
        """Ask for ``command`` this tick (the latest asked for in a tick is the one sent)."""
        self.blackboard.set(BLACKBOARD_COMMAND, command)

    def rope_seen_within_s(self, seconds: float) -> bool:
        """True if the rope was in sight at some time in the last ``seconds``."""
        seen = self.ctx.state.rope_last_seen_s
        return seen is not None and self.ctx.clock.now() - seen <= seconds

    def towards_ropes_m_s(self) -> float:
        """The drone's speed towards the rope plane: the telemetry's velocity less the learned bias."""
        t, pose = self.telemetry, self.ctx.pose
        velocity_xy_m_s = body_to_frame(pose.yaw_rad, t.velocity_forward_m_s - pose.bias_m_s[0], t.velocity_right_m_s - pose.bias_m_s[1])
        return float(velocity_xy_m_s[1])

    def cage_now(self) -> CageBox:
        """The cage, its rope margin widened by the distance the drone needs to stop from its speed towards the ropes."""
        margin_m = self.ctx.clearance.rope_margin_m(self.towards_ropes_m_s())
        return self.ctx.cage.widened(margin_m - self.ctx.mission.safety.cage.rope_margin_m)

    def contained_command_m_s(self, inset_m: float) -> tuple[float, float]:
        """Body (forward, right) setpoint that holds the drone where it is in the shaft (the learned velocity
        bias cancelled) or, if it is not ``inset_m`` inside the cage, takes it back in: away from the ropes
        at up to the horizontal speed limit, from a wall at the cage's back-off speed, or faster when the
        gusts push harder than that (``GUST_BACK_OFF_SIGMAS`` times their RMS)."""
        here_m = self.ctx.pose.xy_m
        error_m = self.cage_now().nearest_point_inside_m(here_m, inset_m) - here_m
        velocity_m_s = CAGE_GAIN_PER_S * error_m
        drone, cage = self.ctx.mission.drone, self.ctx.mission.safety.cage
        away_from_ropes = frame_to_body(self.ctx.pose.yaw_rad, error_m)[0] < -1e-3
        gust_m_s = min(drone.max_horizontal_m_s, GUST_BACK_OFF_SIGMAS * self.ctx.gusts.rms_m_s())
        limit_m_s = drone.max_horizontal_m_s if away_from_ropes else max(cage.back_off_m_s, gust_m_s)
        speed_m_s = float(np.linalg.norm(velocity_m_s))
        if speed_m_s > limit_m_s:
            velocity_m_s *= limit_m_s / speed_m_s
        elif 1e-6 < speed_m_s < gust_m_s:  # a slow return would lose to the gusts
            velocity_m_s *= gust_m_s / speed_m_s
        return self.ctx.pose.command_for_m_s(velocity_m_s)

    def rope_fix(self) -> PerceptionResult | None:
        """The latest perception if it has the rope in sight and is fresh (within two camera periods)."""
        p = self.perception
        fresh_s = 2.0 / self.ctx.mission.drone.camera.fps
        if p is None or not p.rope_in_sight or self.ctx.clock.now() - p.time_s > fresh_s:
            return None
        return p


class TakeOff(FlightBehaviour):
    """Arm and climb to the hover height over the take-off spot. Fails at once if the drone refuses for good,
    and if it is not flying within the timeout (a drone that says it is not ready yet is waited for until then)."""

    def __init__(self, name: str, ctx: FlightContext, height_m: float, timeout_s: float) -> None:
        super().__init__(name, ctx)
        self.height_m = height_m
        self.timeout_s = timeout_s
        self._start_s = 0.0
        self._asked = False

    def initialise(self) -> None:
        self._start_s = self.ctx.clock.now()
        self._asked = False
        self.ctx.state.took_off(self._start_s)
        self.ctx.event("take-off")

    def update(self) -> Status:
        t = self.telemetry
        if t.flying and t.height_m >= 0.9 * self.height_m:
            self.feedback_message = f"at {t.height_m:.2f} m"
            return Status.SUCCESS
        refusal = t.refusal if self._asked else None  # a refusal of an earlier take-off is not this one's
        if refusal is not None and refusal.final:
            self.feedback_message = f"refused by the drone: {refusal.reason}"
            return Status.FAILURE
        if not self._asked:
            self.command(Command.takeoff())
            self._asked = True
        elif t.flying and t.height_m < self.height_m:
            forward_m_s, right_m_s = self._back_to_the_spot_m_s()
            self.command(Command(forward_m_s, right_m_s, down_m_s=-0.4))
        if self.ctx.clock.now() - self._start_s > self.timeout_s:
            self.feedback_message = f"not airborne within {self.timeout_s:g} s" + (
                f"; the drone says it is not ready: {refusal.reason}" if refusal is not None else "")
            return Status.FAILURE
        self.feedback_message = f"waiting for the drone: {refusal.reason}" if refusal else f"climbing, {t.height_m:.2f} m"
        return Status.RUNNING

    def _back_to_the_spot_m_s(self) -> tuple[float, float]:
        """Body setpoint that keeps the drone over the take-off spot, by the pose estimate: a zero velocity
        would let every gust of the climb carry it off (issue 10: 17 cm towards the back wall in 2 s)."""
        velocity_m_s = -TAKEOFF_GAIN_PER_S * self.ctx.pose.xy_m
        speed_m_s, limit_m_s = float(np.linalg.norm(velocity_m_s)), self.ctx.mission.drone.max_horizontal_m_s
        if speed_m_s > limit_m_s:
            velocity_m_s = velocity_m_s * limit_m_s / speed_m_s
        return self.ctx.pose.command_for_m_s(velocity_m_s)


class HoldStandoff(FlightBehaviour):
    """Base for behaviours that keep the rope group centred at a stand-off distance, flying the pose estimate.

    The stand-off widens with the gusts (``ctx.clearance``), the speed towards the ropes is one the drone can
    stop from before the cage's rope margin, and the setpoint changes by at most ``ACCEL_M_S2`` (the gust
    estimate would read a sudden change the autopilot is slow to follow as a push).

    ``row_end`` films a row wider than the view one end at a time: -1 aims the camera along the row towards rope
    1's end, +1 towards the last rope's, as far as that end needs (``row_end_aim_m``, kept inside the cage's side
    walls); 0, or a row that fits, centres the group.
    """

    GAIN_PER_S = 4.0
    """Speed asked for per metre between the pose and where it should be, over a link that is not delayed."""
    DELAY_MARGIN_S = 0.18
    """The gain falls as ``DELAY_MARGIN_S / (DELAY_MARGIN_S + link age)`` over a delayed link, keeping the loop's
    phase margin near 40 degrees with the autopilot's 0.25 s response: at 4 per second over a link 0.18 s late the
    margin was 4 degrees, the hold swung at 0.5 m/s either way, and the drone, blind and never corrected, drifted
    into the wall (randomised demo shaft, seed 148)."""
    DELAYED_LINK_S = 0.02
    """A link age below this is no delay (a reading within the control period)."""
    ACCEL_M_S2 = 2.0

    def __init__(self, name: str, ctx: FlightContext, standoff_cm: float, row_end: int = 0) -> None:
        super().__init__(name, ctx)
        self.standoff_m = standoff_cm / 100
        self.row_end = row_end
        self._setpoint_m_s = np.zeros(2)

    def initialise(self) -> None:
        t, pose = self.telemetry, self.ctx.pose
        self._setpoint_m_s = np.array([t.velocity_forward_m_s, t.velocity_right_m_s]) - pose.bias_m_s

    def standoff_now_m(self) -> float:
        """The stand-off to hold now: the stage's, widened by the gusts within what sightings correct."""
        return self.ctx.clearance.hold_standoff_m(self.standoff_m)

    def aim_m(self, standoff_now_m: float | None = None) -> float:
        """How far right of the rope group's centre, along the row, the camera aims (see ``row_end``), at the
        stand-off now (``standoff_now_m``, when the caller has it already)."""
        standoff_m = self.standoff_now_m() if standoff_now_m is None else standoff_now_m
        aim_m = self.row_end * row_end_aim_m(self.ctx.mission, standoff_m)
        if not aim_m:
            return 0.0
        group_x_m, cage = float(self.ctx.pose.rope_group_xy_m[0]), self.ctx.cage
        inset_m = self.ctx.mission.safety.cage.hysteresis_m
        return min(max(aim_m, cage.x_min_m + inset_m - group_x_m), cage.x_max_m - inset_m - group_x_m)

    def errors_m(self, fix: PerceptionResult) -> tuple[float, float]:
        """(lateral error right, range error forward) of the point aimed at from where it should be, as seen."""
        assert fix.distance_cm is not None and fix.group_lateral_m is not None
        standoff_m = self.standoff_now_m()
        return fix.group_lateral_m + self.aim_m(standoff_m), fix.distance_cm / 100 - standoff_m

    def standoff_point_m(self, rope_xy_m: np.ndarray | None = None, standoff_m: float | None = None) -> np.ndarray:
        """Where the drone holds: ``standoff_m`` (default the stand-off now) in front of the point aimed at along
        the rope group (or in front of ``rope_xy_m``)."""
        pose = self.ctx.pose
        standoff_now_m = self.standoff_now_m()  # every caller needs it: for the stand-off, or for the aim
        aim_m = self.aim_m(standoff_now_m) if rope_xy_m is None else 0.0
        rope_xy_m = pose.rope_group_xy_m if rope_xy_m is None else rope_xy_m
        standoff_m = standoff_now_m if standoff_m is None else standoff_m
        return rope_xy_m - body_to_frame(pose.yaw_rad, standoff_m, 0.0) + body_to_frame(pose.yaw_rad, 0.0, aim_m)

    def hold_command(self, down_m_s: float = 0.0) -> None:
        """Steer the pose to the stand-off point in front of the rope group."""
        self.fly_towards_m(self.standoff_point_m(), down_m_s)

    def gain_per_s(self) -> float:
        """The position gain for the link as it is now (``DELAY_MARGIN_S``)."""
        age_s = self.telemetry.link_age_s
        if age_s < self.DELAYED_LINK_S:
            return self.GAIN_PER_S
        return self.GAIN_PER_S * self.DELAY_MARGIN_S / (self.DELAY_MARGIN_S + age_s)

    def fly_towards_m(self, target_m: np.ndarray, down_m_s: float = 0.0, limit_m_s: float | None = None) -> None:
        """Proportional flight of the pose to ``target_m``: within ``limit_m_s`` (default the horizontal speed
        limit), no faster towards the ropes than the drone can stop from, changing by at most ``ACCEL_M_S2``."""
        pose, drone = self.ctx.pose, self.ctx.mission.drone
        forward_m_s, right_m_s = frame_to_body(pose.yaw_rad, self.gain_per_s() * (target_m - pose.xy_m))
        wanted = np.array([min(forward_m_s, self.ctx.clearance.approach_limit_m_s()), right_m_s])
        limit_m_s = min(limit_m_s or drone.max_horizontal_m_s, drone.max_horizontal_m_s)
        speed_m_s = float(np.linalg.norm(wanted))
        if speed_m_s > limit_m_s:
            wanted *= limit_m_s / speed_m_s
        step = wanted - self._setpoint_m_s
        largest_step_m_s = self.ACCEL_M_S2 / drone.control_hz
        if float(np.linalg.norm(step)) > largest_step_m_s:
            wanted = self._setpoint_m_s + step * largest_step_m_s / float(np.linalg.norm(step))
        self._setpoint_m_s = wanted
        forward_m_s, right_m_s = pose.command_for_m_s(body_to_frame(pose.yaw_rad, float(wanted[0]), float(wanted[1])))
        self.command(Command(forward_m_s, right_m_s, down_m_s))


class AcquireRope(HoldStandoff):
    """Approach the rope group until it is centred at the stand-off distance for a few frames.

    Until the first sighting corrects the pose it creeps forward, no farther than ``approach_m`` from where
    it started (the ropes are ahead at take-off, but a torch-lit rope shows only within about 40 cm); after
    that it flies the pose to the stand-off point, the rope in sight or not.
    """

    CREEP_M_S = 0.05

    def __init__(
        self, name: str, ctx: FlightContext, standoff_cm: float, timeout_s: float, tolerance_cm: float, settle_s: float,
        approach_m: float,
    ) -> None:
        super().__init__(name, ctx, standoff_cm)
        self.timeout_s = timeout_s
        self.tolerance_m = tolerance_cm / 100
        self.settle_s = settle_s
        self.approach_m = approach_m
        self._start_s = 0.0
        self._start_xy_m = np.zeros(2)
        self._settled_since_s: float | None = None

    def initialise(self) -> None:
        super().initialise()
        self._start_s = self.ctx.clock.now()
        self._start_xy_m = self.ctx.pose.xy_m.copy()
        self._settled_since_s = None

    def _creep_forward(self) -> None:
        """Edge towards where the ropes should be, within the approach limit."""
        travelled_m = float(np.linalg.norm(self.ctx.pose.xy_m - self._start_xy_m))
        forward_m_s = self.CREEP_M_S if travelled_m < self.approach_m else 0.0
        self.command(Command(forward_m_s, 0.0, 0.0, 0.0))

    def update(self) -> Status:
        now = self.ctx.clock.now()
        if now - self._start_s > self.timeout_s:
            self.feedback_message = "rope not acquired in time"
            return Status.FAILURE
        fix = self.rope_fix()
        if fix is None:
            if self.ctx.pose.fixes:
                self.hold_command()
            else:
                self._creep_forward()
            self._settled_since_s = None
            self.feedback_message = "looking for the rope"
            return Status.RUNNING
        self.hold_command()
        lateral_m, range_m = self.errors_m(fix)
        if max(abs(lateral_m), abs(range_m)) > self.tolerance_m:
            self._settled_since_s = None
        elif self._settled_since_s is None:
            self._settled_since_s = now
        self.feedback_message = f"rope at {fix.distance_cm:.0f} cm, {lateral_m * 100:+.0f} cm"
        if self._settled_since_s is not None and now - self._settled_since_s >= self.settle_s:
            self.ctx.event(f"rope acquired at {fix.distance_cm:.0f} cm")
            return Status.SUCCESS
        return Status.RUNNING


class TrackUp(HoldStandoff):
    """Climb along the rope, holding it centred at the stand-off, to the top of the rope length.

    Fails when the rope has been out of sight for ``lost_after_s`` (the recovery searches for it).
    Climbs at full speed only while the errors are small, so the camera never outruns the rope.
    """

    def __init__(
        self, name: str, ctx: FlightContext, standoff_cm: float, climb_m_s: float, top_m: float, lost_after_s: float,
        row_end: int = 0,
    ) -> None:
        super().__init__(name, ctx, standoff_cm, row_end)
        self.climb_m_s = climb_m_s
        self.top_m = top_m
        self.lost_after_s = lost_after_s

    def update(self) -> Status:
        height_m = self.telemetry.height_m
        if height_m >= self.top_m:
            self.command(Command.hold())
            self.ctx.event(f"top of the rope reached at {height_m:.2f} m")
            self.feedback_message = "top reached"
            return Status.SUCCESS
        fix = self.rope_fix()
        if fix is None:
            self.hold_command()
            if not self.rope_seen_within_s(self.lost_after_s):
                self.ctx.event(f"rope lost at {height_m:.2f} m")
                self.feedback_message = "rope lost"
                return Status.FAILURE
            self.feedback_message = "rope out of sight, holding"
            return Status.RUNNING
        lateral_m, range_m = self.errors_m(fix)
        worst_m = max(abs(lateral_m), abs(range_m))
        climb_m_s = self.climb_m_s * max(0.0, 1.0 - worst_m / 0.08)
        self.hold_command(down_m_s=-climb_m_s)
        self.feedback_message = f"{height_m:.2f} of {self.top_m:.1f} m"
        return Status.RUNNING


class SearchRope(HoldStandoff):
    """Find the lost rope: hold the stand-off in front of where it was last seen, then widen around that point,
    then try where it was seen most (the paper's rope map).

    Both places are on the pose estimate, the one the cage checks, so the drift of a blind spell, which the
    estimate carries as the learned velocity bias, does not move the search. What the bias does unseen
    shows as the estimate's uncertainty: the rings are spaced by it (``RING_SIGMAS`` of the position's
    standard deviation across the rings, ``SWEEP_STEP_M`` at least), so after a long blackout they reach
    where the drone may have drifted to, each waypoint kept inside the cage by as much. Each waypoint is
    held for ``WAYPOINT_HOLD_S`` to look. Succeeds once the rope has been in sight for ``confirm_s``; fails
    after ``timeout_s``.

    Found again after the position grew uncertain past ``AMBIGUOUS_SPACINGS`` of the rope spacing, ropes alike in
    a row wider than the view cannot be told apart by where the pose puts them: the search first backs off to
    where the whole row is in view (``Clearance.whole_row_standoff_m``), has them numbered there with the prior as
    uncertain as the blind spell left it (``FlightContext.numbering_sigma_m``: the view's edges decide), and
    succeeds once the pose has agreed with that numbering for ``RENUMBER_S`` (or, failing that, at ``timeout_s``).
    Campaign seed 163: drifted 5.5 cm in a 6.3 s blackout (the pose's sigma 12.7 cm), its eight ropes of 5.5 cm
    spacing were numbered one off for the other 58 m of the climb, its rust and rouge reported on the neighbours.
    """

    SWEEP_STEP_M = 0.05
    RINGS = 3
    RING_SIGMAS = 2.0
    WAYPOINT_HOLD_S = 1.0
    AT_WAYPOINT_M = 0.02
    AMBIGUOUS_SPACINGS = 1 / 3
    RENUMBER_S = 2.0
    """How long in all the ropes the whole row's view numbered must agree with the pose before the climb resumes
    (a disagreement starts the count again; gusts that take the drone nearer than ``AT_STANDOFF_M`` short of the
    whole-row stand-off only pause it: in seed 140 they did every second or two, and a count that started again
    each time took 25 s)."""
    AT_STANDOFF_M = 0.03

    def __init__(self, name: str, ctx: FlightContext, standoff_cm: float, timeout_s: float, confirm_s: float = 0.3) -> None:
        super().__init__(name, ctx, standoff_cm)
        self.timeout_s = timeout_s
        self.confirm_s = confirm_s
        self._start_s = 0.0
        self._seen_since_s: float | None = None
        self._arrived_s: float | None = None
        self._centre_m = np.zeros(2)
        self._waypoints: list[tuple[float, float] | np.ndarray] = []
        self._blind_sigma_m = 0.0
        self._renumber_at_m: float | None = None
        self._agreed_s = 0.0
        self._renumber_tick_s: float | None = None

    def initialise(self) -> None:
        super().initialise()
        self._start_s = self.ctx.clock.now()
        self._seen_since_s = None
        self._arrived_s = None
        self._blind_sigma_m = 0.0
        self._renumber_at_m = None
        self._agreed_s = 0.0
        self._renumber_tick_s = None
        self._waypoints = self._plan_waypoints_m()
        self.ctx.event(f"searching for the rope ({len(self._waypoints)} waypoints around where it was last seen)")

    def _plan_waypoints_m(self) -> list[tuple[float, float] | np.ndarray]:
        """The stand-off point in front of where the rope was last seen, rings around it (sideways and back,
        never closer to the ropes; as (back, right) in ring steps, placed when flown to), then the stand-off
        point of the rope map's most seen cell."""
        rope_map = self.ctx.rope_map
        self._centre_m = self.standoff_point_m(rope_map.last_seen_xy_m)
        waypoints: list[tuple[float, float] | np.ndarray] = [(0.0, 0.0)]
        for ring in range(1, self.RINGS + 1):
            waypoints += [(ring * back, ring * right) for back, right in ((0, -1), (0, 1), (1, 0), (1, -1), (1, 1))]
        most_seen = rope_map.most_likely_rope_m()
        if most_seen is not None:
            waypoints.append(self.standoff_point_m(most_seen))
        return waypoints

    def _waypoint_m(self, waypoint: tuple[float, float] | np.ndarray) -> np.ndarray:
        """Where a waypoint is now: a ring's (back, right) steps from the centre, spaced by the pose's
        uncertainty, inside the cage by that uncertainty too (as far as the cage allows)."""
        if isinstance(waypoint, np.ndarray):
            return waypoint
        sigma_m = self.ctx.pose.position_sigma_m()
        step_m = max(self.SWEEP_STEP_M, self.RING_SIGMAS * sigma_m / self.RINGS)
        back, right = waypoint
        target_m = self._centre_m + body_to_frame(self.ctx.pose.yaw_rad, -back * step_m, right * step_m)
        inset_m = self.ctx.cage.inset_within_m(sigma_m)
        return self.cage_now().nearest_point_inside_m(target_m, inset_m) if back or right else target_m

    def update(self) -> Status:
        now = self.ctx.clock.now()
        fix = self.rope_fix()
        if fix is not None and self._renumber_at_m is None and self._numbering_ambiguous():
            self._renumber_at_m = self.ctx.clearance.whole_row_standoff_m()
            self.ctx.numbering_sigma_m = self._blind_sigma_m
            self.ctx.event(f"numbering the ropes from the row's ends: backing off to {self._renumber_at_m * 100:.0f} cm (the "
                           f"position's sigma reached {self._blind_sigma_m * 100:.1f} cm blind, the ropes are "
                           f"{self.ctx.mission.ropes.spacing_mm / 10:g} cm apart)")
        if fix is not None and self._renumber_at_m is not None:
            return self._renumber(fix, now)
        if fix is not None:
            self._seen_since_s = self._seen_since_s if self._seen_since_s is not None else now
            self.hold_command()
            if now - self._seen_since_s >= self.confirm_s:
                self.ctx.event("rope found again")
                self.feedback_message = "rope found"
                return Status.SUCCESS
            self.feedback_message = "rope in sight, confirming"
            return Status.RUNNING
        self._seen_since_s = None
        self._renumber_tick_s = None  # out of sight is no time agreed
        self._blind_sigma_m = max(self._blind_sigma_m, self.ctx.pose.position_sigma_m())
        if now - self._start_s > self.timeout_s:
            self.hold_command()
            self.ctx.event("search timed out")
            self.feedback_message = "search timed out"
            return Status.FAILURE
        self._fly_to_next_waypoint(now)
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        self.ctx.numbering_sigma_m = None  # however the search ends, the pose numbers the ropes again
        super().terminate(new_status)

    def _numbering_ambiguous(self) -> bool:
        """Whether the pose grew too uncertain while the rope was out of sight to number ropes alike, and the row's
        ends can be brought into view to do it instead (from a point inside the cage)."""
        if self.ctx.mission.ropes.count < 2 or self._blind_sigma_m <= self._ambiguous_m():
            return False
        whole_row_m = self.ctx.clearance.whole_row_standoff_m()
        if whole_row_m is None or whole_row_m <= self.standoff_now_m():
            return False
        return min(self.cage_now().clearances_m(self.standoff_point_m(standoff_m=whole_row_m)).values()) > 0

    def _ambiguous_m(self) -> float:
        """The position's error past which ropes alike may be numbered one off: ``AMBIGUOUS_SPACINGS`` of the spacing."""
        return self.AMBIGUOUS_SPACINGS * self.ctx.mission.ropes.spacing_mm / 1000

    def _renumber(self, fix: PerceptionResult, now_s: float) -> Status:
        """Hold where the whole row is in view until the ropes its ends numbered have agreed with the pose for
        ``RENUMBER_S`` (the pose follows them there: it is told to number them as the view's edges say); past the
        search's ``timeout_s``, found again as numbered by the pose."""
        assert self._renumber_at_m is not None and fix.distance_cm is not None and fix.group_lateral_m is not None
        if now_s - self._start_s > self.timeout_s:
            self.ctx.event("rope found again; the row's ends did not settle its numbering in time, numbered by the pose")
            self.ctx.numbering_sigma_m = None
            return Status.SUCCESS
        self.fly_towards_m(self.standoff_point_m(standoff_m=self._renumber_at_m), limit_m_s=0.2)
        agrees = abs(fix.group_lateral_m - self.ctx.pose.rope_group_body_m()[1]) <= self._ambiguous_m()
        whole_row_in_view = fix.distance_cm / 100 >= self._renumber_at_m - self.AT_STANDOFF_M
        step_s = 0.0 if self._renumber_tick_s is None else now_s - self._renumber_tick_s
        self._renumber_tick_s = now_s
        self._agreed_s = 0.0 if not agrees else self._agreed_s + step_s if whole_row_in_view else self._agreed_s
        if self._agreed_s < self.RENUMBER_S:
            self.feedback_message = (f"numbering the ropes from the row's ends ({fix.distance_cm:.0f} cm)" if whole_row_in_view
                                     else f"backing off to see the whole row ({fix.distance_cm:.0f} cm)")
            return Status.RUNNING
        self.ctx.event("rope found again, the ropes numbered from the row's ends")
        self.feedback_message = "rope found"
        self.ctx.numbering_sigma_m = None
        return Status.SUCCESS

    def _fly_to_next_waypoint(self, now_s: float) -> None:
        """To the current waypoint; once there, look for ``WAYPOINT_HOLD_S``, then on to the next."""
        here = self.ctx.pose.xy_m
        target = self._waypoint_m(self._waypoints[0])
        if len(self._waypoints) > 1 and np.linalg.norm(target - here) < self.AT_WAYPOINT_M:
            self._arrived_s = now_s if self._arrived_s is None else self._arrived_s
            if now_s - self._arrived_s >= self.WAYPOINT_HOLD_S:
                self._waypoints.pop(0)
                self._arrived_s = None
                target = self._waypoint_m(self._waypoints[0])
        self.fly_towards_m(target, limit_m_s=0.2)
        self.feedback_message = f"to waypoint {np.linalg.norm(target - here) * 100:.0f} cm away, {len(self._waypoints)} left"


class DescendAndLand(HoldStandoff):
    """Come straight down at the filming stand-off, flying the pose (the rope in sight or not) and kept inside
    the cage, then let the drone land itself. ``planned``: the mission's own descent, not a failsafe's.

    ``filming_m_s``: a slower speed to film at while the charge and the flight budget cover the whole descent at
    it (``DescentBudget``), and ``descent_m_s`` from the moment they no longer do, to the ground."""

    def __init__(
        self, name: str, ctx: FlightContext, reason: str | Callable[[], str], descent_m_s: float, standoff_cm: float,
        planned: bool = False, row_end: int = 0, filming_m_s: float | None = None,
    ) -> None:
        super().__init__(name, ctx, standoff_cm, row_end)
        self.reason = reason
        self.descent_m_s = descent_m_s
        self.filming_m_s = filming_m_s
        self.planned = planned
        self._landing = False
        self._hurried = False

    def initialise(self) -> None:
        super().initialise()
        self._landing = False
        self._hurried = False
        reason = self.reason() if callable(self.reason) else self.reason
        self.ctx.state.landing(reason, self.planned)
        self.ctx.event(f"descending: {reason}")

    def update(self) -> Status:
        t = self.telemetry
        if not t.flying:
            self.feedback_message = "landed"
            return Status.SUCCESS
        if t.height_m <= LAND_HANDOVER_HEIGHT_M or self._landing:
            self.command(Command.land())
            self._landing = True
            self.feedback_message = "landing"
            return Status.RUNNING
        down_m_s = self.down_m_s()
        self.fly_towards_m(self.cage_now().nearest_point_inside_m(self.standoff_point_m(), 0.0), down_m_s=down_m_s)
        self.feedback_message = f"descending at {down_m_s:.2f} m/s, {t.height_m:.2f} m"
        return Status.RUNNING

    def down_m_s(self) -> float:
        """The filming speed while the descent at it is covered, else (and from then on) ``descent_m_s``."""
        if self.filming_m_s is None or self._hurried:
            return self.descent_m_s
        t = self.telemetry
        shortfall = self.ctx.descent_budget.shortfall(t.height_m, t.battery_fraction, self.ctx.flight_time_s(), self.filming_m_s)
        if shortfall is None:
            return self.filming_m_s
        self._hurried = True
        self.ctx.event(f"descending at {self.descent_m_s:g} m/s, not the filming {self.filming_m_s:g}: {shortfall}")
        return self.descent_m_s


class BackOffAndLand(DescendAndLand):
    """The turbulence landing: back away from the rope plane as far as the gusts need, up to the middle of the
    cage's depth (as far from the rope margin as from the back wall's), and come down there."""

    def standoff_now_m(self) -> float:
        cage, pose = self.ctx.cage, self.ctx.pose
        middle_m = float(pose.rope_group_xy_m[1]) - (cage.y_min_m + cage.y_max_m) / 2
        return max(self.standoff_m, min(middle_m, self.ctx.clearance.gust_standoff_m()))


class LandNow(FlightBehaviour):
    """Land where the drone is, at once (critical battery, lost link)."""

    def __init__(self, name: str, ctx: FlightContext, reason: str) -> None:
        super().__init__(name, ctx)
        self.reason = reason

    def initialise(self) -> None:
        self.ctx.state.landing(self.reason)
        self.ctx.event(f"landing now: {self.reason}")

    def update(self) -> Status:
        if self.telemetry.flying:
            self.command(Command.land())
            self.feedback_message = f"landing, {self.telemetry.height_m:.2f} m"
            return Status.RUNNING
        self.feedback_message = "landed"
        return Status.SUCCESS


class Hold(FlightBehaviour):
    """Hold position with a zero setpoint, every tick (the link-loss hold: no estimate is fresh enough to steer by)."""

    def update(self) -> Status:
        self.command(Command.hold())
        self.feedback_message = f"holding, link {self.telemetry.link_age_s:.1f} s old"
        return Status.RUNNING


class HandsOff(FlightBehaviour):
    """Ask the drone for nothing while something else has taken control of it (a pilot, the autopilot's own mode)."""

    def update(self) -> Status:
        takeover = self.telemetry.takeover
        self.feedback_message = f"hands off: the vehicle is in {takeover.mode}" if takeover else "hands off"
        return Status.RUNNING


class BackOffIntoCage(FlightBehaviour):
    """Fly back inside the cage, past its hysteresis, holding the height: from the rope plane at up to the
    horizontal speed limit, from a wall at the cage's back-off speed."""

    def update(self) -> Status:
        inset_m = min(self.ctx.mission.safety.cage.hysteresis_m + CAGE_OVERSHOOT_M, self.ctx.cage.deepest_inset_m())
        forward_m_s, right_m_s = self.contained_command_m_s(inset_m)
        self.command(Command(forward_m_s, right_m_s, 0.0, 0.0))
        bound, clearance_m = self.cage_now().nearest_bound(self.ctx.pose.xy_m)
        self.feedback_message = f"{clearance_m:+.2f} m inside the {bound} margin"
        return Status.RUNNING


class MarkMissionComplete(FlightBehaviour):
    """Records that the mission's own stages all succeeded (the report's "complete" outcome)."""

    def update(self) -> Status:
        self.ctx.state.stages_completed()
        return Status.SUCCESS
