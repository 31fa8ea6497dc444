"""The perception pipeline a mission selects by name: each job bound to its plugin, with the plugin's options."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import pluggy
from pydantic import BaseModel, ValidationError

from mission.load.mission_file import Mission, Ropes
from mission.types import (Defect, DefectKindSpec, Frame, Reading, RopeConstruction, RopeDetection, RopeGeometry, Telemetry,
                           TrustEnvelope, as_reading)
from mission.host.manager import PluginError, _only, defect_kinds, drone_backends, plugin_names, unknown_name_message


def options_model(pm: pluggy.PluginManager, name: str) -> type[BaseModel] | None:
    """The pydantic model of plugin ``name``'s options, or None if it has none."""
    return _only(pm, "ropescout_options_model", name)()


def options_for(pm: pluggy.PluginManager, name: str, raw: dict[str, Any], mission: Mission) -> Any:
    """Validate ``pipeline.options.<name>`` against the plugin's own model, with the mission as the validation's
    context (raises ``ValidationError``)."""
    model = options_model(pm, name)
    if model is None:
        return dict(raw)
    return model.model_validate(raw, context={"mission": mission})


def rope_geometry(ropes: Ropes) -> RopeGeometry:
    """The mission's rope section as perception sees it: the lay length and strands only where the mission
    file states them (the file's defaults, 65 mm and 8, are not any particular rope's)."""
    stated = ropes.model_fields_set
    return RopeGeometry(
        count=ropes.count, nominal_diameter_mm=ropes.nominal_diameter_mm, reference_diameter_mm=ropes.reference_mm,
        spacing_mm=ropes.spacing_mm, lay_length_mm=ropes.lay_length_mm if "lay_length_mm" in stated else None,
        strands=ropes.strands if "strands" in stated else None,
    )


def overlap(first: TrustEnvelope | None, second: TrustEnvelope | None) -> TrustEnvelope:
    """The envelope inside both (None: no bound)."""
    first, second = first or TrustEnvelope(), second or TrustEnvelope()
    ranges = [r for r in (first.distance_cm, second.distance_cm) if r is not None]
    widths = [w for w in (first.min_width_px, second.min_width_px) if w is not None]
    blurs = [b for b in (first.max_edge_blur_px, second.max_edge_blur_px) if b is not None]
    bearings = [b for b in (first.max_bearing_deg, second.max_bearing_deg) if b is not None]
    sigmas = [s for s in (first.max_relative_sigma, second.max_relative_sigma) if s is not None]
    return TrustEnvelope(
        distance_cm=(max(r[0] for r in ranges), min(r[1] for r in ranges)) if ranges else None,
        min_width_px=max(widths) if widths else None,
        whole_rope=first.whole_rope or second.whole_rope,
        max_edge_blur_px=min(blurs) if blurs else None,
        max_bearing_deg=min(bearings) if bearings else None,
        max_relative_sigma=min(sigmas) if sigmas else None,
    )


@dataclass
class Pipeline:
    """The perception jobs of one mission, each bound to the plugin the mission names for it, with the
    mission's rope geometry (what every job is told of the ropes) and a name for the set."""

    name: str
    recognise: Callable[..., list[RopeDetection] | None]
    distance: Callable[..., float | None]
    diameter: Callable[..., float | None]
    defect_callers: list[tuple[str, Callable[..., list[list[Defect]]], Any]]
    recognition_options: Any
    distance_options: Any
    diameter_options: Any
    ropes: RopeGeometry = RopeGeometry()
    defect_kinds: tuple[DefectKindSpec, ...] = ()
    """The kinds plugins registered (``ropescout_defect_kinds``), for the verdicts and the report."""
    distance_envelope: Callable[..., TrustEnvelope | None] = lambda **_: None
    diameter_envelope: Callable[..., TrustEnvelope | None] = lambda **_: None
    construction: Callable[..., RopeConstruction | None] = lambda **_: None

    @classmethod
    def from_mission(cls, pm: pluggy.PluginManager, mission: Mission) -> "Pipeline":
        """Bind each job to its named plugin. Raises ``PluginError`` for an unknown name."""
        spec = mission.pipeline
        problems = check_pipeline_names(pm, mission)
        if problems:
            raise PluginError("; ".join(message for _path, message in problems))

        def options(name: str) -> Any:
            try:
                return options_for(pm, name, spec.options.get(name, {}), mission)
            except ValidationError as exc:
                raise PluginError(f"pipeline.options.{name}: {exc.errors()[0]['msg']}") from exc

        return cls(
            name=pipeline_name(mission),
            recognise=_only(pm, "ropescout_recognise_ropes", spec.recognition),
            distance=_only(pm, "ropescout_estimate_distance", spec.distance),
            diameter=_only(pm, "ropescout_measure_diameter", spec.diameter),
            defect_callers=[(name, _only(pm, "ropescout_detect_defects", name), options(name)) for name in spec.defects],
            recognition_options=options(spec.recognition),
            distance_options=options(spec.distance),
            diameter_options=options(spec.diameter),
            ropes=rope_geometry(mission.ropes),
            defect_kinds=tuple(defect_kinds(pm)),
            distance_envelope=_only(pm, "ropescout_trust_envelope", spec.distance),
            diameter_envelope=_only(pm, "ropescout_trust_envelope", spec.diameter),
            construction=_only(pm, "ropescout_rope_construction", spec.distance),
        )

    def find_ropes(self, frame: Frame, telemetry: Telemetry | None) -> list[RopeDetection]:
        """The ropes the recognition plugin finds in ``frame``, left to right."""
        return list(self.recognise(frame=frame, telemetry=telemetry, ropes=self.ropes, options=self.recognition_options) or [])

    def distance_cm(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> float | None:
        """The distance plugin's range to ``detection`` in cm, or None."""
        reading = self.distance_reading(frame, detection, telemetry)
        return None if reading is None else reading.value

    def distance_reading(self, frame: Frame, detection: RopeDetection, telemetry: Telemetry | None) -> Reading | None:
        """The distance plugin's range to ``detection`` in cm with its uncertainty, or None."""
        return as_reading(self.distance(frame=frame, detection=detection, telemetry=telemetry, ropes=self.ropes, options=self.distance_options))

    def diameter_mm(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                    detections: Sequence[RopeDetection] = ()) -> float | None:
        """The diameter plugin's reading of ``detection`` in mm, or None (``detections``: see ``diameter_reading``)."""
        reading = self.diameter_reading(frame, detection, distance_cm, detections)
        return None if reading is None else reading.value

    def diameter_reading(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                         detections: Sequence[RopeDetection] = ()) -> Reading | None:
        """The diameter plugin's reading of ``detection`` in mm with its uncertainty, or None. ``detections``: every
        rope the frame's record holds, ``detection`` among them (empty: the host has no record of the frame)."""
        return as_reading(self.diameter(frame=frame, detection=detection, distance_cm=distance_cm, ropes=self.ropes,
                                        options=self.diameter_options, detections=list(detections)))

    def trust(self) -> TrustEnvelope:
        """Where the distance and the diameter plugins both say their readings hold (their envelopes' overlap)."""
        return overlap(self.distance_envelope(options=self.distance_options), self.diameter_envelope(options=self.diameter_options))

    def rope_construction(self) -> RopeConstruction | None:
        """What the distance plugin measured of the ropes' construction in the flight just flown, or None."""
        return self.construction(ropes=self.ropes, options=self.distance_options)

    def told_measured(self, construction: RopeConstruction | None) -> "Pipeline":
        """This pipeline with its ropes told what the flight measured of their construction (``RopeGeometry.measured``),
        for the flight's inspection."""
        return replace(self, ropes=replace(self.ropes, measured=construction))

    def defect_sources(self) -> list[tuple[str, "Pipeline"]]:
        """One pipeline per defect plugin, by its name, so that the inspection can pin a failure on its plugin."""
        return [(entry[0], replace(self, defect_callers=[entry])) for entry in self.defect_callers]

    def defects(self, frame: Frame, detection: RopeDetection, distance_cm: float | None,
                detections: Sequence[RopeDetection] = ()) -> list[Defect]:
        """Every selected defect detector's findings on one rope in one frame (``detections``: every rope the
        frame's record holds, ``detection`` among them; empty: the host has no record of the frame)."""
        found: list[Defect] = []
        for _name, caller, options in self.defect_callers:
            for result in caller(frame=frame, detection=detection, distance_cm=distance_cm, ropes=self.ropes, options=options,
                                 detections=list(detections)):
                found.extend(result or [])
        return found


def pipeline_name(mission: Mission) -> str:
    """The plugin set's name when one set does every job, else each job's plugin."""
    spec = mission.pipeline
    names = [spec.recognition, spec.distance, spec.diameter, *spec.defects]
    if len(set(names)) == 1:
        return names[0]
    return f"recognition={spec.recognition},distance={spec.distance},diameter={spec.diameter},defects={'+'.join(spec.defects)}"


def check_pipeline_names(pm: pluggy.PluginManager, mission: Mission) -> list[tuple[tuple[str | int, ...], str]]:
    """Problems with the plugin names of ``mission.pipeline`` and its drone backend as (path in the file, message)."""
    spec = mission.pipeline
    return check_plugin_names(pm, spec.recognition, spec.distance, spec.diameter, spec.defects, mission.drone.backend)


def check_plugin_names(
    pm: pluggy.PluginManager, recognition: Any, distance: Any, diameter: Any, defects: Sequence[Any], backend: Any
) -> list[tuple[tuple[str | int, ...], str]]:
    """Problems with plugin names as a mission gives them (raw values, checked before the rest of the file is
    valid, so that they come with every other problem) as (path in the file, message); raises nothing."""
    jobs: list[tuple[tuple[str | int, ...], Any, str]] = [
        (("pipeline", "recognition"), recognition, "ropescout_recognise_ropes"),
        (("pipeline", "distance"), distance, "ropescout_estimate_distance"),
        (("pipeline", "diameter"), diameter, "ropescout_measure_diameter"),
    ]
    jobs += [(("pipeline", "defects", i), name, "ropescout_detect_defects") for i, name in enumerate(defects)]
    problems = []
    for path, name, hook in jobs:
        known = plugin_names(pm, hook)
        if isinstance(name, str) and name not in known:
            problems.append((path, unknown_name_message(f"{path[1]} plugin", name, known)))
    backends = drone_backends(pm)
    if isinstance(backend, str) and backend not in backends:
        problems.append((("drone", "backend"), unknown_name_message("drone backend", backend, sorted(backends))))
    return problems
