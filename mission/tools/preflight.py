"""What a valid mission asks that its plugins will not deliver, said before anyone flies it.

A mission can pass every check and still film its ropes where the diameter plugin gives no reading: too
far, or too narrow in the image. Its flight would come back with "diameter not measured" on every rope and
any thin section unseen; the engineer planning it should hear that from ``validate`` and ``run``.
"""

from __future__ import annotations

import math

from mission.load.mission_file import Mission
from mission.types import TrustEnvelope


def farthest_standoff_cm(mission: Mission) -> float | None:
    """The largest stand-off any stage of the mission names, or None if none does."""
    standoffs = [float(stage.params["standoff_cm"]) for stage in mission.stages if stage.params.get("standoff_cm") is not None]
    return max(standoffs) if standoffs else None


def rope_width_px(mission: Mission, standoff_cm: float) -> float:
    """How wide the mission's nominal rope is in its camera's image at ``standoff_cm``."""
    camera = mission.drone.camera
    fx_px = camera.width_px / 2 / math.tan(math.radians(camera.hfov_deg) / 2)
    return fx_px * mission.ropes.nominal_diameter_mm / (10 * standoff_cm)


def diameter_notes(mission: Mission, trust: TrustEnvelope) -> list[str]:
    """One line for each way the mission's farthest stand-off films the ropes outside the envelope in which
    its plugins trust their diameters (``trust``: the pipeline's): beyond its distances, or narrower in the
    image than it allows, with the stand-off that would do."""
    standoff_cm = farthest_standoff_cm(mission)
    if standoff_cm is None:
        return []
    plugin, camera, nominal_mm = mission.pipeline.diameter, mission.drone.camera, mission.ropes.nominal_diameter_mm
    unmeasured = "the flight will not measure the ropes' diameter, and a thin section goes unseen"
    notes = []
    if trust.distance_cm is not None and not trust.distance_cm[0] <= standoff_cm <= trust.distance_cm[1]:
        near, far = trust.distance_cm
        notes.append(f"note: a stand-off of {standoff_cm:g} cm is outside the {near:g} to {far:g} cm in which the diameter "
                     f"plugin ({plugin}) trusts its readings: {unmeasured}")
    width_px = rope_width_px(mission, standoff_cm)
    if trust.min_width_px is not None and width_px < trust.min_width_px:
        within_cm = standoff_cm * width_px / trust.min_width_px
        notes.append(f"note: at a stand-off of {standoff_cm:g} cm the {nominal_mm:g} mm ropes are {width_px:.1f} px wide in the "
                     f"{camera.width_px}x{camera.height_px} camera, under the {trust.min_width_px:g} px the diameter plugin "
                     f"({plugin}) trusts: {unmeasured}; film within {math.floor(within_cm):g} cm, or with more pixels across")
    return notes
