"""Verdicts on each rope by the discard criteria for lift ropes, every reason naming its rule and its source.

A rope is ``replace`` when any criterion says discard, else ``not inspected`` when some of its length was never
seen (nobody can call unseen rope ok), else ``monitor`` when any criterion asks for a closer look, else ``ok``.

- Diameter: the smallest value of the diameter profile (a median over a short stretch, never one frame's
  reading) against the reference diameter (the nominal unless the mission gives one measured at installation):
  discard at ``inspection.undersize_pct`` below it (6 %, EN 12385-5 / ISO 4344 practice for lifts), monitor
  from ``inspection.monitor_pct``.
- Broken wires: the visible broken wires counted over any 6 d and any 30 d of rope (d the nominal diameter)
  against ISO 4309's numbers for the rope's construction (its rope category, from the load-bearing wires in the
  outer strands), or the mission's own numbers; any broken wire asks to monitor.
- Rust, rouge and any kind a plugin registers: by extent, an ``ExtentRule``: monitor from a severity, discard
  when at least ``replace_severity`` over at least ``replace_extent_d`` diameters of rope.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Iterable, Sequence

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
CONSTRUCTION = re.compile(r"^\s*(\d+)\s*[xX×]\s*(\d+)\s*([A-Za-z]*)")


# -- the rope's construction and its broken-wire limits ------------------------------------------------------


@dataclass(frozen=True)
class Construction:
    """A rope's construction as ``8x19 Seale``: strands, load-bearing wires per strand, and the strand type."""

    text: str
    strands: int
    wires_per_strand: int
    seale: bool

    @classmethod
    def parse(cls, text: str) -> "Construction":
        """``STRANDSxWIRES [type]`` (``8x19 Seale``, ``8x19S``, ``6x36 WS``); raises ValueError saying what is wrong."""
        match = CONSTRUCTION.match(text)
        if not match:
            raise ValueError(f"construction {text!r} is not STRANDSxWIRES [type], e.g. '8x19 Seale'")
        strands, wires, kind = int(match[1]), int(match[2]), match[3].lower()
        if not (3 <= strands <= 12 and 3 <= wires <= 100):
            raise ValueError(f"construction {text!r}: 3 to 12 strands of 3 to 100 wires")
        return cls(text.strip(), strands, wires, kind in ("s", "seale"))

    @property
    def outer_wires(self) -> int:
        """Load-bearing wires in the outer strands (ISO 4309's n)."""
        return self.strands * self.wires_per_strand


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


def count_broken_wires(sightings: Iterable[WireSighting], diameter_m: float, min_frames: int) -> BrokenWireCount:
    """Broken wires along a rope from per-frame sightings.

    The rope is cut in slices one diameter long; a slice holds as many wires as the median frame that saw any
    there shows (frames see the same wire again and again; the median drops a frame's stray stroke), counted
    only where at least ``min_frames`` frames saw one. Windows of 6 and 30 slices slide over the slices.
    """
    per_slice_frame: dict[int, dict[int, int]] = {}
    for sighting in sightings:
        slice_index = math.floor(sighting.height_m / diameter_m)
        frames = per_slice_frame.setdefault(slice_index, {})
        frames[sighting.seq] = frames.get(sighting.seq, 0) + 1
    wires = {}
    for slice_index, frames in per_slice_frame.items():
        if len(frames) >= min_frames:
            counts = sorted(frames.values())
            wires[slice_index] = counts[(len(counts) - 1) // 2]
    if not wires:
        return BrokenWireCount()
    best_6d, from_6d = _densest(wires, 6)
    best_30d, from_30d = _densest(wires, 30)
    return BrokenWireCount(best_6d, from_6d * diameter_m, best_30d, from_30d * diameter_m)


def _densest(wires: dict[int, int], window: int) -> tuple[int, int]:
    """The largest sum of ``wires`` over ``window`` consecutive slices, and its first slice."""
    best, start = 0, min(wires)
    for first in sorted(wires):  # a densest window can always be made to start on an occupied slice
        total = sum(count for index, count in wires.items() if first <= index < first + window)
        if total > best:
            best, start = total, first
    return best, start


# -- rules by extent, for colour defects and plugin kinds -----------------------------------------------------


@dataclass(frozen=True)
class ExtentRule:
    """Judge a finding by severity and extent: monitor from ``monitor_severity``; replace when its severity is at
    least ``replace_severity`` over at least ``replace_extent_d`` nominal diameters of rope (never, if None)."""

    monitor_severity: float = 0.0
    replace_severity: float | None = None
    replace_extent_d: float = 0.0
    source: str = ""

    def judge(self, severity: float, extent_m: float, nominal_mm: float) -> str:
        """The verdict one finding earns."""
        if self.replace_severity is not None and severity >= self.replace_severity and extent_m >= self.replace_extent_d * nominal_mm / 1000:
            return REPLACE
        return MONITOR if severity >= self.monitor_severity else OK

    def describe(self) -> str:
        """The rule for people, as the report prints it."""
        monitor = "monitor at any severity" if self.monitor_severity <= 0 else f"monitor from severity {self.monitor_severity:g}"
        if self.replace_severity is None:
            replace = "never discards by itself"
        else:
            replace = f"discard at severity {self.replace_severity:g} or more over {self.replace_extent_d:g} d or more"
        return f"{monitor}; {replace}" + (f" ({self.source})" if self.source else "")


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
    min_mm: float | None, at_m: float | None, nominal_mm: float, reference_mm: float, monitor_pct: float, replace_pct: float
) -> Reason:
    """The diameter criterion on a profile's smallest value (None: the diameter was not measured)."""
    if min_mm is None:
        return Reason(OK, "diameter", "diameter not measured")
    loss_pct = 100 * (1 - min_mm / reference_mm)
    basis = f"nominal {nominal_mm:g} mm" if reference_mm == nominal_mm else f"reference {reference_mm:g} mm (nominal {nominal_mm:g} mm)"
    text = (f"smallest diameter {min_mm:.2f} mm at {at_m:.2f} m, {loss_pct:.1f} % below the {basis}; "
            f"monitor from {monitor_pct:g} %, discard at {replace_pct:g} % ({DIAMETER_SOURCE})")
    verdict = REPLACE if loss_pct >= replace_pct else MONITOR if loss_pct >= monitor_pct else OK
    return Reason(verdict, "diameter", text, at_m)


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
    """``over 9.0 to 12.0 m``; with the rope length, a span to the top is ``above 9.0 m`` and the whole is ``over its whole length``."""
    parts = []
    for lo, hi in spans_m:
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


def headline(ropes: Sequence[tuple[int, RopeVerdict]], rope_length_m: float) -> str:
    """The action the report asks for, e.g. "Replace ropes 2, 3 and 4; rope 1 not inspected above 29.9 m".

    ``ropes`` are (rope number as the mission counts, verdict).
    """
    def numbered(numbers: list[int]) -> str:
        return f"rope {numbers[0]}" if len(numbers) == 1 else f"ropes {join_words([str(n) for n in numbers])}"

    by = {v: [n for n, verdict in ropes if verdict.verdict == v] for v in VERDICTS}
    parts = []
    if by[REPLACE]:
        parts.append(f"replace {numbered(by[REPLACE])}")
    for number, verdict in ropes:
        if verdict.verdict == NOT_INSPECTED:
            parts.append(f"rope {number} not inspected {spans_text(verdict.unseen_m, rope_length_m)}")
    if by[MONITOR]:
        parts.append(f"monitor {numbered(by[MONITOR])}")
    if not parts:
        return f"All {len(ropes)} ropes ok" if len(ropes) != 1 else "Rope ok"
    if by[OK] and (by[REPLACE] or by[MONITOR] or by[NOT_INSPECTED]):
        parts.append(f"{numbered(by[OK])} ok")
    text = "; ".join(parts)
    return text[0].upper() + text[1:]


def worst(verdicts: Iterable[str]) -> str:
    """The verdict that decides the report's colour."""
    return max(verdicts, key=RANK.__getitem__, default=OK)
