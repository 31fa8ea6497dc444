"""The simulated shaft: walls, ropes and the defects painted on them, placed from the mission file.

World frame: x right (as the camera sees at take-off), y forward (drone -> ropes), z up, metres, z = 0 at
the take-off height. A point on a rope's surface is named by its height z and its azimuth: the angle of the
outward normal measured from -y (the side facing the drone at take-off) towards +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from mission.api import Mission
from mission.sim.settings import PlacedDefect, SimSettings

ROPE_BOTTOM_M = -1.0
"""Lowest rope height (below the take-off point, into the pit)."""
ROPE_ABOVE_TOP_M = 2.0
"""How far the ropes reach above the length to inspect."""
FLOOR_Z_M = -0.1
"""The floor the drone stands on: the camera sits this far above it on the ground."""
MIN_RADIUS_FRACTION = 0.1
"""An under-size defect never thins a rope below this fraction of its nominal radius."""


@dataclass(frozen=True)
class WireEnd:
    """One broken wire sticking out of a rope: its root on the surface and its free length."""

    z_m: float
    azimuth_rad: float
    length_m: float
    rise_rad: float
    """Angle of the wire above the horizontal (wires stick out along the lay, not straight out)."""


DISTRACTOR_KINDS: tuple[str, ...] = ("rail", "cable")
"""Things in a shaft that hang like a rope but are not one."""


@dataclass(frozen=True)
class Distractor:
    """A vertical band that is not a rope: a guide rail's flat steel face or a flat rubber travelling cable.

    Its face is flat, at ``y_m``, facing the drone (-y), ``width_m`` wide and centred on ``x_m``; it stands
    on the floor and reaches above the view. Distractors are drawn behind the ropes.
    """

    kind: str
    x_m: float
    y_m: float
    width_m: float


@dataclass(frozen=True)
class SceneDefect:
    """A placed defect with the geometry the simulator chose for it."""

    kind: str
    rope: int
    from_m: float
    to_m: float
    severity: float
    azimuth_center_rad: float = 0.0
    azimuth_half_width_rad: float = math.pi
    wire_ends: tuple[WireEnd, ...] = ()

    def covers_azimuth(self, azimuth_rad: np.ndarray) -> np.ndarray:
        """Whether each azimuth lies on the patch (colour defects)."""
        offset_rad = np.mod(np.asarray(azimuth_rad) - self.azimuth_center_rad + math.pi, 2 * math.pi) - math.pi
        return np.abs(offset_rad) <= self.azimuth_half_width_rad


@dataclass(frozen=True)
class Scene:
    """Everything the renderer and the collision check need to know about the shaft."""

    shaft_width_m: float
    shaft_depth_m: float
    rope_y_m: float
    rope_x_m: tuple[float, ...]
    nominal_radius_m: float
    rope_bottom_m: float
    rope_top_m: float
    strands: int
    lay_length_m: float
    strand_phase_rad: tuple[float, ...]
    defects: tuple[SceneDefect, ...]
    floor_z_m: float = FLOOR_Z_M
    distractors: tuple[Distractor, ...] = ()

    @classmethod
    def from_mission(cls, mission: Mission, seed: int | None = None) -> "Scene":
        """The scene of ``mission``; random details (strand phases, patch and wire placement) follow ``seed``
        (default the mission's ``sim.seed``)."""
        sim = SimSettings.of(mission)
        ropes = mission.ropes
        rng = np.random.default_rng([sim.seed if seed is None else seed, 0x5CE4E])
        shaft = mission.building.shaft
        spacing_m = ropes.spacing_mm / 1000
        return cls(
            shaft_width_m=shaft.width_m,
            shaft_depth_m=shaft.depth_m,
            rope_y_m=shaft.depth_m / 2,
            rope_x_m=tuple((i - (ropes.count - 1) / 2) * spacing_m for i in range(ropes.count)),
            nominal_radius_m=ropes.nominal_diameter_mm / 2000,
            rope_bottom_m=max(ROPE_BOTTOM_M, FLOOR_Z_M),
            rope_top_m=mission.building.rope_length_m + ROPE_ABOVE_TOP_M,
            strands=ropes.strands,
            lay_length_m=ropes.lay_length_mm / 1000,
            strand_phase_rad=tuple(float(p) for p in rng.uniform(0, 2 * math.pi, ropes.count)),
            defects=tuple(_place_defect(placed, rng) for placed in sim.defects),
        )

    @property
    def rope_count(self) -> int:
        return len(self.rope_x_m)

    def defects_on(self, rope: int, kinds: tuple[str, ...] | None = None) -> tuple[SceneDefect, ...]:
        """The defects placed on rope ``rope`` (optionally only those of the given kinds)."""
        key = (rope, kinds)
        found = self._defects_by_rope_kinds.get(key)
        if found is None:
            found = tuple(d for d in self.defects if d.rope == rope and (kinds is None or d.kind in kinds))
            self._defects_by_rope_kinds[key] = found
        return found

    @cached_property
    def _defects_by_rope_kinds(self) -> dict[tuple[int, tuple[str, ...] | None], tuple[SceneDefect, ...]]:
        """Answers of ``defects_on`` so far: the renderer and the collision check ask many times a second."""
        return {}

    def radius_m(self, rope: int, z_m: float) -> float:
        """True outer (strand-crest) radius of rope ``rope`` at height ``z_m``."""
        radius = self.nominal_radius_m
        for defect in self.defects_on(rope, ("undersize",)):
            if defect.from_m <= z_m <= defect.to_m:
                radius = min(radius, self.nominal_radius_m * max(MIN_RADIUS_FRACTION, 1 - defect.severity))
        return radius

    def diameter_mm(self, rope: int, z_m: float) -> float:
        """True local diameter over the strand crests of rope ``rope`` at height ``z_m``, in mm."""
        return 2000 * self.radius_m(rope, z_m)

    def radius_pieces(self, rope: int, z_low_m: float, z_high_m: float) -> list[tuple[float, float, float]]:
        """Rope ``rope`` between two heights cut into pieces of constant radius: ``(z_from_m, z_to_m, radius_m)``."""
        low, high = max(z_low_m, self.rope_bottom_m), min(z_high_m, self.rope_top_m)
        if low >= high:
            return []
        cuts = {low, high}
        for defect in self.defects_on(rope, ("undersize",)):
            cuts.update(z for z in (defect.from_m, defect.to_m) if low < z < high)
        edges = sorted(cuts)
        return [(z0, z1, self.radius_m(rope, (z0 + z1) / 2)) for z0, z1 in zip(edges, edges[1:])]


def _place_defect(placed: PlacedDefect, rng: np.random.Generator) -> SceneDefect:
    """Choose where on the circumference a placed defect lies (seeded)."""
    if placed.kind in ("rust", "rouge"):
        return SceneDefect(
            placed.kind, placed.rope, placed.from_m, placed.to_m, placed.severity,
            azimuth_center_rad=float(rng.uniform(-0.7, 0.7)),
            azimuth_half_width_rad=float(rng.uniform(1.1, 1.9)),
        )
    if placed.kind == "broken_wire":
        return SceneDefect(placed.kind, placed.rope, placed.from_m, placed.to_m, placed.severity, wire_ends=_wire_ends(placed, rng))
    return SceneDefect(placed.kind, placed.rope, placed.from_m, placed.to_m, placed.severity)


def _wire_ends(placed: PlacedDefect, rng: np.random.Generator) -> tuple[WireEnd, ...]:
    """A few broken wires at the defect's heights, sticking out mostly sideways as seen from the drone."""
    count = int(rng.integers(3, 6))
    low, high = placed.from_m, max(placed.to_m, placed.from_m + 0.01)
    sides = rng.choice([-1.0, 1.0], count)
    return tuple(
        WireEnd(
            z_m=float(rng.uniform(low, high)),
            azimuth_rad=float(side * rng.uniform(0.9, 2.0)),
            length_m=float(rng.uniform(0.003, 0.008)),
            rise_rad=float(rng.uniform(0.2, 0.8)),
        )
        for side in sides
    )
