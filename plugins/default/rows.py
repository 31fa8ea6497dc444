"""Rows of ropes: which bands of a view hang at a regular spacing, as a shaft's ropes do.

A rope of a row is spaced from its neighbours like the others (within ``GROUP_GAP_RATIO``), or twice as far
where one between them is not seen; a band that keeps no step of the row (a cable between two ropes, a lit
edge beyond them) is left out of it, and a row that had bands left out needs ``STRAY_ROW_EXTRA`` more, since a
few noise bands of a plain wall fall into a short row by chance.
"""

from __future__ import annotations

import numpy as np

GROUP_MIN = 3
"""Bands a row needs."""
GROUP_GAP_RATIO, GROUP_MAX_STEPS = 1.3, 2
"""Gaps within 30 % of once or twice the median gap (twice: a rope of the row not seen)."""
STRAY_ROW_EXTRA = 1
"""Bands more than ``GROUP_MIN`` a row needs when bands off its spacing were left out of it."""


def regular_row(centres: list[float]) -> list[int]:
    """The indices (of ``centres``, left to right) of the longest row on the spacing of two neighbours (see the
    module's docstring); empty without one."""
    best: list[int] = []
    for left_px, right_px in zip(centres, centres[1:]):
        gap_px = right_px - left_px
        if gap_px <= 0:
            continue
        steps = [(c - left_px) / gap_px for c in centres]
        on = [i for i, step in enumerate(steps) if abs(step - round(step)) <= GROUP_GAP_RATIO - 1]
        for run in _runs_within(on, [round(steps[i]) for i in on]):
            if len(run) > len(best) and _spaced_regularly([centres[i] for i in run]):
                best = run
    if len(best) == len(centres):
        return best if len(best) >= GROUP_MIN else []
    return best if len(best) >= GROUP_MIN + STRAY_ROW_EXTRA else []


def _runs_within(indices: list[int], multiples: list[int]) -> list[list[int]]:
    """``indices`` split where their whole multiples of the spacing repeat or jump by more than ``GROUP_MAX_STEPS``."""
    runs: list[list[int]] = []
    for i, (index, multiple) in enumerate(zip(indices, multiples)):
        if i == 0 or not 1 <= multiple - multiples[i - 1] <= GROUP_MAX_STEPS:
            runs.append([])
        runs[-1].append(index)
    return runs


def _spaced_regularly(centres: list[float]) -> bool:
    """Whether every gap between neighbouring centres is within ``GROUP_GAP_RATIO`` of once or twice
    (``GROUP_MAX_STEPS``) their median gap."""
    gaps = np.diff(centres)
    if gaps.size == 0:
        return False
    steps = gaps / max(float(np.median(gaps)), 1e-6)
    return bool(np.all(np.abs(steps - np.rint(steps)) <= GROUP_GAP_RATIO - 1) and np.all(np.rint(steps) >= 1)
                and np.all(np.rint(steps) <= GROUP_MAX_STEPS))
