"""The plan of one frame: which passes run, over which structures, in which order, sharing which targets.

Pure data from the scene, the camera and the target size (no GL); `Renderer` carries it out. A structure's
own nearest surface, its hatching ink and its translucent layer are screen images of that structure alone,
so each needs a target of its own only where it overlaps another on screen. Structures whose boxes on screen lie
apart share one: they form a *group*, and each pass that needs such a target runs once per group instead of
once per structure (an atlas of 26 organs in a handful of groups, 64 tiles of one surface in one). Within a
box only its own structure is drawn, so sharing changes no pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scene import bounding_sphere
from ..stages import Stages, line_pixels, stages

OWN_PAGES_BYTES = 256 << 20  # own-depth pages of a frame past this are packed (`pack`)
MAX_PEELS = 8  # depth-peeling layers at most (the stop rule ends it earlier, at the first empty layer)
SORTED_BYTES = 512 << 20  # the sorted layers' copy of the deferred structures' shading past this: peeled instead
# Coincident surfaces (organ parts that share faces, or lie on one another up to their meshes' chords) have the
# same depth only up to rounding and chord error: the nearer of two would change from sample to sample. Each
# structure's fills are set behind those before it in the scene by TIE_STEP of the scene's radius per place (eye
# distance), TIE_SPAN of it at most over the scene, so the scene's order decides ties closer than the setbacks.
# [choice] docs/algorithms.md §6.6: the liver's parts lie within 3e-6 (shared faces) to 1e-3 (chords) of each other
TIE_STEP = 1.6e-4
TIE_SPAN = 4e-3
# how far behind an occluder's surface (`Structure.occlusion`) a fill or line must lie to be hidden, of the scene's
# radius: its own surface, computed by another program, is not behind itself
OCCLUSION_TOLERANCE = 1e-5
# a structure whose box on screen lies at least this share within another's box stacks with it for certain
# (an organ's capsule around its segments): where every such layer is sorted, no count is needed to know it
NESTED = 0.5

Box = tuple[int, int, int, int]  # x, y, width, height in GL window coordinates (row 0 at the bottom)

_BOX_CORNERS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)


def screen_rect(bounds, view_projection, w: int, h: int, margin: int = 2) -> Box | None:
    """The box that a model-space box covers in a w × h target, widened by `margin` pixels; None where part of it
    lies behind the eye."""
    lo, hi = bounds
    clip = (lo + (hi - lo) * _BOX_CORNERS) @ view_projection[:, :3].T + view_projection[:, 3]
    if (clip[:, 3] <= 1e-9).any():
        return None
    ndc = clip[:, :2] / clip[:, 3:4]
    x0, y0 = np.floor((ndc.min(0) * 0.5 + 0.5) * (w, h)) - margin
    x1, y1 = np.ceil((ndc.max(0) * 0.5 + 0.5) * (w, h)) + margin
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    return int(x0), int(y0), max(int(x1 - x0), 0), max(int(y1 - y0), 0)


def intersection(a: Box | None, b: Box | None) -> Box | None:
    """The overlap of two boxes; None is all of the target."""
    if a is None or b is None:
        return a if b is None else b
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def union(boxes) -> Box:
    """The box around boxes."""
    x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
    return x0, y0, max(b[0] + b[2] for b in boxes) - x0, max(b[1] + b[3] for b in boxes) - y0


def overlap(a: Box | None, b: Box | None) -> bool:
    """Whether two boxes share a pixel (None, all of the target, overlaps everything)."""
    if a is None or b is None:
        return True
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def boxes_nest(boxes, w: int, h: int) -> bool:
    """Whether one of the boxes lies at least `NESTED` of its area within another (None: the whole target)."""
    if len(boxes) < 2:
        return False
    b = np.array([box or (0, 0, w, h) for box in boxes], np.int64)
    x0, y0, x1, y1 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    across = np.clip(np.minimum(x1[:, None], x1) - np.maximum(x0[:, None], x0), 0, None)
    up = np.clip(np.minimum(y1[:, None], y1) - np.maximum(y0[:, None], y0), 0, None)
    shared = (across * up).astype(np.float64)
    np.fill_diagonal(shared, 0.0)
    smaller = np.minimum(b[:, 2] * b[:, 3], (b[:, 2] * b[:, 3])[:, None]).astype(np.float64)
    return bool((shared >= NESTED * np.maximum(smaller, 1.0)).any())


def groups_apart(entries) -> tuple[tuple, ...]:
    """The entries in groups whose boxes are pairwise apart: first fit in the entries' order (a structure with
    no box, reaching behind the eye, is a group of its own)."""
    groups: list[list] = []
    for e in entries:
        for g in groups:
            if e.box is not None and all(not overlap(e.box, other.box) for other in g):
                g.append(e)
                break
        else:
            groups.append([e])
    return tuple(tuple(g) for g in groups)


@dataclass(frozen=True)
class Placement:
    """Where an own-depth group lies in the target's own-depth pages: groups overlap on screen, so each is moved
    to a free part of a page. rect is its box on screen (x, y, width, height); a page texel is a target pixel
    plus shift."""

    page: int
    rect: Box
    shift: tuple[int, int]

    @property
    def bounds(self) -> tuple[int, int, int, int]:
        """x0, y0, x1, y1 (exclusive) of rect, as the shaders test it."""
        x, y, w, h = self.rect
        return x, y, x + w, y + h


def pack(rects, width: int, height: int) -> tuple[Placement, ...]:
    """Screen boxes placed in pages of width × height, tallest first: where it lies on screen if that part of a
    page is still free (unmoved, its samples are the frame's bit for bit), else at the first free spot beside
    or above a box placed before, else unmoved on a new page."""
    pages: list[list[Box]] = []
    places: dict[int, Placement] = {}
    for i in sorted(range(len(rects)), key=lambda i: (-rects[i][3], i)):
        rect = rects[i]
        spot = next(
            ((p, rect[0], rect[1]) for p, used in enumerate(pages) if not any(overlap(rect, u) for u in used)), None
        )
        if spot is None:
            spot = next(
                (
                    (p, *xy)
                    for p, used in enumerate(pages)
                    for xy in [_free_spot(used, rect[2], rect[3], width, height)]
                    if xy is not None
                ),
                None,
            )
        if spot is None:
            pages.append([])
            spot = (len(pages) - 1, rect[0], rect[1])
        page, x, y = spot
        pages[page].append((x, y, rect[2], rect[3]))
        places[i] = Placement(page, rect, (x - rect[0], y - rect[1]))
    return tuple(places[i] for i in range(len(rects)))


def _free_spot(used: list, w: int, h: int, width: int, height: int) -> tuple[int, int] | None:
    """The lowest, then leftmost, corner beside or above a used box where a w × h box fits the page and
    overlaps none."""
    corners = sorted(
        {(0, 0), *((x + bw, y) for x, y, bw, _ in used), *((x, y + bh) for x, y, _, bh in used)},
        key=lambda c: (c[1], c[0]),
    )
    for x, y in corners:
        if x + w <= width and y + h <= height and not any(overlap((x, y, w, h), u) for u in used):
            return x, y
    return None


@dataclass(frozen=True, eq=False)
class Entry:
    """One structure in a frame: its stages, its eye distance (the opaque fills go front to back) and its box
    on screen, widened by its line width so its lines stay inside (None: all of the target)."""

    structure: Any
    mesh: Any  # the mesh it is drawn from in this frame (a decimated copy while streaming)
    stages: Stages
    distance: float
    box: Box | None
    tie: float = 0.0  # eye distance its fills are set back by: its place in the scene's order (TIE_STEP)

    @property
    def name(self) -> str:
        return self.structure.name


@dataclass(frozen=True, eq=False)
class Plan:
    """What a frame draws, in order.

    hatch_groups : the hatched structures; each group's preparation pass and line searches share one set of
        preparation textures and one ink texture.
    own : structure name → where its own nearest surface is read: ("ink", hatch group) in a single-sampled frame,
        whose preparation pass saw that layer, else ("own", own group): one pass over the group's meshes.
    own_groups : the groups of the own-depth passes.
    own_places : where each own-depth group lies in the own-depth pages (`Placement`); with `own_packed` the
        pages hold the groups side by side, so an atlas of 20 overlapping groups needs the pixels of their boxes,
        not 20 targets; else each group has a page of its own, unmoved.
    opaque : the opaque fills (Γ = 5, opacity 1), front to back.
    translucent_groups : the translucent fills in groups; one group is drawn in one pass with each structure's
        nearest layer, several by depth peeling with `peel_layers` layers at most.
    translucent : the same structures in the scene's order (which decides ties between coincident surfaces).
    lines : the structures whose lines are drawn; `line_layer` whether they go through a layer of their own
        (where a line can lie behind another structure's translucent fill) or straight over the fills.
    deferred : the translucent hatched structures whose preparation pass shades their nearest layer too, so
        their fill is a full-screen pass within their box instead of a second pass over the mesh (multisampled,
        only in depth peeling).
    sortable : every translucent structure is deferred, so each shows exactly one layer, its own nearest, and
        the copy of their shading stays within SORTED_BYTES (see `sorted_layers`).
    nested : the box of a translucent structure lies mostly within another's (`boxes_nest`): their layers stack.
    occluders : the structures whose surface hides what lies behind it (`Structure.occlusion` > 0), drawn in one
        pass before the fills (passes/occlusion.py); `occlusion_tolerance` (eye units) how far behind it counts.
    """

    entries: tuple[Entry, ...]
    hatch_groups: tuple[tuple[Entry, ...], ...]
    own: dict
    own_groups: tuple[tuple[Entry, ...], ...]
    own_places: tuple[Placement, ...]
    own_packed: bool
    opaque: tuple[Entry, ...]
    translucent_groups: tuple[tuple[Entry, ...], ...]
    translucent: tuple[Entry, ...]
    peel_layers: int
    lines: tuple[Entry, ...]
    line_layer: bool
    deferred: frozenset
    sortable: bool = False
    nested: bool = False
    occluders: tuple[Entry, ...] = ()
    occlusion_tolerance: float = 0.0
    layer: str | None = None
    fill_scale: float = 1.0  # the translucent fills' colour (0: depth only, for the line layers' images)
    opaque_scale: float = 1.0  # the opaque fills' colour
    fill_mode: int = 0  # 1 the shading alone, 2 the hatching alone (for the layer images)
    max_sources: int = 16  # own-depth textures one pass can read (the fragment shader's texture units)

    @property
    def own_pages(self) -> int:
        """How many own-depth pages the frame needs."""
        return max((p.page for p in self.own_places), default=-1) + 1

    @property
    def peeled(self) -> bool:
        return self.peel_layers > 0

    @property
    def sources(self) -> tuple:
        """The own-depth textures that hold the translucent structures (("ink" or "own", group)), in order."""
        return tuple(dict.fromkeys(self.own[e.name] for e in self.translucent))

    @property
    def counts_layers(self) -> bool:
        """Whether the renderer counts how deep the translucent layers stack before peeling (one full-screen
        pass over `sources`): so structures that never lie behind another need no layer of their own, and a
        frame whose translucent structures only touch needs no peeling. Not where the layers are sorted and
        nest for certain: the count would only say that they stack (an eighth of the HuBMAP liver's frame at
        Γ 3.5 with 4× MSAA, a quarter of its 2400 × 1800 export)."""
        return self.peeled and len(self.sources) <= self.max_sources and not (self.sortable and self.nested)

    @property
    def sorted_layers(self) -> bool:
        """Whether, where the translucent structures stack (they nest, or the layer count says so), one pass
        sorts each sample's layers instead of depth peeling (`peeling.sort_layers`; it reads the sources as
        the layer count does)."""
        return self.sortable and self.peeled and len(self.sources) <= self.max_sources


def line_margin(structure, full_height: int) -> int:
    """Pixels by which a structure's lines can reach past its box on screen: a line quad is at most a line width
    wide (in pixels), but at least a pixel (lines.glsl `reach`)."""
    return math.ceil(line_pixels(full_height, structure.line_width)) + 3


def plan_frame(
    scene,
    meshes: dict,
    view_projection,
    size: tuple[int, int],
    full_height: int,
    samples: int,
    layer: str | None = None,
    deferred: bool = True,
    max_sources: int = 16,
    sort: bool = True,
) -> Plan:
    """The plan of one frame (or tile) of `scene`.

    meshes : structure name → the mesh it is drawn from (its own, or a decimated copy).
    view_projection : (4, 4) model → clip of this target; size its (width, height); full_height the frame's
        height in pixels (line widths and hatching cells follow it).
    samples : the target's samples (1: single-sampled, where hatching gives the own depth and fills may defer).
    layer : None for the frame, a stage name for its coverage image, or "fills" for the frame without lines.
    deferred : allow the deferred fill (False: always the forward one, for comparison).
    sort : allow the sorted layers (False: always depth peeling, for comparison).
    max_sources : how many own-depth textures the layer count may read at once.
    """
    camera, (w, h) = scene.camera, size
    eye = camera.eye
    shown = [s for s in scene if s.visible and s.opacity > 0]
    radius = bounding_sphere(scene)[1] if shown else 0.0
    step = radius * min(TIE_STEP, TIE_SPAN / max(len(shown) - 1, 1))
    entries = []
    for i, s in enumerate(shown):
        mesh = meshes.get(s.name, s.mesh)
        distance = float(np.linalg.norm(eye - bounding_sphere(s)[0]))
        margin = line_margin(s, full_height)
        box = screen_rect(mesh.bounds, view_projection, w, h, margin)
        entries.append(Entry(s, mesh, stages(s.gamma), distance, box, i * step))
    opaque = tuple(
        sorted((e for e in entries if e.stages.plain_phong and e.structure.opacity >= 1), key=lambda e: e.distance)
    )
    translucent = tuple(
        e for e in entries if e.stages.fills and not (e.stages.plain_phong and e.structure.opacity >= 1)
    )
    lined = [e for e in entries if e.stages.silhouettes or e.stages.contours or e.stages.suggestive]
    lines = tuple(lined) if layer in (None, "silhouette", "contours", "suggestive") else ()
    hatched = [e for e in entries if e.stages.hatching] if layer != "shading" else []
    single = samples <= 1
    hatch_groups = groups_apart(hatched)
    translucent_groups = groups_apart(translucent)
    # multisampled, only in depth peeling, where it saves a pass over the mesh per layer: its samples come from
    # the own depth and its colour from the pixel centres, which at the edge of a fold may be the other side's
    peel = len(translucent_groups) > 1
    # each structure shows its nearest layer (within a tolerance, so a fold's edge may add one), hence as many
    # layers as structures at most; the peeling stops at the first empty one
    peel_layers = min(len(translucent), MAX_PEELS) if peel else 0
    defer = (
        frozenset(e.name for e in translucent if e.stages.hatching)
        if deferred and layer is None and (single or peel)
        else frozenset()
    )
    # Lines go over the fill they lie on and under the translucent fills in front of them. Drawn before a
    # translucent fill, the depth of a line's faint part (its edges, its fade above Γ = 4) would keep the fill
    # from the pixels under it; so where a line can lie behind another structure's translucent fill (several
    # translucent groups, or lines of structures outside the one group) all lines go through a layer of their
    # own, composited into the fills. Otherwise each structure's lines lie in its own box only, where no other
    # fill is drawn, and go straight over the fills.
    fillers = {e.name for e in translucent}
    line_layer = bool(lines) and (
        len(translucent_groups) > 1 or (bool(translucent) and any(e.name not in fillers for e in lines))
    )
    # the own nearest surface of every structure whose lines or translucent fill need it: in a single-sampled
    # frame the preparation pass of its hatching saw it; the others are drawn in groups, the translucent
    # structures apart from the others (their textures tell how deep the translucent layers stack), so that one
    # translucent group lies in one texture (the line layer is split by it)
    ink_ok = single and not (
        line_layer and len(translucent_groups) == 1 and not all(e.stages.hatching for e in translucent)
    )
    in_hatch = {e.name: i for i, g in enumerate(hatch_groups) for e in g}
    own = {e.name: ("ink", in_hatch[e.name]) for e in translucent if ink_ok and e.name in in_hatch}
    fills_own = [e for e in translucent if e.name not in own]
    lines_own = [e for e in lines if e.name not in own and e.name not in fillers]
    own_groups = groups_apart(fills_own) + groups_apart(lines_own)
    own.update({e.name: ("own", i) for i, g in enumerate(own_groups) for e in g})
    full = (0, 0, w, h)
    rects = [full if any(e.box is None for e in g) else union([e.box for e in g]) for g in own_groups]
    # packed only where a page per group would be large: reading through a group's shift and box costs its
    # readers a test per sample (a tenth of a 512² frame of the HuBMAP liver with 4× MSAA)
    packed = len(rects) * w * h * samples * 4 > OWN_PAGES_BYTES
    own_places = pack(rects, w, h) if packed else tuple(Placement(i, r, (0, 0)) for i, r in enumerate(rects))
    areas = sum(b[2] * b[3] for e in translucent for b in [e.box or full])
    sortable = sort and all(e.name in defer for e in translucent) and 8 * areas <= SORTED_BYTES
    return Plan(
        entries=tuple(entries),
        hatch_groups=hatch_groups,
        own=own,
        own_groups=own_groups,
        own_places=own_places,
        own_packed=packed,
        opaque=opaque,
        translucent_groups=translucent_groups,
        translucent=translucent,
        peel_layers=peel_layers,
        lines=lines,
        line_layer=line_layer,
        deferred=defer,
        sortable=sortable,
        nested=boxes_nest([e.box for e in translucent], w, h),
        occluders=tuple(e for e in entries if e.structure.occlusion > 0),
        occlusion_tolerance=OCCLUSION_TOLERANCE * radius,
        layer=layer,
        fill_scale=1.0 if layer in (None, "shading", "hatching", "fills") else 0.0,
        opaque_scale=1.0 if layer in (None, "shading", "fills") else 0.0,
        fill_mode={"shading": 1, "hatching": 2}.get(layer or "", 0),
        max_sources=max_sources,
    )
