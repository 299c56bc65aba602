"""Depth peeling (Everitt 2001) of the translucent fills: how deep they stack, counted first from their own
depth, then the nearest remaining layer per sample, one pass per layer, composited front to back — correct for
nested and overlapping structures in any order. Where every translucent structure is deferred (each shows one
layer, its own nearest, shaded by its preparation pass), the layers are sorted per sample in one pass instead."""

from __future__ import annotations

import numpy as np

from ...scene import bounding_sphere
from ..plan import MAX_PEELS, intersection, union
from . import Tile
from .fills import deferred_fill, fill
from .lines import composite_lines

_CHANNEL = {"r": (1.0, 0.0, 0.0, 0.0), "g": (0.0, 1.0, 0.0, 0.0)}
KEPT_LAYER_BYTES = 64 << 20  # the sorted layers' storage is kept for the next frame up to this size
_BLANK_MARK = np.array([0, 0xFFFFFFFF, 0xFFFFFFFF, 0, 0], np.uint32)  # unpeeled.glsl: left, x0, y0, x1, y1


def _sources(tile: Tile, prog_name: str, **defines):
    """The program `prog_name` reading the own-depth textures of `plan.sources` at units 0…, with their
    channels and placements set, and the number of units it took (a variant per four sources, padded with
    empty ones: the number of groups changes as the view turns, and llvmpipe compiles each new variant at its
    first draw, ≈ 150 ms of a 256² frame; a loop of constant length is unrolled, where one length for all, 32,
    with the sources in use a uniform, made the layer count 2× slower)."""
    gpu, plan = tile.gpu, tile.plan
    sources = plan.sources
    n = len(sources)
    texture_of: dict = {}
    for e in plan.translucent:
        texture_of.setdefault(plan.own[e.name], tile.owns[e.name])
    for i, source in enumerate(sources):
        texture_of[source].texture.use(location=i)
    size = min(-(-n // 4) * 4, plan.max_sources)
    pad = size - n
    placed = {"PLACED": 1} if any(texture_of[s].placed for s in sources) else {}
    multisample = {"MULTISAMPLE": 1} if tile.multisampled else {}
    prog = gpu.program(prog_name, SOURCES=size, **multisample, **placed, **defines)
    gpu.set(
        prog,
        {
            "sources": tuple(range(size)),
            "channels": tuple(_CHANNEL[texture_of[s].channel] for s in sources) + ((0.0,) * 4,) * pad,
            "shifts": tuple(texture_of[s].shift for s in sources) + ((0, 0),) * pad,
            "rects": tuple(texture_of[s].bounds for s in sources) + ((0, 0, 0, 0),) * pad,
        },
    )
    return prog, size


def count_layers(tile: Tile) -> dict:
    """{structure name: the deepest translucent layer it lies in} (1: never behind another), counted from the
    own-depth textures of `plan.sources` in one full-screen pass (layer_count.glsl), which also leaves the
    nearest of them per sample in `target.front()`."""
    gpu, ctx, plan, target = tile.gpu, tile.ctx, tile.plan, tile.target
    with gpu.timed("count_layers"):
        sources = plan.sources
        n = len(sources)
        deepest = gpu.storage("deepest", 4 * n, binding=1)
        deepest.write(np.ones(n, np.uint32).tobytes())
        prog, _ = _sources(tile, "layer_count")
        prog["Deepest"].binding = 1  # moderngl links every block at binding 0
        gpu.set(prog, {"tie_window": max(e.tie for e in plan.translucent)})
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


def sort_layers(tile: Tile, line_layer: tuple | None) -> None:
    """The translucent fills, every one deferred (`plan.sorted_layers`), and the line layer, in one pass: the
    layers of each sample sorted by depth (sorted_layers.glsl) — the picture of `peel` without a pass per layer.
    Each structure's shading and ink first go from its hatching group's textures into one storage buffer, within
    its box on screen, so that the pass reads them all."""
    gpu, ctx, plan, target = tile.gpu, tile.ctx, tile.plan, tile.target
    w, h = target.size
    with gpu.timed("pack_layers"):
        boxes = [_box(e.box, w, h) for e in plan.translucent]
        offsets = np.cumsum([0] + [(x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes])
        nbytes = 8 * int(offsets[-1])
        gpu.storage("layers", nbytes, binding=3)
        pack = gpu.program("pack_layers")
        pack["Layers"].binding = 3  # moderngl links every block at binding 0
        _, fbo = target.front()  # a target of the frame's size; the pass writes only the buffer
        fbo.color_mask = False, False, False, False
        fbo.use()
        ctx.enable_only(0)
        ranges = [_eye_range(tile, e) for e in plan.translucent]
        for e, box, offset, eye_range in zip(plan.translucent, boxes, offsets, ranges):
            ink = tile.inks[e.name]
            ink.shading.use(location=0)
            ink.texture.use(location=1)
            gpu.set(pack, {"shading_tex": 0, "ink_tex": 1, "box": box, "offset": int(offset), "eye_range": eye_range})
            ctx.scissor = (box[0], box[1], box[2] - box[0], box[3] - box[1])
            gpu.fullscreen(pack)
        ctx.scissor = None
        fbo.color_mask = True, True, True, True
        # the table in the order of the sources, each source's rows first to end (`members`)
        source_of = {source: i for i, source in enumerate(plan.sources)}
        sources = np.array([source_of[plan.own[e.name]] for e in plan.translucent])
        rows = np.argsort(sources, kind="stable")
        ends = np.searchsorted(sources[rows], np.arange(len(plan.sources) + 1))
        members = np.c_[ends[:-1], ends[1:]]
        table = np.zeros((len(boxes), 16), np.float32)
        ints = table.view(np.int32)
        for row, i in enumerate(rows):
            e, box = plan.translucent[i], boxes[i]
            s = e.structure
            ints[row, 0:4] = box
            ints[row, 4:7] = sources[i], offsets[i], box[2] - box[0]
            table[row, 8:12] = (*s.line_color, s.opacity)
            # its setback behind the structures before it (plan.TIE_STEP), deferred_fill's same_layer, the range
            # pack_layers.glsl stored the layer in
            table[row, 12:16] = e.tie, 0.02 * s.mesh.feature_size, *ranges[i]
        gpu.storage("layer_table", table.nbytes, binding=2).write(table.tobytes())
        ctx.memory_barrier()  # the copies before the pass reads them
    with gpu.timed("sort_layers"):
        occlusion, hidden = tile.occlusion()
        defines = {"MAX_LAYERS": MAX_PEELS, **({"LINES": 1} if line_layer is not None else {}), **occlusion}
        prog, units = _sources(tile, "sorted_layers", **defines)
        gpu.set(prog, hidden)
        prog["Table"].binding = 2
        prog["Layers"].binding = 3
        target.depth.use(location=units)
        rows_of = [tuple(int(v) for v in m) for m in members] + [(0, 0)] * (units - len(members))
        values = {"opaque_depth": units, "projection": tile.common["projection"], "members": tuple(rows_of)}
        if line_layer is not None:
            line_layer[0].use(location=units + 1)
            line_layer[1].use(location=units + 2)
            values.update(line_colour=units + 1, line_depth=units + 2)
        gpu.set(prog, values)
        target.draw.use()
        ctx.enable_only(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        boxes_on_screen = [e.box for e in plan.translucent]
        ctx.scissor = None if line_layer is not None or None in boxes_on_screen else union(boxes_on_screen)
        gpu.fullscreen(prog)
        ctx.scissor = None
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<="
        if nbytes > KEPT_LAYER_BYTES:  # an export's: not kept for the next frame
            gpu.release_storage("layers")


def _eye_range(tile: Tile, e) -> tuple[float, float]:
    """The eye distances (near, far) a structure's surface can have in this view: its bounding sphere's."""
    centre, radius = bounding_sphere(e.structure)
    camera = tile.camera
    depth = float(np.dot(camera.eye - centre, camera.direction))
    pad = 0.02 * radius + 1e-9
    return max(depth - radius - pad, 0.0), depth + radius + pad


def _box(box, w: int, h: int) -> tuple[int, int, int, int]:
    """x0, y0, x1, y1 (exclusive) of a box on screen (None: the whole target), within the target."""
    x, y, bw, bh = intersection(box, (0, 0, w, h)) or (0, 0, w, h)  # None only for two Nones
    return x, y, x + bw, y + bh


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
