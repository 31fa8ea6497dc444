"""``ropescout new``: ask a technician the paper's few inputs and write a commented mission file.

Each answer is checked against the field of the mission file it fills (type and range come from
``mission.load.mission_file``), so the written file always loads.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import TypeAdapter, ValidationError
from pydantic.fields import FieldInfo

from mission.load.loader import error_text, shortest_flight_min
from mission.load.mission_file import Building, DroneSettings, Mission, Output, Ropes, Shaft

Ask = Callable[[str, str], str]
"""``ask(question, default) -> answer``; an empty answer takes the default."""


@dataclass(frozen=True)
class _Question:
    key: str
    text: str
    default: str
    field: FieldInfo
    """The mission-file field the answer fills: its type and range check the answer."""
    check: Callable[[Any], str | None] = lambda value: None
    """A further check of the value: why it will not do, or None."""

    def validate(self, reply: str) -> Any:
        """The answer as the field's type; raises ``ValueError`` saying why it will not do."""
        try:
            value = TypeAdapter(Annotated[self.field.annotation, self.field]).validate_python(reply)
        except ValidationError as exc:
            raise ValueError(error_text(exc.errors()[0])) from None
        reason = self.check(value)
        if reason:
            raise ValueError(reason)
        return value


def _within_budget(rope_length_m: float) -> str | None:
    """Why one flight at the default speeds and budget cannot cover this rope, or None."""
    drone = DroneSettings()
    if shortest_flight_min(rope_length_m, drone) <= drone.flight_budget_min:
        return None
    longest = drone.flight_budget_min / shortest_flight_min(1.0, drone)
    return (
        f"one {drone.flight_budget_min:g}-minute flight can climb and come down at most {longest:g} m of rope; "
        "split the shaft into several missions"
    )


_QUESTIONS = [
    _Question("mission", "Mission name", "shaft-inspection", Mission.model_fields["mission"]),
    _Question("count", "Number of hoist ropes", "4", Ropes.model_fields["count"]),
    _Question("diameter", "Nominal rope diameter in mm", "10", Ropes.model_fields["nominal_diameter_mm"]),
    _Question(
        "length",
        "Rope length to inspect in m (about the building height)",
        "12",
        Building.model_fields["rope_length_m"],
        _within_budget,
    ),
    _Question("width", "Shaft width in m (across the camera's view)", "1.8", Shaft.model_fields["width_m"]),
    _Question("depth", "Shaft depth in m (from the drone's wall to the ropes' wall)", "1.6", Shaft.model_fields["depth_m"]),
    _Question("output", "Folder for the flight recordings and reports", "flights", Output.model_fields["dir"]),
]


def new_mission(ask: Ask) -> str:
    """Interview a technician through ``ask`` and return the YAML text of a mission that loads."""
    answers = {question.key: _answer(ask, question) for question in _QUESTIONS}
    return _TEMPLATE.format(
        mission=json.dumps(answers["mission"], ensure_ascii=False),
        length=answers["length"],
        width=answers["width"],
        depth=answers["depth"],
        count=answers["count"],
        diameter=answers["diameter"],
        output=json.dumps(answers["output"], ensure_ascii=False),
        budget=DroneSettings().flight_budget_min,
    )


def _answer(ask: Ask, question: _Question) -> Any:
    """Ask until the answer will do; a bad answer is asked again with the reason in front."""
    prompt = question.text
    while True:
        reply = ask(prompt, question.default).strip() or question.default
        try:
            return question.validate(reply)
        except ValueError as exc:
            prompt = f"That will not do: {exc}.\n{question.text}"


_TEMPLATE = """\
# ropescout mission: fly up the lift shaft along the hoist ropes, record them, and report which rope
# is rusted, rouged or under-sized, and at what height.
#   check it:   ropescout validate THIS_FILE
#   fly it:     ropescout run THIS_FILE
#   every key:  ropescout schema

mission: {mission}   # names the flight folder and the report

# The building: how much rope to inspect above the take-off point, and the shaft around the ropes (metres).
building:
  rope_length_m: {length:g}
  shaft:
    width_m: {width:g}        # across the camera's view
    depth_m: {depth:g}        # from the drone's wall to the ropes' wall

# The hoist ropes, all alike, side by side in a plane facing the drone (millimetres).
ropes:
  count: {count}
  nominal_diameter_mm: {diameter:g}    # catalogue diameter; add reference_diameter_mm if it was measured at installation
  spacing_mm: 45             # centre to centre of neighbouring ropes
  lay_length_mm: 65          # rope length of one full turn of a strand

# The drone: 'sim' is the simulator; `ropescout plugins` lists the installed backends.
drone:
  backend: sim
  flight_budget_min: {budget:g}    # the whole flight, descent included

# What the drone does, in order. A stage can take parameters, e.g.  - takeoff: {{height_m: 1.0}}
stages:
  - takeoff                  # arm and climb to the hover height
  - acquire_rope             # approach until the ropes are centred
  - track_up                 # climb along the ropes to the top of the rope length
  - land                     # come back down and land
  - inspect                  # after landing: find the defects in the recording

# Which plugin does each perception job; 'paper' is the published method.
pipeline:
  recognition: paper
  distance: paper
  defects: [paper]

# After the flight: the diameter loss that condemns a rope, in % of its diameter (lifts 6, cranes 10).
inspection:
  undersize_pct: 6

output:
  dir: {output}    # each flight gets its own folder under this one

# The simulated shaft (a real drone ignores it). To test the inspection, place defects on the ropes, e.g.
#   defects:
#     - {{rope: 1, kind: rust, from_m: 4.0, to_m: 4.4, severity: 0.8}}
sim:
  seed: 0
"""
