"""What a valid mission asks that its flight will not deliver, said before anyone flies it.

A mission can pass every check and still film its ropes from too close to see the whole row, or where the
diameter plugin gives no reading (too far, or too narrow in the image). Its flight would come back with
ropes "not inspected" or "diameter not measured"; the engineer planning it should hear that from
``validate`` and ``run``.
"""

from __future__ import annotations

import math

from mission.load.mission_file import Mission
from mission.post_flight.inspection import mission_camera
from mission.post_flight.report import rope_number
from mission.post_flight.verdicts import join_words
from mission.state.clearance import row_end_aim_m
from mission.tree.compiler import stage_standoffs_cm
from mission.types import TrustEnvelope, nominal_width_px


def preflight_notes(mission: Mission, trust: TrustEnvelope) -> list[str]:
    """Every note on the mission: ropes its view leaves out, diameters it will not measure."""
    return coverage_notes(mission) + diameter_notes(mission, trust) + bearing_notes(mission, trust)


def view_width_m(mission: Mission, standoff_cm: float) -> float:
    """How much of the rope plane the camera sees across at ``standoff_cm``."""
    camera = mission_camera(mission)
    return camera.width_px / camera.fx_px * standoff_cm / 100


def row_width_m(mission: Mission) -> float:
    """The rope row from the outer edge of its first rope to that of its last, with a diameter of wall beside each
    (the edges are found against the wall)."""
    ropes = mission.ropes
    return (ropes.count - 1) * ropes.spacing_mm / 1000 + 3 * ropes.nominal_diameter_mm / 1000


def coverage_notes(mission: Mission) -> list[str]:
    """A line when the nearest stand-off sees less than the whole rope row. The climb then films the row from rope
    1's end and the mission's descent from the last rope's (``row_end_aim_m``): the ropes towards each end are
    filmed on one pass only, and ropes beyond the view of both passes go partly or wholly uninspected (filmed
    from its middle, an 8-rope row of 0.59 m at 20.5 cm, 0.31 m in view, left 4 of 8 ropes uninspected in a
    campaign flight)."""
    standoffs = stage_standoffs_cm(mission)
    if not standoffs or mission.ropes.count < 2:
        return []
    standoff_cm, row_m = min(standoffs), row_width_m(mission)
    seen_m = view_width_m(mission, standoff_cm)
    if seen_m >= row_m:
        return []
    needed_cm = standoff_cm * row_m / seen_m
    count, edge_m = mission.ropes.count, 1.5 * mission.ropes.nominal_diameter_mm / 1000
    unseen = [rope_number(mission, i) for i, offset_m in enumerate(pass_offsets_m(mission, standoff_cm)) if offset_m + edge_m > seen_m / 2]
    if unseen:
        many = len(unseen) > 1
        passes = (f"rope{'s' if many else ''} {join_words([str(n) for n in sorted(unseen)])} will be partly or wholly "
                  f"uninspected, even filmed from rope 1's end on the climb and from rope {count}'s on the descent")
    else:
        passes = (f"the climb films it from rope 1's end and the descent from rope {count}'s, so the ropes towards each end "
                  "are filmed on one pass only (a failsafe's descent films the row's middle)")
    return [f"note: at a stand-off of {standoff_cm:g} cm the camera sees {seen_m:.2f} m of the rope plane across, and the "
            f"{count} ropes span {row_m:.2f} m: {passes}; film from {math.ceil(needed_cm):g} cm, or with a wider lens, to "
            "see the whole row at once"]


def diameter_notes(mission: Mission, trust: TrustEnvelope) -> list[str]:
    """One line for each way the mission's farthest stand-off films the ropes outside the envelope in which
    its plugins trust their diameters (``trust``: the pipeline's): beyond its distances, or narrower in the
    image than it allows, with the stand-off that would do."""
    standoffs = stage_standoffs_cm(mission)
    if not standoffs:
        return []
    standoff_cm = max(standoffs)
    plugin, camera, nominal_mm = mission.pipeline.diameter, mission.drone.camera, mission.ropes.nominal_diameter_mm
    unmeasured = ("the flight will not measure the ropes' diameter, and finds a thin section only as a stretch thinner than "
                  "the rope either side of it, to be measured by hand")
    notes = []
    if trust.distance_cm is not None and not trust.distance_cm[0] <= standoff_cm <= trust.distance_cm[1]:
        near, far = trust.distance_cm
        notes.append(f"note: a stand-off of {standoff_cm:g} cm is outside the {near:g} to {far:g} cm in which the diameter "
                     f"plugin ({plugin}) trusts its readings: {unmeasured}")
    width_px = nominal_width_px(nominal_mm, standoff_cm, mission_camera(mission))
    if trust.min_width_px is not None and width_px < trust.min_width_px:
        within_cm = standoff_cm * width_px / trust.min_width_px
        notes.append(f"note: at a stand-off of {standoff_cm:g} cm the {nominal_mm:g} mm ropes are {width_px:.1f} px wide in the "
                     f"{camera.width_px}x{camera.height_px} camera, under the {trust.min_width_px:g} px the diameter plugin "
                     f"({plugin}) trusts: {unmeasured}; film within {math.floor(within_cm):g} cm, or with more pixels across")
    return notes


def rope_offsets_m(mission: Mission) -> list[float]:
    """Each rope's axis across from the row's middle."""
    ropes = mission.ropes
    return [(index - (ropes.count - 1) / 2) * ropes.spacing_mm / 1000 for index in range(ropes.count)]


def pass_offsets_m(mission: Mission, standoff_cm: float) -> list[float]:
    """Each rope's axis across from where the camera aims at ``standoff_cm``, on the pass that films it nearest
    its axis: the climb aims along a row too wide for the view towards rope 1's end, the descent towards the last
    rope's (``row_end_aim_m``); a row that fits is filmed from its middle."""
    aim_m = row_end_aim_m(mission, standoff_cm / 100)
    return [min(abs(offset_m + aim_m), abs(offset_m - aim_m)) for offset_m in rope_offsets_m(mission)]


def bearing_notes(mission: Mission, trust: TrustEnvelope) -> list[str]:
    """A line when, at the nearest stand-off, ropes in view lie farther off the camera's axis than the diameter
    plugin trusts its readings (``TrustEnvelope.max_bearing_deg``), with the stand-off that would do (ropes
    out of view altogether are ``coverage_notes``')."""
    standoffs = stage_standoffs_cm(mission)
    if not standoffs or trust.max_bearing_deg is None or mission.ropes.count < 2:
        return []
    standoff_cm, limit_deg = min(standoffs), trust.max_bearing_deg
    bearings_deg = [math.degrees(math.atan(offset_m * 100 / standoff_cm)) for offset_m in pass_offsets_m(mission, standoff_cm)]
    in_view_deg = mission_camera(mission).bearing_deg(0.0)
    outside = [i for i, bearing_deg in enumerate(bearings_deg) if limit_deg < bearing_deg <= in_view_deg]
    if not outside:
        return []
    numbers = sorted(rope_number(mission, i) for i in outside)
    within_cm = max(abs(o) for o in rope_offsets_m(mission)) * 100 / math.tan(math.radians(limit_deg))
    many = len(numbers) > 1
    return [f"note: at a stand-off of {standoff_cm:g} cm rope{'s' if many else ''} {join_words([str(n) for n in numbers])} "
            f"{'lie' if many else 'lies'} up to {max(bearings_deg[i] for i in outside):.0f} degrees off the camera's axis, beyond "
            f"the {limit_deg:g} degrees within which the diameter plugin ({mission.pipeline.diameter}) trusts its readings: the "
            f"flight will not measure {'their' if many else 'its'} diameter, and a thin section there goes unseen; film from "
            f"{math.ceil(within_cm):g} cm"]
