"""Verdicts on each rope by the discard criteria for lift ropes, every reason naming its rule and its source.

A rope is ``replace`` when any criterion says discard, else ``not inspected`` when some of its length was never
seen (nobody can call unseen rope ok), else ``monitor`` when any criterion asks for a closer look, else ``ok``.

- Diameter: the smallest value of the diameter profile (a median over a short stretch, never one frame's
  reading) against the reference diameter (the nominal unless the mission gives one measured at installation):
  discard at ``inspection.undersize_pct`` below it (6 %, EN 12385-5 / ISO 4344 practice for lifts), monitor
  from ``inspection.monitor_pct``; monitor too when the diameter was not measured at all.
- Broken wires: the visible broken wires counted over any 6 d and any 30 d of rope (d the nominal diameter)
  against ISO 4309's numbers for the rope's construction (its rope category, from the load-bearing wires in the
  outer strands), or the mission's own numbers; any broken wire asks to monitor.
- Rust, rouge and any kind a plugin registers: by extent, an ``ExtentRule``: monitor from a severity, discard
  when at least ``replace_severity`` over at least ``replace_extent_d`` diameters of rope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

from mission.load.mission_file import Construction, ExtentRuleSettings, Mission
from mission.types import DefectKindSpec, ExtentRule

Span = tuple[float, float]

OK, MONITOR, REPLACE, NOT_INSPECTED = "ok", "monitor", "replace", "not inspected"
VERDICTS = (OK, MONITOR, REPLACE, NOT_INSPECTED)
RANK = {OK: 0, MONITOR: 1, NOT_INSPECTED: 2, REPLACE: 3}
"""Which verdict wins when criteria disagree."""

DIAMETER_SOURCE = "EN 12385-5 / ISO 4344 practice for lift ropes"
BROKEN_WIRE_SOURCE = "ISO 4309:2010, table 3 (single-layer ropes over steel sheaves, classes M1 to M4 or unknown)"
UNSEEN_GAP_M = 0.01
"""Unseen stretches shorter than this (between two overlapping views' rounding) are not gaps in the inspection."""

# ISO 4309 table 3: (largest number of load-bearing wires in the outer strands, then the visible broken wires
# that discard an ordinary-lay rope over 6 d and 30 d, and a Lang-lay rope over 6 d and 30 d).
ISO_4309_BROKEN_WIRES = (
    (50, 2, 4, 1, 2), (75, 3, 6, 2, 3), (100, 4, 8, 2, 4), (120, 5, 10, 2, 5), (140, 6, 11, 3, 6),
    (160, 6, 13, 3, 6), (180, 7, 14, 4, 7), (200, 8, 16, 4, 8), (220, 9, 18, 4, 9), (240, 10, 19, 5, 10),
    (260, 10, 21, 5, 10), (280, 11, 22, 6, 11), (300, 12, 24, 6, 12),
)


# -- the rope's construction and its broken-wire limits ------------------------------------------------------


@dataclass(frozen=True)
class BrokenWireLimits:
    """Visible broken wires over 6 d and over 30 d that discard the rope, and where the numbers come from."""

    per_6d: int
    per_30d: int
    source: str


def iso_4309_limits(construction: Construction, lang_lay: bool = False) -> BrokenWireLimits:
    """ISO 4309's discard numbers for a construction.

    Its rope category comes from n, the load-bearing outer wires; Seale strands of 19 wires or fewer are placed
    two categories higher (fewer breaks allowed), as the table's note says. Above 300 wires the numbers are a
    fraction of n.
    """
    n = construction.outer_wires
    rows = ISO_4309_BROKEN_WIRES
    row = next((i for i, entry in enumerate(rows) if n <= entry[0]), None)
    lay = "Lang lay" if lang_lay else "ordinary lay"
    if construction.seale and construction.wires_per_strand <= 19 and row is not None:
        row = max(row - 2, 0)
    if row is None:
        per_6d, per_30d = (0.02 * n, 0.04 * n) if lang_lay else (0.04 * n, 0.08 * n)
        return BrokenWireLimits(math.ceil(per_6d), math.ceil(per_30d), f"{BROKEN_WIRE_SOURCE}, {lay}, n = {n}")
    _n, ordinary_6d, ordinary_30d, lang_6d, lang_30d = rows[row]
    per_6d, per_30d = (lang_6d, lang_30d) if lang_lay else (ordinary_6d, ordinary_30d)
    return BrokenWireLimits(per_6d, per_30d, f"{BROKEN_WIRE_SOURCE}, {lay}, rope category {row + 1:02d} ({construction.text}, n = {n})")


# -- counting broken wires along a rope -----------------------------------------------------------------------


@dataclass(frozen=True)
class WireSighting:
    """One broken wire seen in one frame at a height."""

    height_m: float
    seq: int


@dataclass(frozen=True)
class BrokenWireCount:
    """The most broken wires over any 6 d and any 30 d of one rope, and where that stretch starts."""

    per_6d: int = 0
    per_6d_from_m: float | None = None
    per_30d: int = 0
    per_30d_from_m: float | None = None


def wire_slices(sightings: Iterable[WireSighting], diameter_m: float, min_frames: int) -> dict[int, int]:
    """Broken wires per slice of rope one diameter long (slice ``k`` is ``[k d, (k + 1) d)``).

    Frames see the same wire again and again: a slice holds as many wires as the median frame that saw any
    there shows (the median also drops a frame's stray stroke), and only where at least ``min_frames`` frames
    saw one.
    """
    per_slice_frame: dict[int, dict[int, int]] = {}
    for sighting in sightings:
        frames = per_slice_frame.setdefault(math.floor(sighting.height_m / diameter_m), {})
        frames[sighting.seq] = frames.get(sighting.seq, 0) + 1
    wires = {}
    for slice_index, frames in per_slice_frame.items():
        if len(frames) >= min_frames:
            counts = sorted(frames.values())
            wires[slice_index] = counts[(len(counts) - 1) // 2]
    return wires


def densest(wires: dict[int, int], window: int) -> tuple[int, int]:
    """The largest sum of ``wires`` over ``window`` consecutive slices, and its first slice (0, 0 for none)."""
    best, start = 0, 0
    for first in sorted(wires):  # a densest window can always be made to start on an occupied slice
        total = sum(count for index, count in wires.items() if first <= index < first + window)
        if total > best:
            best, start = total, first
    return best, start


def count_broken_wires(sightings: Iterable[WireSighting], diameter_m: float, min_frames: int) -> BrokenWireCount:
    """The most broken wires over any 6 d and any 30 d of a rope, from per-frame sightings (see ``wire_slices``)."""
    wires = wire_slices(sightings, diameter_m, min_frames)
    if not wires:
        return BrokenWireCount()
    best_6d, from_6d = densest(wires, 6)
    best_30d, from_30d = densest(wires, 30)
    return BrokenWireCount(best_6d, from_6d * diameter_m, best_30d, from_30d * diameter_m)


# -- rules by extent, for colour defects and plugin kinds -----------------------------------------------------


# -- defect kinds ----------------------------------------------------------------------------------------------


UNREGISTERED_RULE = ExtentRule(monitor_severity=0.0, replace_severity=None, source="a kind no plugin registered: judge it by eye")
"""How a finding of a kind no plugin registered is judged: it asks to monitor, it never passes silently."""


def builtin_kinds(mission: Mission) -> tuple[DefectKindSpec, ...]:
    """The four built-in kinds, with the mission's rules for rust and rouge."""
    rules = mission.inspection

    def extent(settings: ExtentRuleSettings, source: str) -> ExtentRule:
        return ExtentRule(settings.monitor_severity, settings.replace_severity, settings.replace_extent_d, source)

    return (
        DefectKindSpec("rust", "rust", "#c0571b", extent(rules.rust, "external corrosion by extent, after ISO 4309; inspection.rust")),
        DefectKindSpec("rouge", "rouge", "#c2185b", extent(rules.rouge, "fretting corrosion, a sign of internal wear; inspection.rouge")),
        DefectKindSpec("undersize", "under-size", "#1f6fd1", rule_text="by the diameter criterion"),
        DefectKindSpec("broken_wire", "broken wire", "#7b1fa2", rule_text="by the broken-wire criterion"),
    )


def mission_broken_wire_limits(mission: Mission) -> BrokenWireLimits:
    """The mission's own broken-wire numbers, else ISO 4309's for its construction (assumed from the strands if not given)."""
    own = mission.inspection.broken_wires
    if own is not None:
        return BrokenWireLimits(own.per_6d, own.per_30d, "the mission's inspection.broken_wires")
    ropes = mission.ropes
    limits = iso_4309_limits(Construction.parse(ropes.construction_text), lang_lay=ropes.lay == "lang")
    if ropes.construction is None:
        return BrokenWireLimits(limits.per_6d, limits.per_30d, f"{limits.source}; construction not given, assumed")
    return limits


# -- the verdict of one rope ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reason:
    """One criterion's call on a rope, in words with units."""

    verdict: str
    criterion: str  # "diameter", "broken wires", a defect kind, "coverage"
    text: str
    at_m: float | None = None


@dataclass(frozen=True)
class RopeVerdict:
    """A rope's verdict, the unseen stretches, and every reason that is not plain ok."""

    verdict: str
    unseen_m: list[Span]
    reasons: list[Reason] = field(default_factory=list)

    @property
    def text(self) -> str:
        """``replace``, ``monitor``, ``ok`` or ``not inspected over 9.0 to 12.0 m``."""
        if self.verdict == NOT_INSPECTED:
            return f"{NOT_INSPECTED} {spans_text(self.unseen_m)}"
        return self.verdict


def diameter_reason(
    min_mm: float | None, at_m: float | None, nominal_mm: float, reference_mm: float, monitor_pct: float, replace_pct: float,
    significant: bool = True,
) -> Reason:
    """The diameter criterion on a profile's smallest value. None (no stretch of the rope had readings enough
    inside the plugins' envelope of trust) asks to monitor: nobody can sign off a diameter nobody measured.
    A minimum past the discard line that is not ``significant`` (no under-size finding: its readings' own
    uncertainty reaches back over the line) asks to monitor too, not to replace a rope on noise."""
    if min_mm is None:
        return Reason(MONITOR, "diameter", f"diameter not measured (no stretch of the rope had readings enough inside the plugins' envelope of trust); "
                                           f"measure it by hand against the {reference_mm:g} mm reference")
    loss_pct = 100 * (1 - min_mm / reference_mm)
    basis = f"nominal {nominal_mm:g} mm" if reference_mm == nominal_mm else f"reference {reference_mm:g} mm (nominal {nominal_mm:g} mm)"
    text = (f"smallest diameter {min_mm:.2f} mm at {at_m:.2f} m, {loss_pct:.1f} % below the {basis}; "
            f"monitor from {monitor_pct:g} %, discard at {replace_pct:g} % ({DIAMETER_SOURCE})")
    if loss_pct >= replace_pct and not significant:
        return Reason(MONITOR, "diameter", f"{text}; within its readings' uncertainty of the discard line: measure it by hand", at_m)
    verdict = REPLACE if loss_pct >= replace_pct else MONITOR if loss_pct >= monitor_pct else OK
    return Reason(verdict, "diameter", text, at_m)


def local_thinning_reason(loss: float, from_m: float, to_m: float, reference_mm: float) -> Reason:
    """A section ``loss`` (a share) thinner than the rope either side of it, on rope whose diameter was not
    measured: to be measured by hand there (how thin against the reference, the images do not tell)."""
    return Reason(MONITOR, "diameter", f"a section {100 * loss:.1f} % thinner than the rope either side of it at "
                                       f"{from_m:.2f}-{to_m:.2f} m, on rope filmed too narrow to gauge: "
                                       f"measure it by hand against the {reference_mm:g} mm reference", from_m)


def broken_wire_reason(count: BrokenWireCount, limits: BrokenWireLimits) -> Reason:
    """The broken-wire criterion on a rope's count."""
    text = (f"{count.per_6d} broken wires in 6 d, {count.per_30d} in 30 d; discard at {limits.per_6d} in 6 d "
            f"or {limits.per_30d} in 30 d ({limits.source})")
    if count.per_6d >= limits.per_6d:
        return Reason(REPLACE, "broken wires", text, count.per_6d_from_m)
    if count.per_30d >= limits.per_30d:
        return Reason(REPLACE, "broken wires", text, count.per_30d_from_m)
    return Reason(MONITOR if count.per_30d > 0 else OK, "broken wires", text, count.per_6d_from_m)


def extent_reason(label: str, severity: float, from_m: float, to_m: float, rule: ExtentRule, nominal_mm: float) -> Reason:
    """A colour defect's (or a plugin kind's) criterion on one finding."""
    extent_m = to_m - from_m
    text = (f"{label} at {from_m:.2f} to {to_m:.2f} m ({extent_m * 1000 / nominal_mm:.0f} d), severity {severity:.2f}; "
            f"{rule.describe()}")
    return Reason(rule.judge(severity, extent_m, nominal_mm), label, text, from_m)


def unseen_spans_m(seen_m: Sequence[Span], rope_length_m: float, gap_m: float = UNSEEN_GAP_M) -> list[Span]:
    """The stretches of ``[0, rope_length_m]`` that no view covered, ignoring gaps shorter than ``gap_m``."""
    unseen, covered_to = [], 0.0
    for lo, hi in sorted(seen_m):
        if lo - covered_to >= gap_m:
            unseen.append((covered_to, min(lo, rope_length_m)))
        covered_to = max(covered_to, hi)
        if covered_to >= rope_length_m:
            break
    if rope_length_m - covered_to >= gap_m:
        unseen.append((covered_to, rope_length_m))
    return [(round(lo, 2), round(hi, 2)) for lo, hi in unseen if hi > lo]


def spans_text(spans_m: Sequence[Span], rope_length_m: float | None = None) -> str:
    """``over 9.0 to 12.0 m``; with the rope length, a span to the top is ``above 9.0 m`` and the whole is ``over its whole length``.
    A span that one decimal would show as a point (``over 36.1 to 36.1 m``) gets two."""
    parts = []
    for lo, hi in spans_m:
        if f"{lo:.1f}" == f"{hi:.1f}":
            parts.append(f"over {lo:.2f} to {hi:.2f} m")
            continue
        if rope_length_m is not None and lo <= 0 and hi >= rope_length_m:
            return "over its whole length"
        if rope_length_m is not None and hi >= rope_length_m:
            parts.append(f"above {lo:.1f} m")
        elif rope_length_m is not None and lo <= 0:
            parts.append(f"below {hi:.1f} m")
        else:
            parts.append(f"over {lo:.1f} to {hi:.1f} m")
    return join_words(parts)


def join_words(words: Sequence[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    words = list(words)
    if len(words) <= 1:
        return "".join(words)
    return ", ".join(words[:-1]) + " and " + words[-1]


def combine(reasons: Sequence[Reason], unseen_m: list[Span]) -> RopeVerdict:
    """The rope's verdict from its reasons and unseen stretches (see the module's docstring)."""
    verdict = max((reason.verdict for reason in reasons), key=RANK.__getitem__, default=OK)
    if unseen_m and verdict != REPLACE:
        verdict = NOT_INSPECTED
    return RopeVerdict(verdict, unseen_m, sorted((r for r in reasons if r.verdict != OK), key=lambda r: -RANK[r.verdict]))


# -- the headline ---------------------------------------------------------------------------------------------


def headline(ropes: Sequence[tuple[int, str, Sequence[Span]]], rope_length_m: float) -> str:
    """The action the report asks for, e.g. "Replace ropes 2, 3 and 4; rope 1 not inspected above 29.9 m".

    ``ropes`` are (rope number as the mission counts, verdict, unseen stretches).
    """
    def numbered(numbers: list[int]) -> str:
        return f"rope {numbers[0]}" if len(numbers) == 1 else f"ropes {join_words([str(n) for n in numbers])}"

    by = {v: [number for number, verdict, _unseen in ropes if verdict == v] for v in VERDICTS}
    parts = []
    if by[REPLACE]:
        parts.append(f"replace {numbered(by[REPLACE])}")
    for number, verdict, unseen_m in ropes:
        if verdict == NOT_INSPECTED:
            parts.append(f"rope {number} not inspected {spans_text(unseen_m, rope_length_m)}")
    if by[MONITOR]:
        parts.append(f"monitor {numbered(by[MONITOR])}")
    if not parts:
        return f"All {len(ropes)} ropes ok" if len(ropes) != 1 else "Rope ok"
    if by[OK]:
        parts.append(f"{numbered(by[OK])} ok")
    text = "; ".join(parts)
    return text[0].upper() + text[1:]


def worst(verdicts: Iterable[str]) -> str:
    """The verdict that decides the report's colour."""
    return max(verdicts, key=RANK.__getitem__, default=OK)
