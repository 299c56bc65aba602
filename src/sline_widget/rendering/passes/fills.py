"""The fills: Phong with Sline's opacity O_pm (Eqs. 11–12) and the hatching ink, drawn from the mesh (forward)
or, for a translucent hatched structure, from what its preparation pass shaded (deferred)."""

from __future__ import annotations

from typing import Any

from ..plan import intersection
from . import Own, Tile
from .lines import composite_lines, draw_lines


def shading_uniforms(s, st) -> dict:
    return {
        "color": s.color,
        "fade": st.fade,
        "T_P": st.T_P_eq11,
        "solid": st.solid * s.opacity,
        "theta_c_p": st.theta_c_p,
        "feature_size": s.mesh.feature_size,
    }


def fill(tile: Tile, e, scale: float, ink=None, mode: int = 0, peel: dict | None = None, own: Own | None = None):
    """Phong with O_pm and hatching ink; `scale` 0 draws depth only. `mode` 1 draws the shading alone, 2 the
    hatching alone (for layers). `own`, the structure's own nearest surface (`Own`), keeps only that
    layer, per sample when the texture is multisampled; `peel` draws one layer of depth peeling: behind the
    previous layer and in front of the opaque depth."""
    gpu = tile.gpu
    s, st = e.structure, e.stages
    buffers = tile.draw_buffers(e)
    F = s.mesh.feature_size  # the structure's own, so a decimated copy draws alike
    curved = not st.plain_phong
    defines: dict[str, Any] = {"CURVATURE": 1} if curved else {}
    if ink is not None:
        defines["HATCH"] = 1
    if own is not None:
        defines.update(own.defines(), OWN_TEST=1)
        if own.texture.samples > 1:  # depth peeling's other layers are multisampled alike
            defines["MULTISAMPLE"] = 1
    if peel is not None:
        defines["PEEL"] = 1
    colors = tile.colors(e)
    if colors is not None:
        defines["VERTEX_COLOR"] = 1
    occlusion, hidden = tile.occlusion()
    prog = gpu.program("surface", **defines, **occlusion)
    gpu.set(prog, tile.common)
    gpu.set(prog, hidden)
    if peel is not None:
        gpu.set(prog, peel)
    if own is not None:
        own.texture.use(location=7)
        gpu.set(prog, {"own_depth": 7, "own_tolerance": 1e-4 * F, **own.uniforms()})
    gpu.set(
        prog,
        {
            "line_color": s.line_color,
            "opacity": s.opacity * scale,
            "layer_mode": mode,
            "tie_depth": e.tie,
            **shading_uniforms(s, st),
        },
    )
    if ink is not None:
        ink.texture.use(location=2)
        gpu.set(prog, {"ink_tex": 2, "ink_depth_tolerance": 0.02 * F})
    gpu.cull(buffers)
    buffers.vao(prog, curved, colors).render()


def deferred_fill(tile: Tile, e, ink, own: Own, peel: dict | None = None, within: tuple | None = None):
    """The fill of a structure whose preparation pass shaded its nearest layer (`hatching.hatch(deferred=True)`),
    or with `peel` its part of one layer of depth peeling; only within its box on screen (and `within`).
    `own`: its own nearest surface, which gives a multisampled frame the samples."""
    gpu, ctx, s = tile.gpu, tile.ctx, e.structure
    ms = own.texture.samples > 1
    occlusion, hidden = tile.occlusion()
    defines = {
        **({"PEEL": 1} if peel is not None else {}),
        **({"MULTISAMPLE": 1, **own.defines()} if ms else {}),
        **occlusion,
    }
    prog = gpu.program("deferred_fill", **defines)
    gpu.set(prog, hidden)
    ink.shading.use(location=2)
    ink.texture.use(location=3)
    gpu.set(
        prog,
        {
            "projection": tile.common["projection"],
            "shading_tex": 2,
            "ink_tex": 3,
            "line_color": s.line_color,
            "opacity": s.opacity,
            "tie_depth": e.tie,
        },
    )
    if ms:
        own.texture.use(location=7)
        gpu.set(prog, {"own_depth": 7, "same_layer": 0.02 * s.mesh.feature_size, **own.uniforms()})
    if peel is not None:
        gpu.set(prog, peel)
    ctx.disable(ctx.CULL_FACE)
    ctx.scissor = intersection(e.box, within)
    gpu.fullscreen(prog)
    ctx.scissor = None


def translucent_apart(tile: Tile, line_layer: tuple | None, split_depth: Own) -> None:
    """The translucent fills where no two of them cover one sample: each structure's own nearest layer only,
    told by its own depth; the line layer, if any, split by the nearest translucent surface (`split_depth`):
    what lies behind it goes in before the fills, the rest after them. Without a line
    layer each structure's lines lie in its own box only and go over its fill, like over an opaque one."""
    gpu, plan, target = tile.gpu, tile.plan, tile.target
    split = {
        "split_tolerance": 1e-4 * max(e.structure.mesh.feature_size for e in plan.translucent),
        "projection": tile.common["projection"],
    }
    if line_layer:
        with gpu.timed("lines"):
            composite_lines(tile, line_layer, target.draw, split=(split_depth, True, split))
    with gpu.timed("translucent_fills"):
        for e in plan.translucent:
            ink = tile.inks.get(e.name)
            if e.name in plan.deferred and not tile.multisampled:
                deferred_fill(tile, e, ink, tile.owns[e.name])
            elif plan.fill_scale and not (plan.layer == "hatching" and ink is None):
                fill(tile, e, 1.0, ink=ink, mode=plan.fill_mode, own=tile.owns[e.name])
    if line_layer:
        with gpu.timed("lines"):
            composite_lines(tile, line_layer, target.draw, split=(split_depth, False, split))
    else:
        draw_lines(tile, target.draw)
