"""Checks of the numbers and sizes that come from users and front ends, each with a message that names the value
and says what is wrong (a ValueError; nothing is applied when one fails)."""

from __future__ import annotations

import math
import numbers

MAX_FRAME_SIZE = 32768  # pixels a side of a rendered frame or export (drawn in tiles past the GL limit)
MAX_VIEW_SIZE = 8192  # CSS pixels a side of the widget's view; its frames are that times the pixel ratio
# Pixels of a frame the widget streams (a 4K display's 3840 × 2160 is 8.3 M): a larger view times its pixel
# ratio is rendered at this many and the browser scales it up, so a front end cannot ask for gigabytes.
MAX_STREAM_PIXELS = 4096 * 4096
MAX_EXPORT_PIXELS = 8192 * 8192  # of a PNG the panel's Export asks for; `save_png` from Python goes to 32768²
# Scene units. The GPU draws in single precision (relative to the scene's centre, so far from the origin is
# fine): lengths past these, and their squares and inverse squares (curvature derivatives), would overflow or
# vanish there, so meshes, camera targets and distances outside are refused rather than drawn wrong.
MAX_COORDINATE = 1e12
MIN_EXTENT = 1e-9  # the smallest mesh (box diagonal) and camera distance


def number(value, what: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    """A finite number in [lo, hi] (a bool, a string or None is not a number)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{what} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{what} must be in [{lo:g}, {hi:g}], got {value:g}")
    return value


def unit(value, what: str) -> float:
    """A number in [0, 1] (an opacity, a halo's stroke value)."""
    return number(value, what, 0.0, 1.0)


def pixels(value, what: str, limit: int = MAX_FRAME_SIZE) -> int:
    """A whole number of pixels in [1, limit]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 1 <= int(value) <= limit:
        raise ValueError(f"{what} must be a whole number of pixels in [1, {limit}], got {value!r}")
    return int(value)
