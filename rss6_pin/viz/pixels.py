"""What a screenshot shows: pixels of a colour, their separated regions, and how wide the drawing is.

Used by the browser tests to check a page a person would look at, and by ``rss6 view --png`` to refuse a
blank screenshot.  Colours are matched by hue and saturation, which shading by the scene's lights leaves
nearly unchanged, rather than by exact RGB.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

#: Pixels with a saturation below this are background, grid or grey parts [0..1].
SATURATED = 0.35


def read_png(path: str | os.PathLike) -> np.ndarray:
    """The image as floats in 0..1, shape (H, W, 3)."""
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / np.float32(255.0)


def hue_saturation(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hue [deg, 0..360) and saturation (0..1, HSV) of every pixel of an (H, W, 3) image."""
    high, low = rgb.max(axis=-1), rgb.min(axis=-1)
    span = high - low
    saturation = np.where(high > 0, span / np.where(high > 0, high, 1.0), 0.0)
    r, g, b = np.moveaxis(rgb, -1, 0)
    safe = np.where(span > 0, span, 1.0)
    hue = np.select([high == r, high == g], [((g - b) / safe) % 6, (b - r) / safe + 2], (r - g) / safe + 4)
    return 60.0 * hue, saturation


def colour_mask(hue_sat: tuple[np.ndarray, np.ndarray], rgb_reference, hue_tolerance_deg: float = 12.0,
                min_saturation: float = SATURATED) -> np.ndarray:
    """Pixels whose hue is within ``hue_tolerance_deg`` of ``rgb_reference``'s and that are saturated.

    ``hue_sat`` is :func:`hue_saturation` of the image (computed once, used for every colour).
    """
    hue, saturation = hue_sat
    reference, _ = hue_saturation(np.asarray(rgb_reference, dtype=float).reshape(1, 1, 3))
    distance = np.abs((hue - reference[0, 0] + 180.0) % 360.0 - 180.0)
    return (distance <= hue_tolerance_deg) & (saturation >= min_saturation)


@dataclass(frozen=True)
class Regions:
    """Separated regions of a mask (8-connected), largest first, each at least ``min_pixels`` large."""

    sizes: tuple[int, ...]
    centres_px: tuple[tuple[float, float], ...]

    @property
    def count(self) -> int:
        return len(self.sizes)


def regions(mask: np.ndarray, min_pixels: int = 150) -> Regions:
    """The separated regions of ``mask`` of at least ``min_pixels`` pixels (smaller specks are dropped)."""
    labels, count = ndimage.label(mask, structure=np.ones((3, 3)))
    if count == 0:
        return Regions((), ())
    sizes = ndimage.sum(mask, labels, index=np.arange(1, count + 1))
    keep = [k for k in np.argsort(-sizes) if sizes[k] >= min_pixels]
    centres = ndimage.center_of_mass(mask, labels, [k + 1 for k in keep])
    return Regions(tuple(int(sizes[k]) for k in keep), tuple((float(y), float(x)) for y, x in centres))


def drawing_width_fraction(saturation: np.ndarray, min_saturation: float = SATURATED) -> float:
    """Width of the span of columns holding saturated (coloured) pixels, as a fraction of the image width.

    ``saturation`` is the second output of :func:`hue_saturation`.
    The background, grid and captions are grey or white; the machine's parts are coloured.  A column counts
    when it holds at least 3 coloured pixels (a lone speck of anti-aliasing does not stretch the span).
    """
    columns = np.flatnonzero((saturation >= min_saturation).sum(axis=0) >= 3)
    if columns.size == 0:
        return 0.0
    return float(columns[-1] - columns[0] + 1) / saturation.shape[1]


def is_blank(rgb: np.ndarray, tolerance: float = 0.02) -> bool:
    """Whether the image is one flat colour (within ``tolerance`` on every channel)."""
    return bool(np.all(np.ptp(rgb.reshape(-1, 3), axis=0) <= tolerance))
