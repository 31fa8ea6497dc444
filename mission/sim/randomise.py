"""``sim.randomise``: the simulator-facing parts of a mission drawn from its seed, so one seed is one flight.

Drawn: the shaft's width and depth, the ropes' count, diameter and spacing, the turbulence, the starting
charge, and up to three extra ``sim.faults`` of any kind (see ``FAULT_RANGES``).

``randomised(mission, sim)`` is a pure function of the mission and its ``sim.seed``. The simulator applies it
to every mission it is about to fly with ``sim.randomise`` true (``DroneBackend.prepare``), so ``ropescout run MISSION --seed S --set sim.randomise=true`` flies
exactly the flight a campaign flew for seed S. Each aspect draws from its own random stream, keyed by
(seed, aspect), so adding an aspect never changes what the others draw. See docs/campaign.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mission.api import Mission, Ropes, Shaft
from mission.sim.settings import SimSettings, Turbulence

STREAM = 0x7A2D
"""Seed-sequence key of the randomisation, apart from the simulator's own streams."""
SHAFT_SCALE = {"width_m": (0.8, 1.4), "depth_m": (0.85, 1.4)}
MIN_DEPTH_M = 1.2
SIDE_ROOM_M = 0.5
"""Room beside the rope group on either side."""
CAGE_SLACK_M = 0.05
"""Room beyond the cage's wall margin and hysteresis between the take-off spot and any wall."""
ROPE_COUNT_SPREAD = 2
DIAMETER_SCALE = (0.8, 1.3)
SPACING_SCALE = (0.85, 1.3)
MIN_SPACING_DIAMETERS = 3.0
GUST_SCALE = (0.5, 2.0)
CORRELATION_SCALE = (0.6, 1.6)
START_CHARGE_SCALE = (0.25, 1.0)
START_ABOVE_RESERVE_PCT = 5.0
FAULTS_PER_FLIGHT_MAX = 3
FIRST_FAULT_S = 2.0
FAULT_RANGES: dict[str, tuple[tuple[float, float] | None, tuple[float, float] | None]] = {
    "camera_blackout": ((0.5, 4.0), None),
    "frame_drop": ((0.5, 4.0), None),
    "torch_failure": ((0.5, 4.0), None),
    "telemetry_freeze": ((0.3, 3.0), None),
    "telemetry_delay": ((2.0, 10.0), (0.05, 0.3)),
    "command_link_loss": ((0.3, 3.0), None),
    "gust": ((0.3, 1.5), (0.5, 1.5)),
    "velocity_bias": ((5.0, 20.0), (0.02, 0.08)),
    "battery_sag": (None, (0.02, 0.1)),
    "plugin_error": ((0.5, 4.0), None),
    "plugin_hang": ((0.3, 1.0), (0.6, 1.5)),
}
"""Per fault kind: the range of its duration_s (None: instantaneous) and of its magnitude (None: it has none)."""
ASPECTS = ("shaft", "ropes", "turbulence", "battery", "faults")


def randomised(mission: Mission, sim: SimSettings) -> Mission:
    """``mission`` with its shaft, ropes, turbulence, starting charge and extra faults drawn from its seed."""
    data, sim_data = mission.model_dump(), sim.model_dump(exclude_none=True)
    draws = {aspect: np.random.default_rng([sim.seed, STREAM, index]) for index, aspect in enumerate(ASPECTS)}
    data["ropes"] = _ropes(mission, sim, draws["ropes"])
    data["building"]["shaft"] = _shaft(mission, data["ropes"], draws["shaft"])
    sim_data["turbulence"] = _turbulence(sim, draws["turbulence"])
    data["drone"]["battery"]["start_pct"] = _start_pct(mission, draws["battery"])
    sim_data["faults"] = sim_data["faults"] + _faults(mission, draws["faults"])
    sim_data["randomise"] = False
    data["sim"] = sim_data
    return Mission.model_validate(data)


def _uniform(rng: np.random.Generator, value: float, scale: tuple[float, float], low: float, high: float) -> float:
    """``value`` times a uniform draw from ``scale``, kept within [low, high]."""
    return _kept(value * rng.uniform(*scale), low, high)


def _kept(value: float, low: float, high: float) -> float:
    """``value`` within [low, high], rounded for people."""
    return round(float(np.clip(value, low, high)), 3)


def _shaft(mission: Mission, ropes: dict[str, Any], rng: np.random.Generator) -> dict[str, float]:
    """Width and depth around the mission's, never so small that the rope group or the take-off spot crowds a wall."""
    shaft, cage, takeoff = mission.building.shaft, mission.safety.cage, mission.building.takeoff
    room_m = cage.wall_margin_m + cage.hysteresis_m + CAGE_SLACK_M  # from the take-off spot to a wall, at least
    group_m = (ropes["count"] - 1) * ropes["spacing_mm"] / 1000 + 2 * SIDE_ROOM_M
    narrowest_m = max(group_m, 2 * (abs(takeoff.offset_m) + room_m))
    shallowest_m = max(MIN_DEPTH_M, 2 * (takeoff.distance_m + room_m))
    return {
        "width_m": _uniform(rng, shaft.width_m, SHAFT_SCALE["width_m"], min(shaft.width_m, narrowest_m), _limit(Shaft, "width_m")),
        "depth_m": _uniform(rng, shaft.depth_m, SHAFT_SCALE["depth_m"], min(shaft.depth_m, shallowest_m), _limit(Shaft, "depth_m")),
    }


def _ropes(mission: Mission, sim: SimSettings, rng: np.random.Generator) -> dict[str, Any]:
    """Count, diameter and spacing around the mission's; every placed defect keeps its rope."""
    ropes = mission.ropes
    fewest = max([1, ropes.count - ROPE_COUNT_SPREAD] + [defect.rope + 1 for defect in sim.defects])
    most = max(fewest, min(ropes.count + ROPE_COUNT_SPREAD, _limit(Ropes, "count")))
    top_mm = _limit(Ropes, "nominal_diameter_mm")
    diameter_mm = _uniform(rng, ropes.nominal_diameter_mm, DIAMETER_SCALE, 4.0, top_mm)
    reference = ropes.reference_diameter_mm
    return {
        **ropes.model_dump(),
        "count": int(rng.integers(fewest, most + 1)),
        "nominal_diameter_mm": diameter_mm,
        "reference_diameter_mm": None if reference is None else _kept(reference * diameter_mm / ropes.nominal_diameter_mm, 4.0, top_mm),
        "spacing_mm": _uniform(rng, ropes.spacing_mm, SPACING_SCALE, MIN_SPACING_DIAMETERS * diameter_mm, _limit(Ropes, "spacing_mm")),
    }


def _turbulence(sim: SimSettings, rng: np.random.Generator) -> dict[str, float]:
    """Gust strength and length around the mission's."""
    turbulence = sim.turbulence
    return {
        "gust_m_s2": _uniform(rng, turbulence.gust_m_s2, GUST_SCALE, 0.0, _limit(Turbulence, "gust_m_s2")),
        "correlation_s": _uniform(rng, turbulence.correlation_s, CORRELATION_SCALE, 0.01, _limit(Turbulence, "correlation_s")),
    }


def _start_pct(mission: Mission, rng: np.random.Generator) -> float:
    """A starting charge between a quarter of the mission's (never near the reserve) and the mission's."""
    battery = mission.drone.battery
    floor_pct = min(battery.start_pct, battery.reserve_pct + START_ABOVE_RESERVE_PCT)
    return _uniform(rng, battery.start_pct, START_CHARGE_SCALE, floor_pct, battery.start_pct)


def _faults(mission: Mission, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Up to three faults of any kind, each at a random time of the climb or the descent, of moderate strength."""
    drone = mission.drone
    flight_s = mission.building.rope_length_m * (1 / drone.max_climb_m_s + 1 / drone.max_descent_m_s)
    return [_fault(str(rng.choice(list(FAULT_RANGES))), flight_s, rng) for _ in range(int(rng.integers(0, FAULTS_PER_FLIGHT_MAX + 1)))]


def _fault(kind: str, flight_s: float, rng: np.random.Generator) -> dict[str, Any]:
    """One fault of ``kind`` starting within ``flight_s`` of take-off (its direction, if any, follows the seed)."""
    durations, magnitudes = FAULT_RANGES[kind]
    fault: dict[str, Any] = {"kind": kind, "at_s": round(float(rng.uniform(FIRST_FAULT_S, FIRST_FAULT_S + flight_s)), 2)}
    if durations is not None:
        fault["duration_s"] = round(float(rng.uniform(*durations)), 2)
    if magnitudes is not None:
        fault["magnitude"] = round(float(rng.uniform(*magnitudes)), 3)
    return fault


def _limit(model: type, field: str) -> float:
    """The upper bound (``le``) the mission model puts on ``field``."""
    for rule in model.model_fields[field].metadata:
        if hasattr(rule, "le"):
            return rule.le
    raise LookupError(f"{model.__name__}.{field} has no upper bound")
