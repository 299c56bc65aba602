"""Depth peeling (Everitt 2001) of the translucent fills: how deep they stack, counted first from their own
depth, then the nearest remaining layer per sample, one pass per layer, composited front to back — correct for
nested and overlapping structures in any order."""

from __future__ import annotations

import numpy as np

from ..plan import intersection, union
from . import Tile
from .fills import deferred_fill, fill
from .lines import composite_lines

_CHANNEL = {"r": (1.0, 0.0, 0.0, 0.0), "g": (0.0, 1.0, 0.0, 0.0)}
_BLANK_MARK = np.array([0, 0xFFFFFFFF, 0xFFFFFFFF, 0, 0], np.uint32)  # unpeeled.glsl: left, x0, y0, x1, y1


def count_layers(tile: Tile) -> dict:
    """{structure name: the deepest translucent layer it lies in} (1: never behind another), counted from the
    own-depth textures of `plan.sources` in one full-screen pass (layer_count.glsl), which also leaves the
    nearest of them per sample in `target.front()`."""
    gpu, ctx, plan, target = tile.gpu, tile.ctx, tile.plan, tile.target
    with gpu.timed("count_layers"):
        sources = plan.sources
        n = len(sources)
        texture_of: dict = {}
        for e in plan.translucent:
            texture_of.setdefault(plan.own[e.name], tile.owns[e.name])
        for i, source in enumerate(sources):
            texture_of[source].texture.use(location=i)
        deepest = gpu.storage("deepest", 4 * n, binding=1)
        deepest.write(np.ones(n, np.uint32).tobytes())
        # a variant per four sources, padded with empty ones: the number of groups changes as the view turns, and
        # llvmpipe compiles each new variant at its first draw (≈ 150 ms of a 256² frame); a loop of constant
        # length is unrolled (one length for all, 32, with the sources in use a uniform, made the pass 2× slower)
        size = min(-(-n // 4) * 4, plan.max_sources)
        pad = size - n
        placed = {"PLACED": 1} if any(texture_of[s].placed for s in sources) else {}
        prog = gpu.program("layer_count", SOURCES=size, **({"MULTISAMPLE": 1} if tile.multisampled else {}), **placed)
        prog["Deepest"].binding = 1  # moderngl links every block at binding 0
        gpu.set(
            prog,
            {
                "sources": tuple(range(size)),
                "channels": tuple(_CHANNEL[texture_of[s].channel] for s in sources) + ((0.0,) * 4,) * pad,
                "shifts": tuple(texture_of[s].shift for s in sources) + ((0, 0),) * pad,
                "rects": tuple(texture_of[s].bounds for s in sources) + ((0, 0, 0, 0),) * pad,
                "tie_window": max(e.tie for e in plan.translucent),
            },
        )
        _, fbo = target.front()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.enable_only(0)
        boxes = [e.box for e in plan.translucent]
        ctx.scissor = None if None in boxes else union(boxes)  # only where translucent structures are
        gpu.fullscreen(prog)
        ctx.scissor = None
        ctx.memory_barrier()  # the shader's writes before the buffer is read (llvmpipe reads stale ones without)
        counts = np.frombuffer(deepest.read(4 * n), np.uint32)
        target.draw.use()
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
    return {e.name: int(counts[sources.index(plan.own[e.name])]) for e in plan.translucent}


def peel(tile: Tile, line_layer: tuple | None, deepest: dict | None):
    """The translucent fills by depth peeling, a generator that pauses after each layer.

    Each structure shows its own nearest layer only, so a sample holds at most one layer per structure. Into
    each layer go the lines between it and the layer before (from `line_layer`), over its fill; one more pass
    takes the lines behind the last layer. The deferred structures (`plan.deferred`) take their shaded nearest
    layer from their preparation pass: a full-screen pass within their box on screen instead of their mesh.
    With `deepest` ({name: its deepest layer}, `count_layers`), a structure sits out the layers below it; and a
    structure whose fill left no sample behind a layer (unpeeled.glsl) sits out the rest, the others draw the
    next layer only within the box of the samples they left."""
    gpu, ctx, plan, target = tile.gpu, tile.ctx, tile.plan, tile.target
    translucent = plan.translucent
    peels = target.peel_buffers()
    peels["accum_fbo"].use()
    peels["accum_fbo"].clear(0.0, 0.0, 0.0, 0.0)
    target.depth.use(location=4)
    marks = gpu.storage("marks", 20 * len(translucent), binding=0)
    blank = np.tile(_BLANK_MARK, len(translucent)).tobytes()
    left = [(i, e, None) for i, e in enumerate(translucent)]  # structures with samples left, and their box
    layers = plan.peel_layers if deepest is None else min(max(deepest.values()), plan.peel_layers)
    # where a layer can have anything, its lines and fills composited only there: all of the target for the
    # first (lines anywhere go into it), then what the layer before drew, since all of this layer lies behind
    # that one. (Its clear stays whole: cleared only there, one pixel of the liver's frame came out otherwise.)
    region = None
    for k in range(layers + (line_layer is not None)):
        with gpu.timed("peel_layers"):
            fbo = peels["fbos"][k % 2]
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable_only(ctx.DEPTH_TEST)  # the nearest fragment wins; blending happens when compositing
            ctx.depth_func = "<"
            peels["depths"][(k + 1) % 2].use(location=5)
            layer = {"opaque_depth": 4, "previous_depth": 5, "first_layer": k == 0}
            fills = left if k < layers else []  # the last pass: lines only
            if deepest is not None:
                fills = [f for f in fills if deepest[f[1].name] > k]
            if fills:
                marks.write(blank)
            drawn = []
            for i, e, box in fills:
                ink, its = tile.inks.get(e.name), {**layer, "structure_index": i}
                drawn.append(intersection(e.box, box))
                if e.name in plan.deferred:
                    deferred_fill(tile, e, ink, tile.owns[e.name], peel=its, within=box)
                    continue
                visible = not (plan.layer == "hatching" and ink is None)
                ctx.scissor = box
                fill(
                    tile,
                    e,
                    plan.fill_scale if visible else 0.0,
                    ink=ink,
                    mode=plan.fill_mode,
                    peel=its,
                    own=tile.owns[e.name],
                )
                ctx.scissor = None
            fbo.scissor = peels["accum_fbo"].scissor = region  # applied by use()
            if line_layer is not None:
                composite_lines(tile, line_layer, fbo, peel=layer)  # without writing depth: the fill's stays
            peels["accum_fbo"].use()
            ctx.enable_only(ctx.BLEND)
            ctx.blend_func = ctx.ONE_MINUS_DST_ALPHA, ctx.ONE  # the new layer goes under what is in front
            composite(tile, peels["colour"])
            fbo.scissor = peels["accum_fbo"].scissor = None
            region = None if None in drawn else union(drawn) if drawn else region
            if fills:
                ctx.memory_barrier()
                left = still_to_peel(left, np.frombuffer(marks.read(len(blank)), np.uint32).reshape(-1, 5))
        if fills and not left:  # this layer was empty, and it took the lines behind the one before
            break
        yield
    target.draw.use()
    ctx.enable_only(ctx.BLEND)
    ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
    composite(tile, peels["accum"])
    ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
    ctx.depth_func = "<="


def composite(tile: Tile, texture) -> None:
    """A (multisampled) premultiplied layer onto the bound target under the current blend function."""
    texture.use(location=6)
    prog = tile.gpu.program("composite", **({"MULTISAMPLE": 1} if tile.multisampled else {}))
    tile.gpu.set(prog, {"source": 6})
    tile.gpu.fullscreen(prog)


def still_to_peel(left: list, marks: np.ndarray) -> list:
    """Of the structures (index, entry, box) drawn in a layer of depth peeling, those that marked samples
    still to peel (unpeeled.glsl: marks[index] = left, x0, y0, x1, y1), each with the box of those samples."""
    return [
        (i, item, (int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1)))
        for i, item, _ in left
        for marked, x0, y0, x1, y1 in [marks[i]]
        if marked
    ]
