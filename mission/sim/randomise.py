"""``sim.randomise``: a shaft drawn from the seed, over the range of shafts users fly, so one seed is one flight.

Drawn, whatever the mission says of them (``RANGES``; docs/campaign.md says which part of that range the drone
must complete and which it must only survive): the ropes (1 to 8 of 8 to 16 mm, 3 to 6 diameters apart), the
length of rope to inspect (10 to 100 m), the stand-off of every stage that holds one (15 to 40 cm), where the
drone is put down, the shaft around the ropes, the turbulence (up to 1.0 m/s^2 RMS, gusts of 0.5 to 3 s), the
torch (down to a third of the mission's power), the starting charge (30 to 100 %), camera blackouts (up to
three, of up to 10 s), a telemetry freeze, and up to two more faults of any kind. The mission's own faults are
kept; its placed defects keep their kind, severity and (room allowing) length, and are put on a drawn rope at
a drawn height. ``safety.cage.fix_within_m`` is widened to the drawn stand-off plus ``FIX_BEYOND_STANDOFF_M``,
as a user flying that stand-off sets it (the loader refuses a stand-off beyond it). Everything else is the
mission's: its stages, pipeline, limits and failsafes.

``randomised(mission, sim)`` is a pure function of the mission and its ``sim.seed``. The simulator applies it
to every mission it is about to fly with ``sim.randomise`` true (``DroneBackend.prepare``), so
``ropescout run MISSION --seed S --set sim.randomise=true`` flies exactly the flight a campaign flew for seed
S. Each aspect draws from its own random stream, keyed by (seed, aspect), so drawing something new never
changes what the others draw.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mission.api import Mission, Shaft
from mission.sim.settings import SimSettings

STREAM = 0x7A2E
"""Seed-sequence key of the randomisation, apart from the simulator's own streams."""
RANGES: dict[str, tuple[float, float]] = {
    "rope_count": (1, 8),
    "diameter_mm": (8.0, 16.0),
    "spacing_diameters": (3.0, 6.0),
    "rope_length_m": (10.0, 100.0),
    "standoff_cm": (15.0, 40.0),
    "gust_m_s2": (0.0, 1.0),
    "correlation_s": (0.5, 3.0),
    "torch_fraction": (0.33, 1.0),
    "start_pct": (30.0, 100.0),
}
"""What the randomiser draws from, uniformly: the range of shafts the drone must fly (docs/campaign.md); a
mission's ``sim.randomise_ranges`` puts ranges of its own in their place."""
STANDOFF_STAGES = ("acquire_rope", "track_up")
"""Stages whose stand-off is drawn (besides any stage that names a ``standoff_cm``)."""
FIX_BEYOND_STANDOFF_M = 0.07
"""``safety.cage.fix_within_m`` is at least the drawn stand-off plus this: room for the gusts to widen it."""
TAKEOFF_BEYOND_STANDOFF_M = (0.05, 0.25)
"""The drone is put down this much farther from the ropes than the stand-off it will hold."""
SIDE_ROOM_M = 0.5
"""Room beside the rope group on either side."""
CAGE_SLACK_M = 0.05
"""Room beyond the cage's wall margin and hysteresis between the take-off spot and any wall."""
WIDTH_SLACK_M = (0.0, 0.8)
DEPTH_SLACK_M = (0.0, 0.6)
DEFECT_END_ROOM_M = 1.5
"""Placed defects stay this far from either end of the inspected rope, or a quarter of its length if shorter."""
BLACKOUTS_MAX = 3
FREEZES_MAX = 1
OTHER_FAULTS_MAX = 2
FIRST_FAULT_S = 2.0
FAULT_RANGES: dict[str, tuple[tuple[float, float] | None, tuple[float, float] | None]] = {
    "camera_blackout": ((0.5, 10.0), None),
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
ASPECTS = ("shaft", "ropes", "turbulence", "battery", "faults", "length", "standoff", "lighting", "defects", "takeoff")


def randomised(mission: Mission, sim: SimSettings) -> Mission:
    """``mission`` in a shaft drawn from its seed (see the module's docstring for what is drawn)."""
    data, sim_data = mission.model_dump(), sim.model_dump(exclude_none=True)
    draws = {aspect: np.random.default_rng([sim.seed, STREAM, index]) for index, aspect in enumerate(ASPECTS)}
    ranges = sim.randomise_ranges.drawn(RANGES)
    data["ropes"] = _ropes(mission, ranges, draws["ropes"])
    length_m = _kept(draws["length"].uniform(*ranges["rope_length_m"]))
    data["building"]["rope_length_m"] = length_m
    standoff_cm = _kept(draws["standoff"].uniform(*ranges["standoff_cm"]), 1)
    data["stages"] = [_with_standoff(stage, standoff_cm) for stage in data["stages"]]
    cage = data["safety"]["cage"]
    cage["fix_within_m"] = _kept(max(cage["fix_within_m"], standoff_cm / 100 + FIX_BEYOND_STANDOFF_M))
    takeoff_m = _kept(standoff_cm / 100 + draws["takeoff"].uniform(*TAKEOFF_BEYOND_STANDOFF_M))
    data["building"]["takeoff"] = {"distance_m": takeoff_m, "offset_m": 0.0}
    sim_data.pop("start_distance_m", None)
    sim_data.pop("start_offset_m", None)
    data["building"]["shaft"] = _shaft(mission, data["ropes"], takeoff_m, draws["shaft"])
    sim_data["turbulence"] = {key: _kept(draws["turbulence"].uniform(*ranges[key])) for key in ("gust_m_s2", "correlation_s")}
    sim_data["lighting"]["torch_power"] = _kept(sim.lighting.torch_power * draws["lighting"].uniform(*ranges["torch_fraction"]))
    data["drone"]["battery"]["start_pct"] = _kept(draws["battery"].uniform(*ranges["start_pct"]), 1)
    sim_data["faults"] = sim_data["faults"] + _faults(_flight_s(mission, length_m), draws["faults"])
    sim_data["defects"] = _defects(sim, data["ropes"]["count"], length_m, draws["defects"])
    sim_data["randomise"] = False  # what is flown is the drawn shaft, not the ranges it came from
    sim_data.pop("randomise_ranges", None)
    data["sim"] = sim_data
    return Mission.model_validate(data)


def _kept(value: float, places: int = 3) -> float:
    """A drawn value rounded for people."""
    return round(float(value), places)


def _ropes(mission: Mission, ranges: dict[str, tuple[float, float]], rng: np.random.Generator) -> dict[str, Any]:
    """Count, diameter and spacing from ``ranges``; the lay keeps the mission's length in diameters."""
    ropes = mission.ropes
    low, high = ranges["rope_count"]
    diameter_mm = _kept(rng.uniform(*ranges["diameter_mm"]), 2)
    lay_diameters = ropes.lay_length_mm / ropes.nominal_diameter_mm
    return {
        **ropes.model_dump(),
        "count": int(rng.integers(int(low), int(high) + 1)),
        "nominal_diameter_mm": diameter_mm,
        "reference_diameter_mm": None,
        "spacing_mm": _kept(diameter_mm * rng.uniform(*ranges["spacing_diameters"]), 1),
        "lay_length_mm": _kept(diameter_mm * lay_diameters, 1),
    }


def _with_standoff(stage: dict[str, Any], standoff_cm: float) -> dict[str, Any]:
    """A stage (as dumped) with the drawn stand-off, if it holds one."""
    if stage["name"] not in STANDOFF_STAGES and "standoff_cm" not in stage["params"]:
        return stage
    return {**stage, "params": {**stage["params"], "standoff_cm": standoff_cm}}


def _shaft(mission: Mission, ropes: dict[str, Any], takeoff_m: float, rng: np.random.Generator) -> dict[str, float]:
    """A shaft with room for the rope group beside it and for the cage around the take-off spot."""
    cage = mission.safety.cage
    room_m = cage.wall_margin_m + cage.hysteresis_m + CAGE_SLACK_M
    group_m = (ropes["count"] - 1) * ropes["spacing_mm"] / 1000 + 2 * SIDE_ROOM_M
    narrowest_m = max(group_m, 2 * room_m)
    shallowest_m = 2 * (takeoff_m + room_m)
    width_limit, depth_limit = (_limit(Shaft, name) for name in ("width_m", "depth_m"))
    return {
        "width_m": _kept(min(width_limit, narrowest_m + rng.uniform(*WIDTH_SLACK_M))),
        "depth_m": _kept(min(depth_limit, shallowest_m + rng.uniform(*DEPTH_SLACK_M))),
    }


def _flight_s(mission: Mission, rope_length_m: float) -> float:
    """How long the climb and the descent take at the drone's limits: where faults may strike."""
    drone = mission.drone
    return rope_length_m * (1 / drone.max_climb_m_s + 1 / drone.max_descent_m_s)


def _faults(flight_s: float, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Camera blackouts, a telemetry freeze and a few faults of any kind, each at a random time of the flight."""
    kinds = ["camera_blackout"] * int(rng.integers(0, BLACKOUTS_MAX + 1))
    kinds += ["telemetry_freeze"] * int(rng.integers(0, FREEZES_MAX + 1))
    kinds += [str(rng.choice(list(FAULT_RANGES))) for _ in range(int(rng.integers(0, OTHER_FAULTS_MAX + 1)))]
    return [_fault(kind, flight_s, rng) for kind in kinds]


def _fault(kind: str, flight_s: float, rng: np.random.Generator) -> dict[str, Any]:
    """One fault of ``kind`` starting within ``flight_s`` of take-off (its direction, if any, follows the seed)."""
    durations, magnitudes = FAULT_RANGES[kind]
    fault: dict[str, Any] = {"kind": kind, "at_s": _kept(rng.uniform(FIRST_FAULT_S, FIRST_FAULT_S + flight_s), 2)}
    if durations is not None:
        fault["duration_s"] = _kept(rng.uniform(*durations), 2)
    if magnitudes is not None:
        fault["magnitude"] = _kept(rng.uniform(*magnitudes))
    return fault


def _defects(sim: SimSettings, rope_count: int, rope_length_m: float, rng: np.random.Generator) -> list[dict[str, Any]]:
    """The mission's placed defects, each on a drawn rope at a drawn height in a stretch of its own (so two
    never overlap), with its kind and severity, and its length if it fits half its stretch."""
    defects = sim.defects
    if not defects:
        return []
    end_room_m = min(DEFECT_END_ROOM_M, rope_length_m / 4)
    slot_m = (rope_length_m - 2 * end_room_m) / len(defects)
    placed = []
    for slot, index in enumerate(rng.permutation(len(defects))):
        defect = defects[int(index)]
        span_m = min(defect.to_m - defect.from_m, slot_m / 2)
        low_m = end_room_m + slot * slot_m
        from_m = _kept(rng.uniform(low_m, low_m + slot_m - span_m), 2)
        placed.append({**defect.model_dump(), "rope": int(rng.integers(0, rope_count)), "from_m": from_m,
                       "to_m": _kept(from_m + span_m, 2)})
    return sorted(placed, key=lambda d: d["from_m"])


def _limit(model: type, field: str) -> float:
    """The upper bound (``le``) the mission model puts on ``field``."""
    for rule in model.model_fields[field].metadata:
        if hasattr(rule, "le"):
            return rule.le
    raise LookupError(f"{model.__name__}.{field} has no upper bound")
