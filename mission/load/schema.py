"""The JSON Schema of the mission file as users write it, for editors (``ropescout schema``).

It is ``Mission``'s schema with two changes: a ``stages`` entry is a stage name or a one-key mapping
``name: {parameters}`` (with each stage's parameter schema when the stage specs are known), and, when the
plugins' options models are given, ``pipeline.options`` lists each plugin's and ``sim`` is the simulator's.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from mission.load.mission_file import Mission, PipelineSettings, Stage
from mission.load.loader import SIM_SECTION
from mission.stages import StageSpec

DRAFT = "https://json-schema.org/draft/2020-12/schema"

_FREE_ENTRY = {
    "oneOf": [
        {"type": "string", "description": "A stage without parameters"},
        {
            "type": "object",
            "minProperties": 1,
            "maxProperties": 1,
            "additionalProperties": {"type": ["object", "null"]},
            "description": "A stage name with its parameters",
        },
    ]
}


def mission_json_schema(
    stages: dict[str, StageSpec] | None = None, options: dict[str, type[BaseModel]] | None = None
) -> dict[str, Any]:
    """The mission file's JSON Schema (draft 2020-12); ``stages`` adds each stage's parameters, ``options`` each
    plugin's options (plugin name -> its options model)."""
    specs = sorted((stages or {}).values(), key=lambda spec: spec.name)
    options = dict(sorted((options or {}).items()))
    models: list[type[BaseModel]] = list(dict.fromkeys([Mission, Stage, PipelineSettings, *(spec.params_model for spec in specs), *options.values()]))
    refs, combined = models_json_schema([(model, "validation") for model in models])
    defs = combined["$defs"]

    def def_name(model: type[BaseModel]) -> str:
        return refs[(model, "validation")]["$ref"].rsplit("/", 1)[-1]

    root = defs.pop(def_name(Mission))
    defs.pop(def_name(Stage))  # replaced by the form users write
    entry = {"oneOf": [form for spec in specs for form in _stage_forms(spec, refs[(spec.params_model, "validation")])]}
    root["properties"]["stages"]["items"] = entry if specs else _FREE_ENTRY
    root["properties"]["stages"]["description"] = "The stages in order; each is a stage name or 'name: {parameters}'"
    if SIM_SECTION in options:
        description = root["properties"][SIM_SECTION].get("description", "")
        root["properties"][SIM_SECTION] = {**refs[(options.pop(SIM_SECTION), "validation")], "description": description}
    if options:
        pipeline = defs[def_name(PipelineSettings)]
        pipeline["properties"]["options"] = {
            "type": "object",
            "description": pipeline["properties"]["options"].get("description", ""),
            "properties": {name: refs[(model, "validation")] for name, model in options.items()},
            "additionalProperties": False,
        }
    return {"$schema": DRAFT, **root, "$defs": defs}


def _stage_forms(spec: StageSpec, params_ref: dict[str, Any]) -> list[dict[str, Any]]:
    """The ways to write one stage: ``name: {parameters}``, and the bare name when no parameter is required."""
    optional = not any(field.is_required() for field in spec.params_model.model_fields.values())
    params = {"anyOf": [params_ref, {"type": "null"}]} if optional else params_ref
    with_params = {
        "type": "object",
        "properties": {spec.name: {"description": spec.description, **params}},
        "required": [spec.name],
        "additionalProperties": False,
    }
    return [{"const": spec.name, "description": spec.description}, with_params] if optional else [with_params]
