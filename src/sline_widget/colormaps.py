"""Per-vertex colours from per-vertex values: a value range and a colour ramp (`ColorScale`).

The ramp is blue–white–red, linear in sRGB between pure blue, white and pure red: PyMOL's ``blue_white_red``
spectrum and ChimeraX's ``bluered`` palette, what molecular graphics users know B-factors and hydrophobicity
by (low blue, high red). matplotlib is not a dependency, so its colormaps are not used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BLUE_WHITE_RED = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
RAMPS = {"blue-white-red": BLUE_WHITE_RED}


def ramp(t, name: str = "blue-white-red") -> np.ndarray:
    """(n, 3) colours in 0–1 at positions `t` in [0, 1] along the ramp (clipped), its stops evenly spaced;
    NaN takes the ramp's middle."""
    stops = RAMPS[name]
    t = np.asarray(t, np.float64).reshape(-1)
    t = np.clip(np.where(np.isfinite(t), t, 0.5), 0.0, 1.0)
    x = np.linspace(0.0, 1.0, len(stops))
    return np.stack([np.interp(t, x, stops[:, j]) for j in range(3)], axis=1)


@dataclass(frozen=True)
class ColorScale:
    """What per-vertex colours show: the quantity (`by`), the values at the ramp's ends (`low` blue, `high`
    red with the default ramp) and the ramp's name."""

    by: str
    low: float
    high: float
    colormap: str = "blue-white-red"

    def colors(self, values) -> np.ndarray:
        """(n, 3) colours of `values` (NaN, no value: the ramp's middle); a scale of one value puts every value
        in the middle."""
        values = np.asarray(values, np.float64)
        span = self.high - self.low
        t = (values - self.low) / span if span > 0 else np.where(np.isfinite(values), 0.5, np.nan)
        return ramp(t, self.colormap)
