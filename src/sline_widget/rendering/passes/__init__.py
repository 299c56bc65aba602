"""The passes of a frame, each a function of the `Tile` it draws into (docs/design.md, One frame).

hatching.py: the preparation pass (smart seeds) and line search of each hatching group; lines.py: the own depth
of each group and the contour, silhouette and suggestive-contour quads; occlusion.py: the nearest surface of the
structures that hide what lies behind them; fills.py: the Phong fills with their ink, forward or from the
preparation pass; peeling.py: the translucent layers, counted and then peeled. The renderer calls them in the
order of the frame's plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..plan import Plan
from ..resources import Colors, Gpu, Target

OCCLUDER_UNIT = 24  # the texture unit the occluders stay at through a frame: above those of every other pass


def nearest_vertices(original, copy) -> np.ndarray:
    """For each vertex of `copy` (a decimated copy of `original`), its nearest vertex of `original` (kept on the
    copy)."""
    key = ("nearest_in", original.digest)
    if key not in copy._cache:
        from scipy.spatial import cKDTree

        copy._cache[key] = cKDTree(original.vertices).query(copy.vertices, workers=-1)[1]
    return copy._cache[key]


@dataclass(frozen=True)
class Own:
    """Where a structure's own nearest surface is read: a texture, the channel that holds the eye distance (0
    off its footprint), and where its group lies there (`plan.Placement`): a texel is a target pixel plus
    `shift`, and only pixels within `bounds` (x0, y0, x1, y1) belong to the group; a page of its own (not
    `placed`) holds the group alone, unmoved."""

    texture: Any
    channel: str
    shift: tuple[int, int]
    bounds: tuple[int, int, int, int]
    placed: bool = False  # in packed pages: read through the shift and within the bounds (else at the pixel)

    @classmethod
    def whole(cls, texture, channel: str) -> Own:
        """A texture that holds its structures where they lie on screen, all of it read."""
        return cls(texture, channel, (0, 0), (0, 0, texture.width, texture.height))

    def uniforms(self, prefix: str = "own") -> dict:
        return {f"{prefix}_shift": self.shift, f"{prefix}_rect": self.bounds}

    def defines(self, prefix: str = "OWN") -> dict:
        """The shader defines that read it: its channel, and whether through its placement."""
        return {f"{prefix}_CHANNEL": self.channel, **({f"{prefix}_PLACED": 1} if self.placed else {})}


@dataclass
class Tile:
    """What every pass of one frame (or tile of it) draws with: the GPU helpers, the target, the plan, the view's
    uniforms, the camera and the frame's full height in pixels (widths and hatching cells follow it); and,
    filled as the frame goes, each structure's ink (`resources.Ink` of its group) and own nearest surface
    ((texture, channel))."""

    gpu: Gpu
    target: Target
    plan: Plan
    common: dict
    camera: Any
    full_height: int
    inks: dict = field(default_factory=dict)
    owns: dict = field(default_factory=dict)
    occluded: bool = False  # the occluders are drawn (occlusion.py): every pass that draws colour fades behind them

    @property
    def ctx(self):
        return self.gpu.ctx

    @property
    def multisampled(self) -> bool:
        return self.target.samples > 1

    def occlusion(self) -> tuple[dict, dict]:
        """The defines and uniforms with which a pass that draws colour fades what the occluders hide
        (occlusion.glsl); none before they are drawn or where there are none."""
        if not self.occluded:
            return {}, {}
        values = {"occluders": OCCLUDER_UNIT, "occlusion_tolerance": self.plan.occlusion_tolerance}
        return {"OCCLUSION": max(self.target.samples, 1)}, values

    def draw_buffers(self, e):
        """The GPU buffers of the mesh a structure is drawn from in this frame."""
        return self.gpu.mesh(e.mesh)

    def colors(self, e) -> Colors | None:
        """The structure's per-vertex colours on the mesh it is drawn from (a decimated copy takes those of
        its nearest original vertices), or None where it has one colour."""
        s = e.structure
        keyed = s.keyed_vertex_colors
        if keyed is None:
            return None
        key, colors = keyed
        if e.mesh is s.mesh:
            return Colors(key, lambda: colors)
        return Colors(key, lambda: colors[nearest_vertices(s.mesh, e.mesh)])
