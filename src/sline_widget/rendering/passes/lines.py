"""The line stages (paper §3.1–3.3, Eqs. 6–9): each group's own nearest surface, then the contour, silhouette
and suggestive-contour quads of each structure, straight over the fills or through a line layer composited in
among the translucent fills."""

from __future__ import annotations

import math

import numpy as np

from ...geometry.view import concatenate, line_faces, pixels_per_unit, suggestive_fade
from ...stages import SUGGESTIVE_FADE, line_pixels
from ..resources import line_topology
from . import Own, Tile

HIDDEN_MARGIN = 1.0  # F: how far behind its structure's own surface a line quad is dropped before drawing
LAYER_CODE = {"silhouette": 1, "contours": 2, "suggestive": 3}  # lines.glsl's `layer`: one stage alone


def own_depth(tile: Tile, n: int, group) -> None:
    """The own nearest surface of each structure of the n-th own-depth group (eye distance per sample, 0 off
    its footprint), in one pass: their boxes on screen lie apart. The group is drawn where the plan placed it
    in the own-depth pages (its box moved by a whole number of pixels, which samples alike)."""
    gpu, ctx = tile.gpu, tile.ctx
    place = tile.plan.own_places[n]
    texture, fbo = tile.target.own_page(place.page)
    (sx, sy), (x, y, w, h) = place.shift, place.rect
    packed = tile.plan.own_packed
    with gpu.timed("own_depth"):
        # a page of its own is read anywhere (no test of the box): cleared whole (a scissor would hold the clear
        # too), drawn unmoved
        fbo.viewport = (sx, sy, *tile.target.size)
        fbo.scissor = (x + sx, y + sy, w, h) if packed else None
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=fbo.scissor)
        ctx.enable_only(ctx.DEPTH_TEST)
        prog = gpu.program("surface", OWN_DEPTH=1)
        gpu.set(prog, tile.common)
        for e in group:
            buffers = tile.draw_buffers(e)
            gpu.cull(buffers)
            buffers.vao(prog, False).render()
        fbo.viewport, fbo.scissor = (0, 0, *tile.target.size), None
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
    tile.owns.update({e.name: Own(texture, "r", place.shift, place.bounds, packed) for e in group})


def draw_lines(tile: Tile, fbo, opaque_depth: int | None = None) -> None:
    """Every line of the plan into `fbo`."""
    with tile.gpu.timed("lines"):
        selection = select_lines(tile)
        for e in tile.plan.lines:
            lines(tile, e, fbo, selection[e.name], opaque_depth)


def suggestive_of(tile: Tile, e) -> tuple[float, float, float, float] | None:
    """(cos θ_c, t_d / F², and the chain lengths in pixels where a suggestive contour starts to show and where
    it shows whole) of a structure whose suggestive contours are drawn, else None."""
    s, st = e.structure, e.stages
    if not st.suggestive:
        return None
    width_px = line_pixels(tile.full_height, s.line_width)
    lo, hi = (k * width_px for k in SUGGESTIVE_FADE)  # short chains fade out (geometry.suggestive_fade)
    return math.cos(st.theta_c_sc), st.t_d / s.mesh.feature_size**2, lo, hi


def select_lines(tile: Tile) -> dict:
    """{structure name: (key, the faces its line pass looks at (a mask), their suggestive contours' fades)} for
    every structure with lines, chosen on the CPU for all of them in one pass (`geometry.line_faces`,
    `suggestive_fade` over the meshes concatenated): one call per mesh cost the 26 small structures of a
    streamed liver frame 1 ms each in numpy's overhead alone. Kept for the tiles and layers of the same view."""
    entries, camera, gpu = tile.plan.lines, tile.camera, tile.gpu
    per_unit = pixels_per_unit(camera, tile.full_height)
    suggestive = [suggestive_of(tile, e) for e in entries]
    view_key = (tuple(camera.eye), tuple(camera.direction), camera.orthographic, per_unit)
    key = (*view_key, *((e.mesh.digest, g) for e, g in zip(entries, suggestive)))
    if gpu.line_selection is not None and gpu.line_selection[0] == key:
        return gpu.line_selection[1]
    out: dict = {}
    if not entries:
        return out
    digests = tuple(e.mesh.digest for e in entries)
    if digests not in gpu.line_parts:
        meshes = [(e.mesh.render_fields(), e.mesh.vertices, e.mesh.faces, line_topology(e.mesh)[0]) for e in entries]
        gpu.line_parts[digests] = concatenate(meshes)
        while len(gpu.line_parts) > 2:  # the still frame's meshes and the streamed frames' copies
            gpu.line_parts.popitem(last=False)
    gpu.line_parts.move_to_end(digests)
    parts = gpu.line_parts[digests]
    # a structure without suggestive contours: cos θ_c = −2, which no face passes (line_faces)
    values = np.array([g or (-2.0, 0.0, 0.0, 0.0) for g in suggestive], np.float64)
    cos_c, t_d, lo, hi = (parts.per_vertex(values[:, k]) for k in range(4))
    starts = parts.vertex_starts[:-1]
    view = (camera.eye, camera.direction, camera.orthographic)
    wants = any(g is not None for g in suggestive)
    keep = line_faces(
        parts.fields,
        parts.vertices,
        parts.faces,
        *view,
        (cos_c, t_d) if wants else None,
        parts.corners,
        parts.neighbours,
        starts,
    )
    fade = (
        suggestive_fade(parts.fields, parts.vertices, parts.faces, *view, cos_c, t_d, per_unit, (lo, hi), keep)
        if wants
        else np.zeros(len(parts.faces), np.float32)
    )
    f = parts.face_starts
    for i, e in enumerate(entries):
        mine = keep[f[i] : f[i + 1]]
        out[e.name] = (key, mine, fade[f[i] : f[i + 1]][mine])
    gpu.line_selection = (key, out)
    return out


def lines(tile: Tile, e, fbo, selection: tuple, opaque_depth: int | None = None) -> None:
    """Contours, silhouettes and suggestive contours of one structure into `fbo`; its own nearest surface hides
    its back lines and tells the outline from the inside. In a layer image they are drawn in white at full
    opacity; `opaque_depth`, the texture unit of the opaque fills' depth, hides them where `fbo` has a depth
    buffer of its own (the line layer). `selection`: its faces to look at (`select_lines`)."""
    gpu, ctx, plan = tile.gpu, tile.ctx, tile.plan
    s, st = e.structure, e.stages
    coverage = plan.layer is not None
    buffers = tile.draw_buffers(e)
    F = s.mesh.feature_size  # the structure's own, so a decimated copy draws alike
    width_px = line_pixels(tile.full_height, s.line_width)
    fbo.use()
    ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)  # quads face either way: no culling
    own = tile.owns[e.name]
    own.texture.use(location=0)
    occlusion, hidden = tile.occlusion()
    defines = {
        **own.defines(),
        **({"MULTISAMPLE": 1} if tile.multisampled else {}),
        **({"OPAQUE_TEST": 1} if opaque_depth is not None else {}),
        **occlusion,
    }
    prog = gpu.program("lines", **defines)
    gpu.set(prog, tile.common)
    gpu.set(prog, hidden)
    if opaque_depth is not None:
        gpu.set(prog, {"opaque_depth": opaque_depth})
    gpu.set(
        prog,
        {
            "own_depth": 0,
            **own.uniforms(),
            "width_px": width_px,
            "T_contour": max(st.T_S, st.T_C),
            "T_S": st.T_S,
            "T_C": st.T_C,
            "T_SC": st.T_SC if st.suggestive else 0.0,
            "t_d_F2": st.t_d / F**2,
            "cos_theta_c": math.cos(st.theta_c_sc),
            "depth_tolerance": 1e-4 * F,
            "hidden_margin": HIDDEN_MARGIN * F,
            "layer": LAYER_CODE.get(plan.layer or "", 0),
            "line_color": (1.0, 1.0, 1.0) if coverage else s.line_color,
            "opacity": 1.0 if coverage else s.opacity,
        },
    )
    buffers.curvature()
    vao, count, fades = buffers.line_faces(prog, *selection)
    fades.bind_to_storage_buffer(0)
    if count:
        vao.render(ctx.TRIANGLES_ADJACENCY, vertices=count)


def line_layer(tile: Tile) -> tuple:
    """Every line of the frame into the target's line layer, hidden by the opaque fills; the nearest line wins a
    sample. Returns (colour, depth) for `composite_lines`."""
    target = tile.target
    colour, depth, fbo = target.line_layer()
    with tile.gpu.timed("lines"):
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        target.depth.use(location=4)
    draw_lines(tile, fbo, opaque_depth=4)
    target.draw.use()
    return colour, depth


def composite_lines(tile: Tile, layer: tuple, fbo, peel: dict | None = None, split: tuple | None = None) -> None:
    """The line layer into `fbo` at its own depth, without writing depth: `split` (`Own`, behind, uniforms) keeps
    only the part behind the nearest translucent layer, or only the rest; `peel` one layer of
    depth peeling (the part behind the layer before)."""
    gpu, ctx = tile.gpu, tile.ctx
    colour, depth = layer
    fbo.depth_mask = False  # a Framebuffer's, applied by use(): the depth stays the fills'
    fbo.use()
    ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
    ctx.depth_func = "<="
    ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
    colour.use(location=6)
    depth.use(location=7)
    defines = {**({"MULTISAMPLE": 1} if tile.multisampled else {}), **({"PEEL": 1} if peel is not None else {})}
    if split is not None:
        split_depth, behind, values = split
        defines.update(split_depth.defines("SPLIT"), SPLIT=1)
        split_depth.texture.use(location=1)
    prog = gpu.program("line_layer", **defines)
    gpu.set(prog, {"line_colour": 6, "line_depth": 7})
    if peel is not None:
        gpu.set(prog, peel)
    if split is not None:
        gpu.set(prog, {"split_depth": 1, "split_behind": behind, **values, **split_depth.uniforms("split")})
    gpu.fullscreen(prog)
    fbo.depth_mask = True
    fbo.use()
