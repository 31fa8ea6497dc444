"""What a randomised labelled frame looks like: its camera, its light, its ropes' construction and surface,
the wall behind them, and the camera's response.

A perception plugin tuned on one renderer's look falls apart on another's (and on photographs): the
randomised sweep of ``ropescout dataset --randomise`` draws each of these per frame from ``Looks``, wide
enough to span what real shafts and cameras give. Everything is drawn from the frame's own generator, so a
frame depends only on (seed, index).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mission.sim.settings import Lighting
from mission.sim.camera_response import CameraResponse
from mission.sim.render import TORCH_GAIN
from mission.sim.scene import ROPE_LOOKS, Backdrop, RopeLook
from mission.api import CameraIntrinsics

LIGHTS = ("torch", "ambient")
BACKDROPS = ("dark", "grey", "cluttered")


@dataclass(frozen=True)
class Looks:
    """The ranges a randomised frame's look is drawn from (uniformly unless a name says otherwise)."""

    hfov_deg: tuple[float, float] = (40.0, 95.0)
    """The camera's horizontal field of view (square pixels; the size is the mission's camera's)."""
    rope_width_px: tuple[float, float] = (4.0, 200.0)
    """Width of the aimed rope in the image, drawn log-uniformly (and kept to 60 % of the view): it sets
    the distance, within ``distance_cm``."""
    distance_cm: tuple[float, float] = (3.0, 80.0)
    diameter_mm: tuple[float, float] = (6.0, 20.0)
    strands: tuple[int, int] = (6, 9)
    lay_diameters: tuple[float, float] = (5.5, 8.0)
    """Lay length in rope diameters."""
    surfaces: tuple[str, ...] = tuple(ROPE_LOOKS)
    surface_jitter: float = 0.2
    """Each surface parameter is scaled by a factor within this fraction either way."""
    wires: tuple[int, int] = (6, 14)
    wire_depth: tuple[float, float] = (0.0, 0.4)
    """Outer wires per strand, and how dark their grooves are (0: no wire stripes)."""
    lights: tuple[str, ...] = LIGHTS
    torch_power: tuple[float, float] = (0.3, 2.0)
    ambient: tuple[float, float] = (0.15, 0.6)
    """Ambient light (fraction of white on a white surface) when the light is ambient; a torch-lit shaft has 0 to 5 %."""
    backdrops: tuple[str, ...] = BACKDROPS
    wall_behind_cm: tuple[float, float] = (5.0, 150.0)
    """How far behind the ropes the back wall is (a grey, lit wall is close)."""
    gamma: tuple[float, float] = (1.0, 2.4)
    white_balance: float = 0.12
    """Each channel's gain is within this fraction of 1."""
    vignetting: tuple[float, float] = (0.0, 0.5)
    defocus_px: tuple[float, float] = (0.0, 1.2)
    noise: tuple[float, float] = (0.0, 0.04)
    jpeg_quality: tuple[int, int] = (30, 95)
    raw_share: float = 0.2
    """Share of frames delivered without JPEG."""
    exposure_levels: tuple[float, float] = (110.0, 260.0)
    """Where the auto-exposure puts the brightest of the rope's crests and the wall (above 255 clips them)."""


@dataclass(frozen=True)
class FrameLook:
    """One randomised frame's look."""

    intrinsics: CameraIntrinsics
    lighting: Lighting
    light: str
    rope_look: RopeLook
    surface: str
    backdrop: Backdrop
    backdrop_kind: str
    wall_behind_m: float
    response: CameraResponse
    exposure_target: float = 220.0
    """Gray level the auto-exposure puts the brightest of the rope's crests and the wall at."""

    def exposed(self, rope_m: float | None, wall_m: float) -> "FrameLook":
        """This look with the light scaled as a camera's auto-exposure would: the brighter of the rope's crests
        (``rope_m`` away, None without a rope) and the wall (``wall_m``) reaches a random level around the top
        of the range (a little clipped, sometimes)."""
        torch, ambient = TORCH_GAIN * self.lighting.torch_power, 255.0 * self.lighting.ambient
        crest = 0.0 if rope_m is None else self.rope_look.albedo * (1 + self.rope_look.shine) * (torch / max(rope_m, 0.02)**2 + ambient)
        wall = self.backdrop.albedo * (torch / max(wall_m, 0.05)**2 + ambient)
        scale = self.exposure_target / max(crest, wall, 1e-6)
        lighting = self.lighting.model_copy(update={"torch_power": self.lighting.torch_power * scale, "ambient": self.lighting.ambient * scale})
        return replace(self, lighting=lighting)

    def conditions(self) -> dict[str, object]:
        """How the frame looks, for ``sweep.jsonl`` (figures are broken down by these)."""
        r = self.response
        return {"hfov_deg": round(math.degrees(2 * math.atan(self.intrinsics.width_px / 2 / self.intrinsics.fx_px)), 2),
                "exposure": round(self.exposure_target, 1),
                "light": self.light, "surface": self.surface, "backdrop": self.backdrop_kind,
                "torch_power": round(self.lighting.torch_power, 4), "ambient": round(self.lighting.ambient, 4),
                "gamma": round(r.gamma, 3), "white_balance_bgr": [round(g, 3) for g in r.white_balance_bgr],
                "vignetting": round(r.vignetting, 3), "defocus_px": round(r.defocus_px, 3), "noise": round(r.noise, 4),
                "jpeg_quality": r.jpeg_quality}


def draw_look(looks: Looks, base: Lighting, width_px: int, height_px: int, rng: np.random.Generator) -> FrameLook:
    """One frame's look: camera of the given size, light, rope surface, backdrop and camera response."""
    hfov_rad = math.radians(float(rng.uniform(*looks.hfov_deg)))
    fx_px = width_px / 2 / math.tan(hfov_rad / 2)
    intrinsics = CameraIntrinsics(width_px, height_px, fx_px, fx_px, width_px / 2, height_px / 2)
    light = str(rng.choice(looks.lights))
    if light == "torch":
        lighting = base.model_copy(update={"torch_power": float(rng.uniform(*looks.torch_power)), "ambient": float(rng.uniform(0.0, 0.05))})
    else:
        lighting = base.model_copy(update={"torch_power": float(rng.uniform(0.0, 0.15)), "ambient": float(rng.uniform(*looks.ambient))})
    surface = str(rng.choice(looks.surfaces))
    backdrop_kind = str(rng.choice(looks.backdrops))
    if backdrop_kind == "dark":
        backdrop = Backdrop(albedo=float(rng.uniform(0.1, 0.35)), tint_bgr=_tint(rng, 0.05))
        behind_m = float(rng.uniform(0.4, looks.wall_behind_cm[1] / 100))
    elif backdrop_kind == "grey":
        backdrop = Backdrop(albedo=float(rng.uniform(0.35, 0.75)), tint_bgr=_tint(rng, 0.07))
        behind_m = float(rng.uniform(looks.wall_behind_cm[0] / 100, 0.4))
    else:
        backdrop = Backdrop(albedo=float(rng.uniform(0.2, 0.6)), tint_bgr=_tint(rng, 0.1), clutter_seed=int(rng.integers(2**31)))
        behind_m = float(rng.uniform(looks.wall_behind_cm[0] / 100, looks.wall_behind_cm[1] / 100))
    gains = tuple(float(g) for g in 1.0 + rng.uniform(-looks.white_balance, looks.white_balance, 3))
    response = CameraResponse(
        gamma=float(rng.uniform(*looks.gamma)), white_balance_bgr=gains, vignetting=float(rng.uniform(*looks.vignetting)),
        defocus_px=float(rng.uniform(*looks.defocus_px)), noise=float(rng.uniform(*looks.noise)),
        jpeg_quality=None if rng.random() < looks.raw_share else int(rng.integers(looks.jpeg_quality[0], looks.jpeg_quality[1] + 1)))
    rope_look = replace(_jittered(ROPE_LOOKS[surface], looks.surface_jitter, rng),
                        wires=int(rng.integers(looks.wires[0], looks.wires[1] + 1)), wire_depth=float(rng.uniform(*looks.wire_depth)))
    return FrameLook(intrinsics, lighting, light, rope_look, surface,
                     backdrop, backdrop_kind, behind_m, response, float(rng.uniform(*looks.exposure_levels)))


def _tint(rng: np.random.Generator, spread: float) -> tuple[float, float, float]:
    """A wall's colour: each channel within ``spread`` of grey, the brightest at 1."""
    tint = 1.0 + rng.uniform(-spread, spread, 3)
    return tuple(float(c) for c in tint / tint.max())


def _jittered(look: RopeLook, jitter: float, rng: np.random.Generator) -> RopeLook:
    """A surface with each shading parameter scaled by a random factor within ``jitter`` either way."""
    def scaled(value: float, high: float = math.inf) -> float:
        return float(min(high, value * rng.uniform(1 - jitter, 1 + jitter)))

    return replace(look, albedo=scaled(look.albedo, 0.95), valley_shade=scaled(look.valley_shade, 0.9),
                   limb_shade=scaled(look.limb_shade, 0.9), shine=scaled(look.shine))
