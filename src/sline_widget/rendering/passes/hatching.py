"""Line-search hatching (paper §3.4): the preparation pass of smart seeds and the line search, per structure,
into the ink of its hatching group (structures apart on screen, so one texture holds them all)."""

from __future__ import annotations

import math

import numpy as np

from ...stages import HATCH, line_pixels
from . import Own, Tile
from .fills import shading_uniforms

TILE_MARGIN = 128  # pixels: the line search's cap on steps, and so how far tiles of a large frame overlap


def level_blend(x: float) -> float:
    """How far the seeds have faded to the next grid level at x = log2(distance / fit) (a smoothstep over
    the last `HATCH["level_fade"]` of the level)."""
    fade = HATCH["level_fade"]
    if fade <= 0:
        return 0.0
    t = min(max((x - math.ceil(x) + fade) / fade, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def hatch_group(tile: Tile, n: int, group) -> None:
    """The hatching of the n-th group into one ink: the preparation passes of all its structures, then all
    their line searches, each within the structure's box (their boxes lie apart, so they share the textures).
    Two passes a group, not two a structure: llvmpipe finishes its work whenever the target changes."""
    preparation, ink = tile.target.hatch(n)
    with tile.gpu.timed("seeds"):
        ink.fbo.use()
        ink.fbo.clear(0.0, 0.0, 0.0, 0.0)
    kinds: dict[tuple, list] = {}  # the structures by the variant of the passes they need
    for e in group:
        level = grid_level(tile, e)
        kinds.setdefault((e.name in tile.plan.deferred, level[1] > 0), []).append((e, level))
        tile.inks[e.name] = ink
        if tile.plan.own.get(e.name, (None,))[0] == "ink":  # its preparation pass sees its nearest layer
            tile.owns[e.name] = Own.whole(ink.texture, "g")
    for (deferred, fade), members in kinds.items():
        with tile.gpu.timed("seeds"):
            fbo = ink.deferred_fbo(preparation, fade) if deferred else preparation.fbo(fade)
            fbo.use()
            for e, _ in members:
                # only the structure's box on screen: nothing outside it is read, since a line search started
                # inside stops at the first texel off the mesh, which the box's margin holds
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=e.box)
            for e, level in members:
                seeds(tile, e, level, deferred)
        with tile.gpu.timed("line_search"):
            ink.search_fbo(preparation).use()
            for e, level in members:
                line_search(tile, e, preparation, ink, level)


def grid_level(tile: Tile, e) -> tuple[float, float, int, int, float]:
    """(cell size, blend to the next grid level, steps, steps on the next level's grid, stroke width in
    pixels) of a structure's hatching in this view."""
    s, camera, dist = e.structure, tile.camera, e.distance
    F = s.mesh.feature_size  # the structure's own, so a decimated copy draws alike
    # cell size follows F and the camera distance in power-of-two steps (paper §3.4.5), so seeds keep their
    # size on screen while zooming and swim only when the level changes
    fit = F / math.sin(math.radians(camera.fov) / 2)
    x = math.log2(max(dist / fit, 1e-6))
    level = 2.0 ** math.ceil(x)
    # over the last part of a level the seeds fade to those of the next, twice as large, so a zoom never
    # switches the pattern at once
    blend = level_blend(x)
    cell = HATCH["cell"] * F * level
    px_per_unit = tile.full_height / (
        2 * (camera.distance if camera.orthographic else dist) * math.tan(math.radians(camera.fov) / 2)
    )
    reach = HATCH["reach"] * cell * px_per_unit
    steps = 1 if s.hatching == "stipple" else int(min(max(round(reach), 2), TILE_MARGIN))
    coarse_steps = 2 if s.hatching == "stipple" else int(min(max(round(2 * reach), 2), TILE_MARGIN))
    # the strokes' core follows the lines' width rule (issue 17): pixels of the full frame, so an export drawn
    # larger has finer strokes as it has finer lines; at most a quarter of a cell, so strokes never merge
    width = min(HATCH["width"] * line_pixels(tile.full_height, s.line_width), 0.25 * cell * px_per_unit)
    return cell, blend, steps, coarse_steps, width


def seeds(tile: Tile, e, level: tuple, deferred: bool) -> None:
    """The preparation pass of one structure into the bound targets: smart seeds, screen-space k, O_h, and
    with `deferred` the shading of its nearest layer as well."""
    gpu, ctx = tile.gpu, tile.ctx
    s, st = e.structure, e.stages
    buffers = tile.draw_buffers(e)
    cell, blend, width = level[0], level[1], level[4]
    ctx.enable_only(ctx.DEPTH_TEST)
    colors = tile.colors(e) if deferred else None  # only the deferred variant shades
    defines = {"DEFERRED": 1} if deferred else {}
    if colors is not None:
        defines["VERTEX_COLOR"] = 1
    prog = gpu.program("seeds", **defines, **({"FADE": 1} if blend > 0 else {}))
    gpu.set(prog, tile.common)
    gpu.set(
        prog,
        {
            "bounds_lo": tuple(s.mesh.bounds[0] - np.asarray(gpu.origin)),
            "cell": cell,
            "stroke_width": width,
            "beta": HATCH["beta"],
            "theta_c_h": st.theta_c_h,
            **shading_uniforms(s, st),
        },
    )
    gpu.cull(buffers)
    buffers.vao(prog, True, colors).render()
    ctx.disable(ctx.CULL_FACE)


def line_search(tile: Tile, e, preparation, ink, level: tuple) -> None:
    """The line search of one structure (Algorithm 1) into the bound ink, within its box."""
    gpu, ctx = tile.gpu, tile.ctx
    _, blend, steps, coarse_steps, width = level
    # only where the preparation pass drew a surface (its depth below the far plane's, ON_SURFACES): a box on
    # screen is mostly off its structure (the HuBMAP liver's 26 boxes cover 6 frames, their surfaces 1.4)
    ctx.enable_only(ctx.DEPTH_TEST)
    ctx.depth_func = ">"
    preparation.prep.use(location=0)
    preparation.flow.use(location=1)
    preparation.coarse.use(location=2)
    prog = gpu.program("line_search", ON_SURFACES=1, **({"COARSE": 1} if blend > 0 else {}))
    gpu.set(
        prog,
        {
            "prep": 0,
            "flow": 1,
            "coarse": 2,
            "coarse_blend": blend,
            "max_steps": steps,
            "coarse_steps": coarse_steps,
            "step_length": 1.0,
            "tau_w": HATCH["tau_w"],
            "depth_jump": 0.1 * e.structure.mesh.feature_size,
            "stroke_width": width,
            "halo": e.structure.halo,
            "taper": HATCH["taper"],
        },
    )
    # a full-screen pass per structure, but only its box on screen can get ink: on the 26 structures of the
    # HuBMAP liver at Γ 3.5 the line searches took 73–79 ms a frame at 256² and 245–253 at 512², scissored
    # 30–32 and 55–57
    ctx.scissor = e.box
    gpu.fullscreen(prog)
    ctx.scissor = None
    ctx.depth_func = "<="  # the frame's (renderer.py), which the preparation passes draw with too
