"""The simulator's labelled-frames sweep behind ropescout dataset: rendered frames of randomised shafts, with exact labels."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pluggy

from mission.api import (
    CAMERA_FILE,
    DEFECT_KINDS,
    EXIT_COMPLETE,
    LABELS_FILE,
    Camera,
    CameraIntrinsics,
    CliCommand,
    Mission,
    UsageError,
    camera_record,
    load_mission,
    plugin_catalogue,
    position_class,
)
from mission.sim.looks import FrameLook, Looks, draw_look
from mission.sim.render import Pose, blackout_view, render_view, rope_truth_in_view
from mission.sim.scene import Distractor, Scene
from mission.sim.settings import Lighting, PlacedDefect, SimSettings

SWEEP_FILE = "sweep.jsonl"
ABSENT_CONTENTS = ("black", "wall", "rail", "cable")
"""What a rope-absent frame shows, in turn: a black frame, a bare wall, a guide rail, a travelling cable."""
COLOUR_KINDS = ("rust", "rouge")
COLOUR_GAP_M = 0.01
"""Clear rope between a rust and a rouge patch on one rope in a frame."""
DISTRACTOR_WIDTH_MM = {"rail": (50.0, 90.0), "cable": (30.0, 60.0)}


@dataclass(frozen=True)
class Sweep:
    """The ranges each simulated frame's conditions are drawn from (uniformly, unless a name says otherwise).

    The mission gives the camera, the strands and lay length, the shaft and the base lighting; the sweep
    varies the rest. Rope-absent frames are every ``1/absent_share``-th frame, cycling through
    ``ABSENT_CONTENTS``.
    """

    distance_cm: tuple[float, float] = (10.0, 40.0)
    """Camera to the aimed rope's axis."""
    rope_count: tuple[int, int] = (1, 6)
    diameter_mm: tuple[float, float] = (8.0, 16.0)
    gap_mm: tuple[float, float] = (15.0, 60.0)
    """Clear space between neighbouring ropes (spacing = diameter + gap)."""
    view_margin_frac: float = 0.02
    """The aimed rope's axis lands anywhere across the view but this fraction of its width from an edge."""
    yaw_deg: float = 4.0
    roll_deg: float = 4.0
    blur_share: float = 0.3
    blur_px: tuple[int, int] = (3, 9)
    """Length of the horizontal or vertical motion-blur kernel."""
    noise_levels: tuple[float, ...] = (0.0, 0.01, 0.02, 0.03)
    """Sensor noise (fraction of white) is one of these: the renderer keeps one noise bank per level."""
    jpeg_quality: tuple[int, int] | None = (40, 95)
    torch_factor: tuple[float, float] = (0.6, 1.5)
    """Torch power as a factor on the mission's."""
    absent_share: float = 0.2
    distractor_share: float = 0.1
    """Share of rope frames with a rail or cable hanging behind, beside the ropes."""
    defect_share: float = 0.2
    """Chance that a rope carries each defect kind."""
    undersize_loss: tuple[float, float] = (0.06, 0.20)
    colour_severity: tuple[float, float] = (0.4, 1.0)
    looks: Looks | None = None
    """The randomised mode: each frame also draws its camera's field of view, its rope's construction, width
    in the image and surface, the light, the wall behind and the camera's response from these (``looks``);
    ``distance_cm``, ``diameter_mm``, ``torch_factor``, ``noise_levels`` and ``jpeg_quality`` then give way
    to it, and each label carries its camera."""


RANDOMISED = Sweep(looks=Looks(), roll_deg=8.0)
"""The sweep that does not flatter us: every look of ``Looks``, the ropes' outline following their strands."""


@dataclass(frozen=True)
class LabelledFrame:
    """One simulated frame: the image, its ``labels.jsonl`` object and its ``sweep.jsonl`` object."""

    image: np.ndarray
    label: dict[str, Any]
    conditions: dict[str, Any]


@dataclass(frozen=True)
class _Sensor:
    """The camera and light of one frame."""

    lighting: Lighting
    noise: float
    jpeg_quality: int | None
    blur_px: tuple[int, int] | None


def camera_intrinsics(camera: Camera) -> CameraIntrinsics:
    """The pinhole intrinsics of a mission's camera section."""
    return CameraIntrinsics.from_fov(camera.width_px, camera.height_px, camera.hfov_deg, camera.vfov_deg)


def labelled_frames(mission: Mission, count: int, seed: int, sweep: Sweep = Sweep()) -> Iterator[LabelledFrame]:
    """``count`` simulated frames with their labels; frame ``i`` depends only on (``seed``, ``i``)."""
    intrinsics = camera_intrinsics(mission.drone.camera)
    for index in range(count):
        rng = np.random.default_rng([seed, index])
        if math.floor((index + 1) * sweep.absent_share) > math.floor(index * sweep.absent_share):
            content = ABSENT_CONTENTS[math.floor(index * sweep.absent_share) % len(ABSENT_CONTENTS)]
        else:
            content = "ropes"
        look = None if sweep.looks is None else draw_look(sweep.looks, SimSettings.of(mission).lighting, intrinsics.width_px, intrinsics.height_px, rng)
        yield _labelled_frame(mission, f"{index:06d}.png", content, rng, sweep, intrinsics, look)


def write_dataset(mission: Mission, out_dir: Path, count: int, seed: int, sweep: Sweep = Sweep()) -> int:
    """Write ``count`` labelled frames (PNG, ``labels.jsonl``, ``camera.json``, ``sweep.jsonl``) to ``out_dir``."""
    out_dir = Path(out_dir)
    if (out_dir / LABELS_FILE).exists():
        raise FileExistsError(f"{out_dir / LABELS_FILE}: already exists; write the dataset to a new folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    intrinsics = camera_intrinsics(mission.drone.camera)
    (out_dir / CAMERA_FILE).write_text(json.dumps(camera_record(intrinsics)) + "\n", encoding="utf-8")
    with open(out_dir / LABELS_FILE, "w", encoding="utf-8") as labels, open(out_dir / SWEEP_FILE, "w", encoding="utf-8") as sweeps:
        for frame in labelled_frames(mission, count, seed, sweep):
            cv2.imwrite(str(out_dir / frame.label["image"]), frame.image)
            labels.write(json.dumps(frame.label) + "\n")
            sweeps.write(json.dumps(frame.conditions) + "\n")
    return count


def _labelled_frame(mission: Mission, name: str, content: str, rng: np.random.Generator, sweep: Sweep,
                    intrinsics: CameraIntrinsics, look: FrameLook | None = None) -> LabelledFrame:
    """Render one frame of the given content (with its randomised ``look``, if any) and label it."""
    sensor = _draw_sensor(mission, rng, sweep, look)
    if look is not None:
        intrinsics = look.intrinsics
    conditions: dict[str, Any] = {"image": name, "content": content}
    if content == "black":
        image = blackout_view(intrinsics, rng, sensor.noise, sensor.jpeg_quality)
        ropes: list[dict[str, Any]] = []
    else:
        scene, pose, placed = _ropes_scene(mission, rng, sweep, intrinsics, look) if content == "ropes" else \
            _empty_scene(mission, content, rng, sweep, intrinsics, look)
        if look is not None:
            distance_m = placed["distance_cm"] / 100
            look = look.exposed(distance_m if content == "ropes" else None, distance_m + (0.0 if content == "wall" else look.wall_behind_m))
            sensor = replace(sensor, lighting=look.lighting)
        image = render_view(scene, pose, intrinsics, sensor.lighting, rng, sensor.noise, sensor.jpeg_quality, sensor.blur_px)
        construction = {"strands": scene.strands, "lay_length_mm": round(1000 * scene.lay_length_m, 3)}
        ropes = [_rounded(rope | construction) for rope in rope_truth_in_view(scene, pose, intrinsics)]
        conditions |= placed | {"yaw_deg": round(math.degrees(pose.yaw_rad), 3), "roll_deg": round(math.degrees(pose.roll_rad), 3)}
    if look is not None:
        image = look.response.apply(image, rng)
        conditions |= look.conditions()
    else:
        conditions |= {"noise": sensor.noise, "jpeg_quality": sensor.jpeg_quality, "torch_power": round(sensor.lighting.torch_power, 4)}
    conditions["blur_px"] = sensor.blur_px
    label = {"image": name, "ropes": ropes, "position_class": _centre_position_class(ropes, intrinsics)}
    if look is not None:
        label["camera"] = camera_record(intrinsics)
    return LabelledFrame(image, label, conditions)


def _draw_sensor(mission: Mission, rng: np.random.Generator, sweep: Sweep, look: FrameLook | None) -> _Sensor:
    """Torch power, noise, JPEG quality and motion blur of one frame (a randomised look brings its own light,
    and its camera response adds the noise and JPEG after rendering)."""
    if look is None:
        lighting = SimSettings.of(mission).lighting
        torch_power = lighting.torch_power * float(rng.uniform(*sweep.torch_factor))
        noise = float(rng.choice(sweep.noise_levels))
        quality = None if sweep.jpeg_quality is None else int(rng.integers(sweep.jpeg_quality[0], sweep.jpeg_quality[1] + 1))
    blur_px = None
    if rng.random() < sweep.blur_share:
        length_px = int(rng.integers(sweep.blur_px[0], sweep.blur_px[1] + 1))
        blur_px = (length_px, 1) if rng.random() < 0.5 else (1, length_px)
    if look is not None:
        return _Sensor(look.lighting, 0.0, None, blur_px)
    return _Sensor(lighting.model_copy(update={"torch_power": min(10.0, torch_power)}), noise, quality, blur_px)


def _ropes_scene(mission: Mission, rng: np.random.Generator, sweep: Sweep, intrinsics: CameraIntrinsics,
                 look: FrameLook | None = None) -> tuple[Scene, Pose, dict[str, Any]]:
    """A shaft of this frame's ropes (with defects near the camera's height, maybe a distractor beside them)
    and a pose aimed at one of them."""
    count = int(rng.integers(sweep.rope_count[0], sweep.rope_count[1] + 1))
    looks = sweep.looks
    diameter_mm = float(rng.uniform(*(sweep.diameter_mm if looks is None else looks.diameter_mm)))
    spacing_mm = diameter_mm + float(rng.uniform(*sweep.gap_mm))
    z_m = _camera_height_m(mission, rng)
    construction: dict[str, Any] = {}
    if looks is not None:
        strands = int(rng.integers(looks.strands[0], looks.strands[1] + 1))
        construction = {"strands": strands, "lay_length_mm": diameter_mm * float(rng.uniform(*looks.lay_diameters))}
    ropes = mission.ropes.model_copy(update={"count": count, "nominal_diameter_mm": diameter_mm,
                                            "reference_diameter_mm": None, "spacing_mm": spacing_mm} | construction)
    defects = [d for rope in range(count) for d in _placed_defects(rope, z_m, rng, sweep)]
    if look is not None and look.surface == "rouged":  # fretting dust all over: rouge wherever the rope is in view
        defects = [d for d in defects if d.kind != "rouge"] + [PlacedDefect(rope=rope, kind="rouge", from_m=0.0, to_m=mission.building.rope_length_m,
                                                                            severity=float(rng.uniform(0.5, 0.8))) for rope in range(count)]
    frame_mission = mission.model_copy(update={"ropes": ropes, "sim": {**mission.sim, "defects": [d.model_dump() for d in defects]}})
    scene = Scene.from_mission(frame_mission, seed=int(rng.integers(2**31)))
    if look is not None:
        scene = replace(scene, look=look.rope_look, backdrop=look.backdrop,
                        shaft_depth_m=scene.rope_y_m + look.wall_behind_m)
    if rng.random() < sweep.distractor_share:
        scene = replace(scene, distractors=(_distractor_beside(scene, rng),))
    aimed = int(rng.integers(count))
    distance_cm = float(rng.uniform(*sweep.distance_cm)) if looks is None else _distance_for_width_cm(looks, diameter_mm, intrinsics, rng)
    pose = _aimed_pose(scene.rope_x_m[aimed], scene.rope_y_m, distance_cm / 100, z_m, rng, sweep, intrinsics)
    placed = {"rope_count": count, "diameter_mm": round(diameter_mm, 3), "spacing_mm": round(spacing_mm, 3),
              "distance_cm": round(distance_cm, 3), "distractor": scene.distractors[0].kind if scene.distractors else None,
              "strands": scene.strands, "lay_length_mm": round(1000 * scene.lay_length_m, 3),
              "width_px": round(intrinsics.fx_px * diameter_mm / (10 * distance_cm), 2)}
    return scene, pose, placed


def _distance_for_width_cm(looks: Looks, diameter_mm: float, intrinsics: CameraIntrinsics, rng: np.random.Generator) -> float:
    """The distance at which the aimed rope is a width drawn log-uniformly from ``looks.rope_width_px`` (at most
    60 % of the view), kept within ``looks.distance_cm``."""
    low_px, high_px = looks.rope_width_px[0], min(looks.rope_width_px[1], 0.6 * intrinsics.width_px)
    width_px = math.exp(rng.uniform(math.log(low_px), math.log(max(high_px, low_px))))
    distance_cm = intrinsics.fx_px * diameter_mm / width_px / 10
    return float(min(max(distance_cm, looks.distance_cm[0]), looks.distance_cm[1]))


def _empty_scene(mission: Mission, content: str, rng: np.random.Generator, sweep: Sweep, intrinsics: CameraIntrinsics,
                 look: FrameLook | None = None) -> tuple[Scene, Pose, dict[str, Any]]:
    """A shaft without ropes, and a pose facing its back wall or a rail or cable hanging where ropes would."""
    base = Scene.from_mission(mission, seed=int(rng.integers(2**31)))
    scene = replace(base, rope_x_m=(), strand_phase_rad=(), defects=())
    if look is not None:
        scene = replace(scene, backdrop=look.backdrop, shaft_depth_m=scene.rope_y_m + look.wall_behind_m)
    z_m = _camera_height_m(mission, rng)
    if content == "wall":
        distance_m = float(rng.uniform(0.1, 0.6))
        half_width_m = scene.shaft_width_m / 2 - 0.2
        pose = Pose(float(rng.uniform(-half_width_m, half_width_m)), scene.shaft_depth_m - distance_m, z_m,
                    _tilt_rad(rng, sweep.yaw_deg), _tilt_rad(rng, sweep.roll_deg))
        return scene, pose, {"distance_cm": round(100 * distance_m, 3)}
    width_m = float(rng.uniform(*DISTRACTOR_WIDTH_MM[content])) / 1000
    scene = replace(scene, distractors=(Distractor(content, 0.0, scene.rope_y_m, width_m),))
    distance_cm = float(rng.uniform(*sweep.distance_cm))
    pose = _aimed_pose(0.0, scene.rope_y_m, distance_cm / 100, z_m, rng, sweep, intrinsics)
    return scene, pose, {"distance_cm": round(distance_cm, 3), "width_mm": round(1000 * width_m, 3)}


def _camera_height_m(mission: Mission, rng: np.random.Generator) -> float:
    """A height along the inspected rope, clear of the floor."""
    return float(rng.uniform(0.6, max(1.0, mission.building.rope_length_m - 0.6)))


def _tilt_rad(rng: np.random.Generator, limit_deg: float) -> float:
    return math.radians(float(rng.uniform(-limit_deg, limit_deg)))


def _aimed_pose(target_x_m: float, target_y_m: float, distance_m: float, z_m: float, rng: np.random.Generator,
                sweep: Sweep, intrinsics: CameraIntrinsics) -> Pose:
    """A slightly yawed and rolled camera ``distance_m`` from a vertical line, which it sees at a random column."""
    margin_px = sweep.view_margin_frac * intrinsics.width_px
    u_px = float(rng.uniform(margin_px, intrinsics.width_px - 1 - margin_px))
    yaw_rad = _tilt_rad(rng, sweep.yaw_deg)
    bearing_rad = yaw_rad + math.atan((u_px - intrinsics.cx_px) / intrinsics.fx_px)
    return Pose(target_x_m - distance_m * math.sin(bearing_rad), target_y_m - distance_m * math.cos(bearing_rad),
                z_m, yaw_rad, _tilt_rad(rng, sweep.roll_deg))


def _placed_defects(rope: int, z_m: float, rng: np.random.Generator, sweep: Sweep) -> list[PlacedDefect]:
    """Each defect kind on ``rope`` with chance ``defect_share``, in view of a camera at height ``z_m``.

    Under-size spans the middle row (where the label's diameter is taken); colour patches and broken wires
    lie within a few centimetres of it, a rouge patch beside a rust one rather than over it."""
    placed = []
    for kind in DEFECT_KINDS:
        if rng.random() >= sweep.defect_share:
            continue
        if kind == "undersize":
            low_m, high_m = z_m - rng.uniform(0.1, 0.5), z_m + rng.uniform(0.1, 0.5)
            severity = rng.uniform(*sweep.undersize_loss)
        elif kind == "broken_wire":
            low_m = z_m + rng.uniform(-0.05, 0.03)
            high_m, severity = low_m + rng.uniform(0.005, 0.03), 0.7
        else:
            centre_m, half_m = z_m + rng.uniform(-0.05, 0.05), rng.uniform(0.01, 0.08)
            low_m, high_m = _clear_of_colour(centre_m - half_m, centre_m + half_m, placed)
            severity = rng.uniform(*sweep.colour_severity)
        placed.append(PlacedDefect(rope=rope, kind=kind, from_m=max(0.0, float(low_m)), to_m=float(high_m), severity=float(severity)))
    return placed


def _clear_of_colour(low_m: float, high_m: float, placed: list[PlacedDefect]) -> tuple[float, float]:
    """The heights of a colour patch moved just past the colour patch it would overlap: the one painted last
    covers the other, which no camera could then see, yet its label would say it is there."""
    for other in placed:
        if other.kind in COLOUR_KINDS and low_m < other.to_m + COLOUR_GAP_M and high_m > other.from_m - COLOUR_GAP_M:
            length_m = high_m - low_m
            above = low_m + high_m >= other.from_m + other.to_m
            low_m = other.to_m + COLOUR_GAP_M if above else other.from_m - COLOUR_GAP_M - length_m
            high_m = low_m + length_m
    return low_m, high_m


def _distractor_beside(scene: Scene, rng: np.random.Generator) -> Distractor:
    """A rail or cable hanging behind the rope plane, just beyond the outermost rope on a random side."""
    kind = str(rng.choice(["rail", "cable"]))
    width_m = float(rng.uniform(*DISTRACTOR_WIDTH_MM[kind])) / 1000
    side = 1.0 if rng.random() < 0.5 else -1.0
    outer_m = max(scene.rope_x_m) if side > 0 else min(scene.rope_x_m)
    x_m = outer_m + side * (scene.nominal_radius_m + width_m / 2 + float(rng.uniform(0.02, 0.15)))
    y_m = min(scene.rope_y_m + float(rng.uniform(0.05, 0.3)), scene.shaft_depth_m - 0.05)
    return Distractor(kind, x_m, y_m, width_m)


def _rounded(rope: dict[str, Any]) -> dict[str, Any]:
    """A rope label with its lengths rounded to a thousandth (px, cm, mm)."""
    return {key: round(value, 3) if isinstance(value, float) else value for key, value in rope.items()}


def _centre_position_class(ropes: list[dict[str, Any]], intrinsics: CameraIntrinsics) -> int | None:
    """The position class of the labelled rope whose axis is nearest the image centre, or None with no rope."""
    if not ropes:
        return None
    nearest = min(ropes, key=lambda rope: abs(rope["center_x_px"] - intrinsics.cx_px))
    return position_class(nearest["left_px"], nearest["right_px"], intrinsics.width_px)


def _dataset_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", type=Path, metavar="MISSION.yaml", help="gives the camera, the ropes' lay and the shaft")
    parser.add_argument("--out", type=Path, required=True, help="new folder for the images, labels.jsonl and camera.json")
    parser.add_argument("--frames", type=int, default=500, help="how many frames (default 500)")
    parser.add_argument("--seed", type=int, help="sweep seed (default: the mission's sim.seed)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="override a mission value")
    parser.add_argument("--randomise", action="store_true",
                        help="also draw each frame's field of view, rope construction, width, surface, light, backdrop and camera response")


def _run_dataset(args: argparse.Namespace, pm: pluggy.PluginManager) -> int:
    if args.frames < 1:
        raise UsageError(f"--frames must be at least 1, not {args.frames}")
    mission = load_mission(args.mission, plugin_catalogue(pm), overrides=args.set).mission
    seed = SimSettings.of(mission).seed if args.seed is None else args.seed
    count = write_dataset(mission, args.out, args.frames, seed, RANDOMISED if args.randomise else Sweep())
    camera = mission.drone.camera
    print(f"wrote {count} labelled frames ({camera.width_px}x{camera.height_px}, seed {seed}) to {args.out}")
    return EXIT_COMPLETE


DATASET_COMMAND = CliCommand("dataset", "export labelled frames from the simulator", _dataset_arguments, _run_dataset)
