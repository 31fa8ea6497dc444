"""Failsafe conditions the compiler places above every mission, the node that pauses the mission for
them, and the rope-lost recovery node.

Conditions return SUCCESS when their failsafe must act, FAILURE otherwise, so that a priority
selector runs the first failsafe that fires and preempts the mission below it. The landing ones
stay fired once fired (latched): a battery that recovers a little under less load must not resume
the climb. The holding ones (a stale link, the cage) release when their cause has gone, and
``PausingSelector`` then resumes the mission where it was paused.
"""

from __future__ import annotations


from py_trees.common import Status

from mission.tree.behaviours import FlightBehaviour
from mission.tree.context import FlightContext
from mission.types import Command, Takeover


class Latched(FlightBehaviour):
    """A condition that must hold for ``hold_s`` before it fires, and stays fired once it has."""

    def __init__(self, name: str, ctx: FlightContext, hold_s: float) -> None:
        super().__init__(name, ctx)
        self.hold_s = hold_s
        self.fired = False
        self._true_since_s: float | None = None

    def check(self) -> str | None:
        """The reason to act now, or None. Subclasses say when."""
        raise NotImplementedError

    def update(self) -> Status:
        if self.fired:
            return Status.SUCCESS
        reason = self.check() if self.telemetry.flying else None
        now = self.ctx.clock.now()
        if reason is None:
            self._true_since_s = None
            return Status.FAILURE
        self._true_since_s = now if self._true_since_s is None else self._true_since_s
        self.feedback_message = reason
        if now - self._true_since_s < self.hold_s:
            return Status.FAILURE
        self.fired = True
        self.ctx.state.landing(reason)
        self.ctx.event(f"failsafe: {reason}")
        return Status.SUCCESS


class BatteryCritical(Latched):
    """Fires at or below the critical charge: land where you are."""

    def check(self) -> str | None:
        pct = 100 * self.telemetry.battery_fraction
        critical = self.ctx.mission.drone.battery.critical_pct
        return f"battery critical ({pct:.1f}% <= {critical:g}%)" if pct <= critical else None


class ReturnRequired(Latched):
    """Fires when the charge left, or the flight budget, no longer covers the descent at the drone's fastest
    plus its margin (``DescentBudget``): the charge it needs is the measured drain times the descent time,
    plus the reserve, so a heavier drone or a colder battery returns earlier, not at a fixed level."""

    def check(self) -> str | None:
        t = self.telemetry
        return self.ctx.descent_budget.shortfall(
            t.height_m, t.battery_fraction, self.ctx.flight_time_s(), self.ctx.mission.drone.max_descent_m_s
        )


class Turbulence(Latched):
    """Fires when the gusts, measured long enough to judge, need a stand-off wider than sightings correct:
    the drone cannot hold off the ropes in this shaft, so it backs away from them and lands."""

    def check(self) -> str | None:
        clearance = self.ctx.clearance
        if not clearance.cannot_hold():
            return None
        # to the mm: whole centimetres printed a landing at the boundary as "a stand-off of 30 cm, beyond the 30 cm"
        return (f"turbulence: gusts of {100 * self.ctx.gusts.rms_m_s():.1f} cm/s RMS need a stand-off of "
                f"{100 * clearance.gust_standoff_m():.1f} cm, beyond the {100 * clearance.largest_holdable_standoff_m():.1f} cm "
                f"sightings correct (safety.cage.fix_within_m)")


class LinkLost(Latched):
    """Fires when the link has been older than ``safety.link.hold_after_s`` for ``land_after_s``: land now."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name, ctx, ctx.mission.safety.link.land_after_s)

    def check(self) -> str | None:
        age_s, hold_after_s = self.telemetry.link_age_s, self.ctx.mission.safety.link.hold_after_s
        if age_s <= hold_after_s:
            return None
        return f"link lost: telemetry older than {hold_after_s:g} s for {self.hold_s:g} s"


def takeover_reason(takeover: Takeover) -> str:
    """The report's words for a takeover: what the vehicle switched to, and who did it."""
    return f"the vehicle took control: {takeover.mode}, not asked by ropescout ({takeover.by})"


class TakenOverLanding(FlightBehaviour):
    """Fires when something else took control of the drone and brings it down: a landing or return mode of its
    own (its battery or ground-station failsafe), or any takeover that ended with the drone on the ground (a
    pilot who landed it). Stays fired; the action lands (a return becomes a landing where it is)."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name, ctx)
        self.fired = False

    def update(self) -> Status:
        takeover, t = self.telemetry.takeover, self.telemetry
        if not self.fired and takeover is not None and self.ctx.state.left_ground and (takeover.lands or not t.flying):
            self.fired = True
            reason = takeover_reason(takeover) + ("" if takeover.lands else ", and it is down")
            self.ctx.state.landing(reason)
            self.ctx.event(f"failsafe: {reason}")
        return Status.SUCCESS if self.fired else Status.FAILURE


class DownUnasked(FlightBehaviour):
    """Fires when the drone, after lifting off, has reported itself on the ground for ``hold_s`` with no landing
    under way: a downdraft put it on the floor and the autopilot disarmed, or the autopilot landed it of its own.
    Nothing the stages command can fly it again, so the flight ends here and the report says why (a campaign
    flight in 1 m/s^2 gusts otherwise sat disarmed on the floor for 29 minutes in Track up). Stays fired."""

    def __init__(self, name: str, ctx: FlightContext, hold_s: float) -> None:
        super().__init__(name, ctx)
        self.hold_s = hold_s
        self.fired = False
        self._down_since_s: float | None = None

    def update(self) -> Status:
        if self.fired:
            return Status.SUCCESS
        t, state, now_s = self.telemetry, self.ctx.state, self.ctx.clock.now()
        if t.flying or not state.left_ground or state.landing_reason is not None:
            self._down_since_s = None
            return Status.FAILURE
        self._down_since_s = now_s if self._down_since_s is None else self._down_since_s
        if now_s - self._down_since_s < self.hold_s:
            return Status.FAILURE
        self.fired = True
        reason = "down unasked: the drone is on the ground with no landing under way (a downdraft put it there, or its autopilot)"
        state.landing(reason)
        self.ctx.event(f"failsafe: {reason}")
        return Status.SUCCESS


class OperatorStop(FlightBehaviour):
    """Fires once the operator asked the flight to end (Ctrl-C, SIGTERM), on the ground too: then it never starts."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name, ctx)
        self.fired = False

    def update(self) -> Status:
        signal_name = self.ctx.state.stop_requested
        if signal_name is None:
            return Status.FAILURE
        if not self.fired:
            self.fired = True
            reason = f"operator stop ({signal_name})"
            self.ctx.state.landing(reason)
            self.ctx.event(f"failsafe: {reason}")
        return Status.SUCCESS


class Holding(FlightBehaviour):
    """Base of the conditions that hold the mission while their cause lasts, and release it after."""

    what = "hold"
    """What the events call the cause."""

    def __init__(self, name: str, ctx: FlightContext) -> None:
        super().__init__(name, ctx)
        self.active = False
        self._since_s = 0.0

    def starts(self) -> str | None:
        """Why the hold must start now, or None. Subclasses say when."""
        raise NotImplementedError

    def ends(self) -> bool:
        """True when the cause of an active hold has gone. Subclasses say when."""
        raise NotImplementedError

    def update(self) -> Status:
        now_s = self.ctx.clock.now()
        if not self.active and self.telemetry.flying:
            reason = self.starts()
            if reason is not None:
                self.active, self._since_s = True, now_s
                self.feedback_message = reason
                self.ctx.event(f"failsafe: {reason}")
        elif self.active and (self.ends() or not self.telemetry.flying):
            self.active = False
            self.ctx.event(f"failsafe over: {self.what}, after {now_s - self._since_s:.1f} s; the mission resumes")
        return Status.SUCCESS if self.active else Status.FAILURE


class TakenOverHolding(Holding):
    """Holds the mission hands-off while something else flies the drone in a mode that does not bring it down (a
    pilot's LOITER, a ground station's BRAKE); the mission resumes if the drone comes back to the executive's mode."""

    what = "the vehicle taken over"

    def starts(self) -> str | None:
        takeover = self.telemetry.takeover
        return f"{takeover_reason(takeover)}; hands off" if takeover is not None and not takeover.lands else None

    def ends(self) -> bool:
        return self.telemetry.takeover is None


class LinkStale(Holding):
    """Holds while the link is older than ``safety.link.hold_after_s`` (the drone may not hear the hold either:
    its own setpoint watchdog then holds it)."""

    what = "link stale"

    def starts(self) -> str | None:
        age_s, hold_after_s = self.telemetry.link_age_s, self.ctx.mission.safety.link.hold_after_s
        return f"link stale: telemetry {age_s:.2f} s old (> {hold_after_s:g} s); holding" if age_s > hold_after_s else None

    def ends(self) -> bool:
        return self.telemetry.link_age_s <= self.ctx.mission.safety.link.hold_after_s


class OutsideCage(Holding):
    """Holds the mission while the drone's shaft position is outside the cage, until it is back inside by
    ``release_inset_m``. Towards the ropes the cage's margin grows with the distance the drone needs to stop
    from its speed (``ctx.clearance``): the faster it closes on them, the sooner the cage turns it back."""

    what = "outside the cage"

    def starts(self) -> str | None:
        bound, clearance_m = self.cage_now().nearest_bound(self.ctx.pose.xy_m)
        if clearance_m >= 0:
            return None
        return f"outside the cage: {-clearance_m:.2f} m past the {bound} margin; backing off"

    def ends(self) -> bool:
        _bound, clearance_m = self.cage_now().nearest_bound(self.ctx.pose.xy_m)
        return clearance_m >= release_inset_m(self.ctx)


def release_inset_m(ctx: FlightContext) -> float:
    """How far back inside the cage the drone must be for the mission to resume: the hysteresis, or less in a
    cage too small to be that far inside every bound."""
    return ctx.cage.inset_within_m(ctx.mission.safety.cage.hysteresis_m)


class Crashed(FlightBehaviour):
    """Fires when the drone reports a crash: nothing is left to do in the air."""

    def update(self) -> Status:
        if self.telemetry.crashed:
            self.ctx.state.landing("crashed")
            return Status.SUCCESS
        return Status.FAILURE


class EmergencyStop(FlightBehaviour):
    """Cut the motors once; the flight is over."""

    def initialise(self) -> None:
        self.ctx.event("emergency stop")
        self.command(Command.emergency_stop())

    def update(self) -> Status:
        return Status.SUCCESS
