"""Picking: which structure lies under a pixel of a frame, from the frame's structure-id image
(`Renderer.ids`, one pass over the shown structures; `rendering/passes/picking.py` says what a click through
an outlined or translucent structure picks).

>>> sw.pick(scene, 400, 300)  # the structure at the centre of an 800 × 600 frame, or None
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rendering.renderer import get_renderer
from .scene import Scene
from .validation import number, pixels


@dataclass(frozen=True)
class PickImage:
    """A frame's structure-id image: `ids` (height, width) int32, the index in `names` of the structure picked at
    each pixel (row 0 at the top), -1 where none; `names` the scene's structure names when it was drawn."""

    ids: np.ndarray
    names: tuple[str, ...]

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.ids.shape[1], self.ids.shape[0]

    def at(self, x: float, y: float) -> str | None:
        """The structure at pixel (x, y) (x right, y down from the top-left corner; a fraction of a pixel lies
        in the pixel it falls in), or None: empty space, or outside the frame."""
        w, h = self.size
        x, y = number(x, "x"), number(y, "y")
        if not (0 <= x < w and 0 <= y < h):
            return None
        i = int(self.ids[int(y), int(x)])
        return self.names[i] if i >= 0 else None

    def at_fraction(self, fx: float, fy: float) -> str | None:
        """The structure at (fx, fy), fractions of the frame's width and height from its top-left corner."""
        w, h = self.size
        return self.at(number(fx, "x", 0, 1) * w, number(fy, "y", 0, 1) * h)

    def shown(self) -> list[str]:
        """The structures that can be picked somewhere in the frame, in scene order."""
        return [self.names[i] for i in np.unique(self.ids) if i >= 0]


def pick_image(scene: Scene, width: int = 800, height: int = 600, meshes: dict | None = None) -> PickImage:
    """The structure-id image of the frame `sw.render(scene, width, height)` draws (`PickImage`)."""
    if not isinstance(scene, Scene):
        raise ValueError(f"pick needs a sline_widget.Scene, got {type(scene).__name__}")
    width, height = pixels(width, "width"), pixels(height, "height")
    return PickImage(get_renderer().ids(scene, width, height, meshes), tuple(scene.names))


def pick(scene: Scene, x: float, y: float, width: int = 800, height: int = 600) -> str | None:
    """The name of the structure a click at pixel (x, y) of the frame `sw.render(scene, width, height)` picks
    (x right, y down from the top-left corner), or None where it is empty space. The nearest opaque-looking
    surface wins; through a see-through structure (lines only, or a translucent fill) the structure inside it
    is picked (`rendering/passes/picking.py`)."""
    return pick_image(scene, width, height).at(x, y)
