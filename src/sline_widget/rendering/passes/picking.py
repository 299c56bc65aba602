"""The structure-id image: which structure a click at each pixel picks, in one pass over the shown structures
(pick.glsl), single-sampled at the pixel centres as the frame's own depth is.

What a click picks, where structures overlap on screen:

* an *opaque-looking* structure — filled at Γ ≥ 3 with opacity × (Γ − 3) of at least `PICK_OPACITY` (a half:
  Γ 5 at opacity 0.5, or Γ 3.5 at opacity 1), or hiding what lies behind it with an `occlusion` of at least
  `PICK_OPACITY` at any Γ (passes/occlusion.py) — is picked at its nearest surface, over anything in front of it
  that is see-through;
* every other structure (lines only, hatching, or a translucent fill) is *see-through*: where no opaque-looking
  structure lies under the pixel, the first surface the line of sight *leaves* is picked (a back face of a closed
  mesh, any face of an open one). Through an outlined or translucent context (a capsule, the cortex) a click
  therefore picks the structure nested inside it, and the context itself where nothing is inside.

PyVista's (and VTK's hardware) picking gives the nearest surface, which through a see-through context is always
the context; for anatomy teaching the structure that is seen is the one asked for.
"""

from __future__ import annotations

import numpy as np

from ...stages import stages
from ..context import gl_info
from ..resources import release

PICK_OPACITY = 0.5  # opacity × (Γ − 3) from which a structure hides what lies behind it for picking


def opaque_looking(structure) -> bool:
    """Whether a click on `structure` stops at its nearest surface (see the module's notes)."""
    hides = max(structure.opacity * stages(structure.gamma).solid, structure.occlusion)
    return hides >= PICK_OPACITY


def pickable(scene) -> list:
    """The structures a click can pick: the shown ones (visible, opacity above 0)."""
    return [s for s in scene if s.visible and s.opacity > 0]


def draw_ids(gpu, scene, meshes: dict, view: bytes, projection: bytes, width: int, height: int) -> np.ndarray:
    """(height, width) int32 of the index in `scene` of the structure picked at each pixel (row 0 at the top),
    -1 where none lies. `meshes`: {name: the mesh to draw a structure from} (a decimated copy, as a streamed
    frame draws); `view` and `projection` as the frame's uniforms (model positions relative to `gpu.origin`)."""
    info = gl_info()
    limit = min(int(info["max_renderbuffer_size"]), *(int(v) for v in info["max_viewport_dims"]))
    if max(width, height) > limit:
        raise ValueError(f"a pick image of {width} x {height} exceeds this GL's limit of {limit} pixels a side")
    ctx = gpu.ctx
    index = {s.name: i for i, s in enumerate(scene)}
    texture = ctx.texture((width, height), 1, dtype="f4")
    depth = ctx.depth_renderbuffer((width, height))
    fbo = ctx.framebuffer(texture, depth)
    try:
        with gpu.timed("pick"):
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable_only(ctx.DEPTH_TEST)  # both faces: a see-through structure is picked at its back faces
            ctx.depth_func = "<"
            prog = gpu.program("pick")
            gpu.set(prog, {"view": view, "projection": projection})
            for s in pickable(scene):
                buffers = gpu.mesh(meshes.get(s.name, s.mesh))
                gpu.set(
                    prog,
                    {
                        "structure_id": float(index[s.name] + 1),
                        "see_through": not opaque_looking(s),
                        "closed": bool(buffers.closed),
                    },
                )
                buffers.vao(prog, False).render()
            out = np.frombuffer(fbo.read(components=1, dtype="f4", alignment=1), np.float32)
    finally:
        gpu.target(1, 1, 1).draw.use()  # not the framebuffer released next (Mesa wants a complete one bound)
        release(fbo)
    return (out.reshape(height, width)[::-1] - 1).astype(np.int32)
