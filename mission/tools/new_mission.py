"""``ropescout new``: ask a technician for the building, the lift and its ropes, and write a commented mission file
that flies the default plugin set.

Each answer is checked against the field of the mission file it fills (type and range come from
``mission.load.mission_file``), so the written file always loads. Defaults that depend on the rope (lay length,
spacing) follow the diameter given before them.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import TypeAdapter, ValidationError
from pydantic.fields import FieldInfo

from mission.load.loader import error_text, shortest_flight_min
from mission.load.mission_file import Building, Construction, DroneSettings, Mission, Output, Ropes, Shaft

DEFAULT_CONSTRUCTION = "8x19 Seale"
"""The commonest lift rope (EN 12385-5)."""
LAY_LENGTH_DIAMETERS = 6.5
"""Lay length of a typical 8-strand lift rope, in nominal diameters."""
SPACING_DIAMETERS = 4.5
"""Centre-to-centre spacing offered by default, in nominal diameters."""

Ask = Callable[[str, str], str]
"""``ask(question, default) -> answer``; an empty answer takes the default."""
Answers = dict[str, Any]


@dataclass(frozen=True)
class _Question:
    key: str
    text: str
    default: Callable[[Answers], str]
    """The default, from the answers so far (the lay length and spacing follow the diameter)."""
    field: FieldInfo
    """The mission-file field the answer fills: its type and range check the answer."""
    check: Callable[[Any, Answers], str | None] = lambda value, answers: None
    """A further check of the value against the answers so far: why it will not do, or None."""

    def validate(self, reply: str, answers: Answers) -> Any:
        """The answer as the field's type; raises ``ValueError`` saying why it will not do."""
        try:
            value = TypeAdapter(Annotated[self.field.annotation, self.field]).validate_python(reply)
        except ValidationError as exc:
            raise ValueError(error_text(exc.errors()[0])) from None
        reason = self.check(value, answers)
        if reason:
            raise ValueError(reason)
        return value


def _fixed(text: str) -> Callable[[Answers], str]:
    return lambda answers: text


def _within_budget(rope_length_m: float, answers: Answers) -> str | None:
    """Why one flight at the default speeds and budget cannot cover this rope, or None."""
    drone = DroneSettings()
    if shortest_flight_min(rope_length_m, drone) <= drone.flight_budget_min:
        return None
    longest = drone.flight_budget_min / shortest_flight_min(1.0, drone)
    return (
        f"one {drone.flight_budget_min:g}-minute flight can climb and come down at most {longest:g} m of rope; "
        "split the shaft into several missions"
    )


def _construction_problem(text: str, answers: Answers) -> str | None:
    """Why a construction will not do, or None."""
    try:
        Construction.parse(text)
    except ValueError as exc:
        return str(exc)
    return None


def _wider_than_the_rope(spacing_mm: float, answers: Answers) -> str | None:
    if answers["count"] > 1 and spacing_mm <= answers["diameter"]:
        return f"ropes {spacing_mm:g} mm apart centre to centre would touch: they are {answers['diameter']:g} mm thick"
    return None


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower() or "shaft-inspection"


def _round_to(value: float, step: float) -> str:
    return f"{max(step, round(value / step) * step):g}"


_QUESTIONS = [
    _Question("building", "Building (for the report)", _fixed("unnamed building"), Building.model_fields["name"]),
    _Question("lift", "Lift, as the building names it", _fixed("lift 1"), Building.model_fields["lift"]),
    _Question("mission", "Mission name", lambda a: _slug(f"{a['building']} {a['lift']}"), Mission.model_fields["mission"]),
    _Question("count", "Number of hoist ropes", _fixed("4"), Ropes.model_fields["count"]),
    _Question("diameter", "Nominal rope diameter in mm", _fixed("10"), Ropes.model_fields["nominal_diameter_mm"]),
    _Question(
        "construction", "Rope construction (strands x wires per strand, e.g. 8x19 Seale, 6x19 Filler)",
        _fixed(DEFAULT_CONSTRUCTION), Ropes.model_fields["construction"], _construction_problem,
    ),
    _Question(
        "lay", "Lay length in mm (rope length of one turn of a strand; about 6.5 diameters)",
        lambda a: _round_to(LAY_LENGTH_DIAMETERS * a["diameter"], 1), Ropes.model_fields["lay_length_mm"],
    ),
    _Question(
        "spacing", "Rope spacing in mm, centre to centre, where the drone flies",
        lambda a: _round_to(SPACING_DIAMETERS * a["diameter"], 5), Ropes.model_fields["spacing_mm"], _wider_than_the_rope,
    ),
    _Question(
        "length", "Rope length to inspect in m (about the building height)", _fixed("12"),
        Building.model_fields["rope_length_m"], _within_budget,
    ),
    _Question("width", "Shaft width in m (across the camera's view)", _fixed("1.8"), Shaft.model_fields["width_m"]),
    _Question("depth", "Shaft depth in m (from the drone's wall to the ropes' wall)", _fixed("1.6"), Shaft.model_fields["depth_m"]),
    _Question("output", "Folder for the flight recordings and reports", _fixed("flights"), Output.model_fields["dir"]),
]


def new_mission(ask: Ask) -> str:
    """Interview a technician through ``ask`` and return the YAML text of a mission that loads."""
    answers: Answers = {}
    for question in _QUESTIONS:
        answers[question.key] = _answer(ask, question, answers)
    text = {key: json.dumps(answers[key], ensure_ascii=False) for key in ("mission", "building", "lift", "construction", "output")}
    return _TEMPLATE.format(
        **text,
        length=answers["length"],
        width=answers["width"],
        depth=answers["depth"],
        count=answers["count"],
        diameter=answers["diameter"],
        lay=answers["lay"],
        spacing=answers["spacing"],
        budget=DroneSettings().flight_budget_min,
    )


def _answer(ask: Ask, question: _Question, answers: Answers) -> Any:
    """Ask until the answer will do; a bad answer is asked again with the reason in front."""
    prompt = question.text
    default = question.default(answers)
    while True:
        reply = ask(prompt, default).strip() or default
        try:
            return question.validate(reply, answers)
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
  name: {building}
  lift: {lift}
  rope_length_m: {length:g}
  shaft:
    width_m: {width:g}        # across the camera's view
    depth_m: {depth:g}        # from the drone's wall to the ropes' wall

# The hoist ropes, all alike, side by side in a plane facing the drone (millimetres).
ropes:
  count: {count}
  numbered_from: left        # rope 1 is the leftmost as the drone faces the ropes (or: right)
  nominal_diameter_mm: {diameter:g}    # catalogue diameter; add reference_diameter_mm if it was measured at installation
  construction: {construction}   # decides the broken wires that discard it (ISO 4309)
  spacing_mm: {spacing:g}          # centre to centre of neighbouring ropes
  lay_length_mm: {lay:g}        # rope length of one full turn of a strand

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

# Which plugin does each perception job: 'default' is ropescout's own set, 'paper' the published method
# it is measured against (`ropescout plugins` lists what is installed).
pipeline:
  recognition: default
  distance: default
  diameter: default
  defects: [default]

# After the flight: who signs the report, and the diameter loss that condemns a rope, in % of its
# reference diameter (lifts 6, cranes 10); from monitor_pct the report asks to watch it.
inspection:
  inspector: ""
  undersize_pct: 6
  monitor_pct: 4

output:
  dir: {output}    # each flight gets its own folder under this one

# The simulated shaft (a real drone ignores it). To test the inspection, place defects on the ropes, e.g.
#   defects:
#     - {{rope: 1, kind: rust, from_m: 4.0, to_m: 4.4, severity: 0.8}}
sim:
  seed: 0
"""
