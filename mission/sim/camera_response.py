"""What a real camera does to the light the renderer computes: its tone curve, white balance, vignetting,
focus, sensor noise and JPEG compression. Flights use the plain linear camera (``render_view``'s noise and
JPEG); a randomised dataset draws one of these per frame, so that perception is not tuned to one camera."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mission.sim.render import jpeg_round_trip


@dataclass(frozen=True)
class CameraResponse:
    """One camera's response. ``gamma`` > 1 brightens the shadows (an sRGB-like curve is about 2.2);
    ``white_balance_bgr`` multiplies the channels; ``vignetting`` is the brightness lost in the corners;
    ``defocus_px`` the Gaussian blur's sigma; ``noise`` the sensor noise's sigma as a fraction of white, read
    noise plus shot noise that grows with the square root of the signal; ``jpeg_quality`` None for none."""

    gamma: float = 1.0
    white_balance_bgr: tuple[float, float, float] = (1.0, 1.0, 1.0)
    vignetting: float = 0.0
    defocus_px: float = 0.0
    noise: float = 0.0
    jpeg_quality: int | None = None

    def apply(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``image`` (HxWx3 uint8 BGR, linear in light) as this camera delivers it."""
        level = image.astype(np.float32) / 255.0
        if self.defocus_px > 0:
            level = cv2.GaussianBlur(level, (0, 0), self.defocus_px)
        level *= np.array(self.white_balance_bgr, np.float32)
        if self.vignetting > 0:
            level *= _vignette(image.shape[1], image.shape[0], self.vignetting)[:, :, None]
        if self.noise > 0:
            sigma = self.noise * np.sqrt(0.25 + 0.75 * np.clip(level, 0.0, 1.0))
            level += sigma * rng.standard_normal(level.shape, dtype=np.float32)
        level = np.clip(level, 0.0, 1.0)
        if self.gamma != 1.0:
            level = level ** np.float32(1.0 / self.gamma)
        out = (level * 255.0 + 0.5).astype(np.uint8)
        return out if self.jpeg_quality is None else jpeg_round_trip(out, self.jpeg_quality)[0]


def _vignette(width_px: int, height_px: int, strength: float) -> np.ndarray:
    """Brightness across the view, 1 at the centre and ``1 - strength`` in the corners (a cos^4-like falloff)."""
    u = (np.arange(width_px, dtype=np.float32) - (width_px - 1) / 2) / ((width_px - 1) / 2)
    v = (np.arange(height_px, dtype=np.float32) - (height_px - 1) / 2) / ((height_px - 1) / 2)
    radius_sq = (u[None, :] ** 2 + v[:, None] ** 2) / 2
    return 1.0 - strength * radius_sq
