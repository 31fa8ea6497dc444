"""Column profiles of horizontal strips, and the bright bands in them that could be ropes.

A rope hangs nearly vertical, so the mean of each column over a strip of rows keeps it whole while
averaging the sensor noise away; the wall behind is smooth, so a grey-level top-hat (the profile minus
its opening wider than any rope) leaves only bands narrower than a rope can be.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class StripRuns:
    """Bright runs of the strips' top-hat profiles: strip index, centre and half-maximum width in px, peak."""

    strip: np.ndarray
    centre_px: np.ndarray
    width_px: np.ndarray
    peak: np.ndarray

    def subset(self, keep: np.ndarray) -> "StripRuns":
        """The runs where ``keep`` is true."""
        return StripRuns(self.strip[keep], self.centre_px[keep], self.width_px[keep], self.peak[keep])


def brightest_channel_u8(image: np.ndarray) -> np.ndarray:
    """Each pixel's brightest channel (HSV's value, uint8), the image every module looks at but colour: a rust
    or rouge patch, red as it is, stays nearly as bright as the steel around it (rouge is a quarter as bright
    in gray levels, which broke a rope's band in two), while the grey wall and the steel read as in gray."""
    return _across_channels(image, cv2.dilate)


def darkest_channel_u8(image: np.ndarray) -> np.ndarray:
    """Each pixel's darkest channel (uint8), where ropes darker than a lit wall are looked for: a rope rouged or
    rusted all over is as bright as a grey wall in its brightest channel and darker in the others (red ropes on a
    grey wall, seed 7301 of the randomised sweep: 19 more ropes found, the distance error 4.40 -> 3.98 cm)."""
    return _across_channels(image, cv2.erode)


def _across_channels(image: np.ndarray, morphology: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
    """``morphology`` (``cv2.dilate``: the largest, ``cv2.erode``: the smallest) of each pixel's three channels, uint8;
    a gray image as it is. A 1x3 window over the interleaved rows puts it on each pixel's middle byte."""
    if image.ndim != 3:
        return image
    height, width, _ = image.shape
    interleaved = np.ascontiguousarray(image).reshape(height, 3 * width)
    return np.ascontiguousarray(morphology(interleaved, _ACROSS_CHANNELS)[:, 1::3])


_ACROSS_CHANNELS = np.ones((1, 3), np.uint8)


def strip_profiles(gray: np.ndarray, strips: int) -> np.ndarray:
    """Mean gray level of every column over each of ``strips`` horizontal strips: strips x W float32."""
    return cv2.resize(gray, (gray.shape[1], strips), interpolation=cv2.INTER_AREA).astype(np.float32)


def wall_tophat(profiles: np.ndarray, widest_px: int) -> np.ndarray:
    """Each profile minus its grey opening ``widest_px`` wide: what stands out of the wall in narrower bands.

    Beyond the image's sides each profile is taken to fall to its own darkest level, so a rope cut by the
    border stands out whole (with the border repeated outward, the opening would keep it as wall)."""
    half_px = widest_px // 2
    kernel = np.ones((1, 2 * half_px + 1), np.uint8)
    dark = np.repeat(profiles.min(axis=1, keepdims=True), half_px + 1, axis=1)
    padded = np.hstack([dark, profiles, dark])
    return cv2.morphologyEx(padded, cv2.MORPH_TOPHAT, kernel, borderType=cv2.BORDER_REPLICATE)[:, half_px + 1 : -half_px - 1]


def bright_runs(tophat: np.ndarray, contrast_min: float) -> StripRuns:
    """Runs of columns at least ``contrast_min`` above the wall, measured at half their own peak."""
    strips, width = tophat.shape
    above = np.zeros((strips, width + 2), bool)
    above[:, 1:-1] = tophat >= contrast_min
    flat = above.ravel()
    edges = np.flatnonzero(np.diff(flat.view(np.int8)))
    starts, stops = edges[0::2] + 1, edges[1::2] + 1  # flat indices into the padded rows
    if starts.size == 0:
        empty = np.empty(0)
        return StripRuns(empty.astype(int), empty, empty, empty)
    padded = np.zeros((strips, width + 2), np.float32)
    padded[:, 1:-1] = tophat
    values = padded.ravel()
    peak = np.maximum.reduceat(values, starts)
    step = np.zeros(flat.size + 1, np.int32)
    step[starts] += 1
    step[stops] -= 1
    index = np.flatnonzero(np.cumsum(step[:-1]) > 0)
    run = np.searchsorted(starts, index, side="right") - 1
    heavy = values[index] >= 0.5 * peak[run]
    width_px = np.bincount(run, weights=heavy, minlength=starts.size)
    column = (index % (width + 2) - 1).astype(np.float64)
    mass = np.bincount(run, weights=values[index] * heavy, minlength=starts.size)
    centre_px = np.bincount(run, weights=column * values[index] * heavy, minlength=starts.size) / np.maximum(mass, 1e-9)
    return StripRuns(starts // (width + 2), centre_px, width_px, peak)
