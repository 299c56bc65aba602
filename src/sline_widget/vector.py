"""Vector export: the visible silhouettes, contours and suggestive contours of a scene as SVG polylines (or PDF),
one group per structure, for print — the black-and-white line drawings that the experts of Lichtenberg et al.
(VCBM 2016, §5) asked for, optionally over the hatching and shading as an embedded raster layer.

The lines are found on the CPU as the line pass finds them on the GPU (`geometry.zero_segments`, lines.glsl):
the zero set of ⟨n, l⟩ for contours and of κ_r·sin²θ for suggestive contours, gated by conditions 2 and 3 of
Eq. 9 (docs/algorithms.md §4–5). They are joined into chains, projected with the frame's camera and tested point
by point against depth images of the same view: a structure's own nearest surface hides its back lines and tells
the outline from the inside, as the own footprint does in lines.glsl; the opaque fills (Γ = 5, opacity 1) hide
every other line.
"""

from __future__ import annotations

import base64
import math
from pathlib import Path
from typing import NamedTuple
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from .geometry.view import (
    chain_fade,
    chains,
    pixels_per_unit,
    screen_lengths,
    suggestive_segments,
    view_fields,
    zero_segments,
)
from .rendering.renderer import get_renderer
from .rendering.view import frame_view
from .scene import Scene, to_hex
from .stages import SUGGESTIVE_FADE, line_pixels, stages
from .validation import number, pixels

KINDS = ("silhouette", "contours", "suggestive")  # as the layers of `Renderer.frame`
MAX_SVG_SIZE = 8192  # pixels a side of the view the lines are found in (the depth images are that large)
SAMPLE_STEP = 0.5  # pixels between the points tested for visibility along a line
MAX_REACH = 16.0  # lines.glsl: how many line widths a quad reaches out at most, where one pixel is more
INKSCAPE = "http://www.inkscape.org/namespaces/inkscape"


class Polyline(NamedTuple):
    """One visible piece of a line: its kind (an entry of `KINDS`), its points in pixels (x right, y down, row
    0 at the top), its width in pixels as the frame draws it, whether it closes on itself, and how much of it
    shows through the translucent fills in front of it (1 without `fills`, else in quarters) and past the
    occluders (`Structure.occlusion`)."""

    kind: str
    points: np.ndarray
    width: float
    closed: bool
    opacity: float = 1.0


class _View:
    """The frame's camera as matrices, and the projection of model-space points to pixels."""

    def __init__(self, scene: Scene, width: int, height: int):
        self.view, self.projection, _, _ = frame_view(scene, width / height)
        self.view_projection = self.projection @ self.view
        self.size = np.array([width, height], np.float64)

    def pixels(self, p: np.ndarray) -> np.ndarray:
        """(n, 2) pixel positions; a point behind the eye goes far outside the frame."""
        clip = p @ self.view_projection[:, :3].T + self.view_projection[:, 3]
        ahead = clip[:, 3] > 1e-300
        ndc = clip[:, :2] / np.where(ahead, clip[:, 3], 1.0)[:, None]
        xy = np.c_[(ndc[:, 0] + 1) / 2 * self.size[0], (1 - ndc[:, 1]) / 2 * self.size[1]]
        return np.where(ahead[:, None], xy, -1e9)

    def eye_depth(self, p: np.ndarray) -> np.ndarray:
        return -(p @ self.view[2, :3] + self.view[2, 3])

    def units_per_pixel(self, p: np.ndarray) -> np.ndarray:
        """(n,) model units a pixel spans across the view ray at each point, as lines.glsl `width_at`."""
        w = np.maximum(p @ self.view_projection[3, :3] + self.view_projection[3, 3], 1e-30)
        return 2.0 * w / (self.projection[1, 1] * self.size[1])


def pixel_index(xy: np.ndarray, shape) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the pixels that hold points `xy`, clamped to an image of `shape`."""
    h, w = shape
    x = np.clip(np.floor(xy[:, 0]), 0, w - 1).astype(np.int64)
    y = np.clip(np.floor(xy[:, 1]), 0, h - 1).astype(np.int64)
    return y, x


class _Depth:
    """A depth image (eye distance, 0 where nothing lies) read at points. A point is tested against the
    farthest surface among the 3 × 3 pixels around it, and never where one of them is empty: a point between
    pixel centres on a steep surface (near an outline, on a grazing fold) sees the surface at the centres
    nearer than itself, by up to the depth's slope times a pixel."""

    def __init__(self, image: np.ndarray):
        from scipy.ndimage import maximum_filter, minimum_filter

        self.image = image
        self.far = maximum_filter(image, size=3, mode="nearest")
        self.full = minimum_filter(image, size=3, mode="constant", cval=0.0) > 0

    def at(self, xy: np.ndarray, inside: np.ndarray):
        iy, ix = pixel_index(xy, self.image.shape)
        covered = (self.image[iy, ix] > 0) & inside
        return covered, self.full[iy, ix] & inside, self.far[iy, ix]


def scene_lines(scene: Scene, width: int = 800, height: int = 600, fills=None) -> dict[str, list[Polyline]]:
    """{structure name: its visible line pieces} of the frame `sw.render(scene, width, height)` draws: every
    visible structure with opacity above 0 whose Γ shows lines, in the scene's order.

    fills : the frame's fills (`Renderer.fills`) that will lie beneath the lines: a line behind another
        structure's translucent fill then shows by 1 − the fills' alpha there, as the frame composites it
        under that fill (the line layers, and so the lines without `fills`, leave it whole).
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene_lines needs a sline_widget.Scene, got {type(scene).__name__}")
    width, height = pixels(width, "width", MAX_SVG_SIZE), pixels(height, "height", MAX_SVG_SIZE)
    renderer = get_renderer()
    view = _View(scene, width, height)
    shown = [s for s in scene if s.visible and s.opacity > 0]
    opaque = [s for s in shown if stages(s.gamma).plain_phong and s.opacity >= 1]
    blockers = _Depth(renderer.depth(scene, opaque, width, height)) if opaque else None
    translucent = [s for s in shown if stages(s.gamma).fills and s not in opaque]
    show = None if fills is None else 1.0 - np.asarray(fills)[..., 3] / 255.0
    cover_all = _Depth(renderer.depth(scene, translucent, width, height)) if show is not None and translucent else None
    depths: dict[str, np.ndarray] = {}  # each structure's own depth image, drawn once for its lines and occlusion

    def alone(s) -> np.ndarray:
        if s.name not in depths:
            depths[s.name] = renderer.depth(scene, [s], width, height)
        return depths[s.name]

    occluders = [s for s in shown if s.occlusion > 0]
    hiders = _occluders(occluders, [alone(s) for s in occluders]) if occluders else None
    out = {}
    for s in shown:
        st = stages(s.gamma)
        if not (st.silhouettes or st.contours or st.suggestive):
            continue
        own = _Depth(alone(s))
        cover = cover_all
        if cover is not None and s in translucent:  # a line lies over its own fill, under the others'
            others = [t for t in translucent if t is not s]
            cover = _Depth(renderer.depth(scene, others, width, height)) if others else None
        hiding = _Hiding(own, blockers, None if cover is None else (cover, show), hiders)
        out[s.name] = _structure_lines(scene, s, st, view, hiding)
    return out


class _Hiding(NamedTuple):
    """What hides a structure's lines, as the line pass tests its fragments (lines.glsl, occlusion.glsl): its own
    surface; the opaque fills; the translucent fills in front, with how much shows through them, (depth,
    1 − alpha); the occluders (`_occluders`)."""

    own: _Depth
    blockers: _Depth | None
    cover: tuple | None
    hiders: tuple | None

    def test(self, at, inside, depth, tol) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Of fragments at pixels `at` and eye depths `depth`: (visible, on the structure's own footprint, how
        much of each shows)."""
        covered, full, far = self.own.at(at, inside)
        vis = inside & ~(full & (depth > far + tol))
        if self.blockers is not None:
            _, bfull, bfar = self.blockers.at(at, inside)
            vis &= ~(bfull & (depth > bfar + tol))
        shows = np.ones(len(at))
        if self.cover is not None:
            fill_depth, through = self.cover
            _, cfull, cfar = fill_depth.at(at, inside)
            iy, ix = pixel_index(at, through.shape)
            shows = np.where(cfull & (depth > cfar + tol), through[iy, ix], 1.0)
        if self.hiders is not None:
            hider, amount = self.hiders
            _, hfull, hfar = hider.at(at, inside)
            iy, ix = pixel_index(at, amount.shape)
            shows = shows * np.where(hfull & (depth > hfar + tol), 1.0 - amount[iy, ix], 1.0)
        return vis, covered, shows


class _Chains(NamedTuple):
    """A structure's line chains as points: their positions, normals, chain, fade, and per chain whether it
    closes on itself."""

    points: np.ndarray
    normals: np.ndarray
    chain: np.ndarray
    fade: np.ndarray
    closed: np.ndarray


def _occluders(occluders: list, images: list) -> tuple:
    """(the occluders' nearest surface as a `_Depth`, (h, w) the occlusion of the one nearest at each pixel),
    from each one's depth image: what occlusion.glsl reads, for lines behind them to fade as the frame's do."""
    depths = np.stack(images)
    nearest = np.where(depths > 0, depths, np.inf).argmin(0)
    depth = np.take_along_axis(depths, nearest[None], 0)[0]
    amount = np.array([s.occlusion for s in occluders], np.float32)[nearest] * (depth > 0)
    return _Depth(depth), amount


def _structure_lines(scene: Scene, s, st, view: _View, hiding: _Hiding) -> list[Polyline]:
    mesh, camera = s.mesh, scene.camera
    fields = mesh.render_fields()
    F = mesh.feature_size
    width_px = line_pixels(int(view.size[1]), s.line_width)
    if camera.orthographic:
        vf = view_fields(fields, mesh.vertices, view_direction=camera.direction)
    else:
        vf = view_fields(fields, mesh.vertices, camera_position=camera.eye)
    found = []  # (kind, segments, how much of each shows)
    T_contour = max(st.T_S, st.T_C)
    if T_contour > 0:
        seg = zero_segments(vf.ndotl, mesh.vertices, mesh.faces)
        found.append(("contour", seg, np.ones(len(seg.faces))))
    if st.suggestive:
        # conditions 2 and 3 of Eq. 9 at both ends, and the fade of short chains, as the line pass draws them
        seg = suggestive_segments(
            vf.ndotl, vf.kr_s, vf.dwkr, mesh.vertices, mesh.faces, math.cos(st.theta_c_sc), st.t_d / F**2
        )
        per_unit = pixels_per_unit(camera, int(view.size[1]))
        lengths = screen_lengths(seg.start, seg.end, camera.eye, camera.direction, camera.orthographic, per_unit)
        shortest = (SUGGESTIVE_FADE[0] * width_px, SUGGESTIVE_FADE[1] * width_px)
        fade = chain_fade(seg, len(mesh.vertices), lengths, shortest)
        shows = fade > 0
        found.append(("suggestive", type(seg)(*(a[shows] for a in seg)), fade[shows]))

    pieces: list[Polyline] = []
    for kind, seg, fade in found:
        if not len(seg.faces):
            continue
        order, chain, closed = chains(seg, len(mesh.vertices))
        # the points of each chain: its segments' starts, then its last segment's end
        last = np.r_[chain[1:] != chain[:-1], True]
        index = np.repeat(np.arange(len(order)), np.where(last, 2, 1))
        is_end = np.zeros(len(index), bool)
        is_end[np.cumsum(np.where(last, 2, 1)) - 1] = last
        start = seg.start[order][index]
        end_of = seg.end[order][index]
        points = np.where(is_end[:, None], end_of, start)
        point_chain = chain[index]
        point_fade = fade[order][index]
        # the normal there, interpolated along the mesh edge as lines.glsl does
        edge = seg.edges[order][index]
        t = seg.t[order][index]
        which = is_end.astype(np.int64)
        e = edge[np.arange(len(index)), which]
        tt = t[np.arange(len(index)), which]
        normals = fields.normals[e[:, 0]] + tt[:, None] * (fields.normals[e[:, 1]] - fields.normals[e[:, 0]])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        chained = _Chains(points, normals, point_chain, point_fade, closed)
        pieces += _visible_pieces(kind, chained, st, width_px, F, T_contour, view, hiding)
    return pieces


def _visible_pieces(kind, chained: _Chains, st, line_px, F, T_contour, view, hiding: _Hiding):
    """Sample each chain every `SAMPLE_STEP` pixels, test the samples as the line pass's fragments are tested,
    and cut the chains where what the samples show changes; `line_px` is the line width in pixels, F the
    structure's feature size; a chain's fade, how much of the line shows at each point (a short suggestive
    contour's fade, constant along a chain)."""
    points, normals, point_chain, point_fade, closed = chained
    n = len(points)
    same = np.r_[point_chain[1:] == point_chain[:-1], False]
    nxt = np.where(same, np.arange(n) + 1, np.arange(n))
    xy = view.pixels(points)
    # a segment with both ends off the frame is not sampled (what it shows is a mesh edge's length across the
    # frame at most); one reaching from inside to behind the eye, over twice the frame's diagonal at most
    on = ((xy >= 0) & (xy < view.size)).all(axis=1)
    length = np.minimum(np.linalg.norm(xy[nxt] - xy, axis=1), 2 * float(np.hypot(*view.size)))
    steps = np.where(same & (on | on[nxt]), np.maximum(np.ceil(length / SAMPLE_STEP), 1), 1).astype(np.int64)
    which = np.repeat(np.arange(n), steps)
    first = np.cumsum(steps) - steps
    u = (np.arange(len(which)) - first[which]) / steps[which]
    p = points[which] + u[:, None] * (points[nxt[which]] - points[which])
    nrm = normals[which] + u[:, None] * (normals[nxt[which]] - normals[which])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    is_vertex = u == 0
    sample_chain = point_chain[which]
    sample_fade = point_fade[which]

    base = view.pixels(p)
    width = line_px * view.units_per_pixel(p)  # one line width in model units at each sample (lines.glsl)
    per_width = view.pixels(p + width[:, None] * nrm) - base  # one line width across, in pixels
    ppw = np.maximum(np.linalg.norm(per_width, axis=1), 1e-9)
    inside = (base[:, 0] >= 0) & (base[:, 0] < view.size[0]) & (base[:, 1] >= 0) & (base[:, 1] < view.size[1])

    def seen(across):
        """Where a quad's fragment `across` widths out from the line passes the tests of lines.glsl:
        (visible, on the structure's own footprint)."""
        q = p + (across * width)[:, None] * nrm
        at = view.pixels(q)
        depth = view.eye_depth(q) - 0.5 * width  # the quads' half a width toward the eye
        return hiding.test(at, inside, depth, 1e-4 * F)

    shown = np.zeros(len(p))  # the most of the line that shows through the fills in front, over the fragments
    if kind == "suggestive":
        reach = np.maximum(1.0, np.minimum(1.0 / ppw, MAX_REACH))
        label = np.zeros(len(p), np.int64)
        for f in (0.25, 0.5, 0.75, 1.0):
            vis, _, shows = seen(f * reach)
            label[vis] = 3
            shown = np.where(vis, np.maximum(shown, shows), shown)
    else:
        reach = np.maximum(T_contour, np.minimum(1.0 / ppw, MAX_REACH))
        outline = np.zeros(len(p), bool)
        inner = np.zeros(len(p), bool)
        for f in (0.25, 0.5, 0.75, 1.0):
            vis, covered, shows = seen(f * reach)
            outline |= vis & ~covered
            inner |= vis & covered
            shown = np.where(vis, np.maximum(shown, shows), shown)
        label = np.where(outline & (st.T_S > 0), 1, np.where(inner & (st.T_C > 0), 2, 0))
    # kind · 8 + how much shows, in quarters: a line is cut only where that changes by a visible step
    quarters = np.rint(shown * 4).astype(np.int64)
    label = _despeckle(np.where((label > 0) & (quarters > 0), label * 8 + quarters, 0), sample_chain)
    allowed = np.array([0.0, st.T_S, st.T_C, st.T_SC])[label // 8]
    # the line's middle: the quad runs from the contour out along n by its width (Eq. 1)
    centre = base + 0.5 * allowed[:, None] * per_width
    width_px = allowed * ppw

    pieces = []
    change = np.r_[True, (label[1:] != label[:-1]) | (sample_chain[1:] != sample_chain[:-1])]
    run_start = np.nonzero(change)[0]
    run_end = np.r_[run_start[1:], len(label)]
    run_chain = sample_chain[run_start]
    cuts = np.flatnonzero(run_chain[1:] != run_chain[:-1]) + 1  # the samples, hence the runs, go chain by chain
    for starts, ends in zip(np.split(run_start, cuts), np.split(run_end, cuts)):
        runs = list(zip(starts.tolist(), ends.tolist()))
        ring = bool(closed[sample_chain[starts[0]]])
        merged = []
        for a, b in runs:
            if label[a] == 0:
                continue
            # join a visible kind to the one before it, so an outline that becomes an interior contour is unbroken
            lo = a - 1 if a > runs[0][0] and label[a - 1] > 0 else a
            merged.append([np.arange(lo, b)])
        if ring and len(runs) > 1 and label[runs[0][0]] == label[runs[-1][0]] > 0 and len(merged) > 1:
            merged[0] = [merged.pop()[0], merged[0][0]]  # the ring's last run goes on into its first
        whole = ring and len(runs) == 1 and label[runs[0][0]] > 0
        for parts in merged:
            idx = np.concatenate(parts)
            keep = is_vertex[idx]
            keep[0] = keep[-1] = True
            idx = idx[keep]
            pts = centre[idx]
            if whole:
                pts = pts[:-1]  # the ring's last point is its first
            step = np.r_[True, np.any(np.abs(np.diff(pts, axis=0)) > 1e-3, axis=1)]
            pts = pts[step]
            if len(pts) < 2:
                continue
            code = int(label[idx[-1]])
            kind_of = KINDS[code // 8 - 1]
            shows = round((code % 8) / 4 * float(sample_fade[idx].mean()), 2)
            if shows <= 0:  # a short chain's fade rounded to nothing
                continue
            pieces.append(Polyline(kind_of, pts, float(width_px[idx].mean()), whole, shows))
    return pieces


def _despeckle(label: np.ndarray, chain: np.ndarray, shortest: int = 3) -> np.ndarray:
    """Runs of fewer than `shortest` samples (a pixel and a half) between two runs of one label get that label:
    a depth test that flickers for a sample where a line grazes a surface would cut it into needless pieces."""
    change = np.r_[True, (label[1:] != label[:-1]) | (chain[1:] != chain[:-1])]
    start = np.nonzero(change)[0]
    end = np.r_[start[1:], len(label)]
    if len(start) < 3:
        return label
    run_label, run_chain = label[start], chain[start]
    inner = np.arange(1, len(start) - 1)
    short = (
        (end[inner] - start[inner] < shortest)
        & (run_label[inner - 1] == run_label[inner + 1])
        & (run_chain[inner - 1] == run_chain[inner])
        & (run_chain[inner + 1] == run_chain[inner])
    )
    fixed = run_label.copy()
    fixed[inner[short]] = run_label[inner[short] - 1]
    return np.repeat(fixed, end - start)


def vector_path(path) -> Path:
    """`path` as an SVG or PDF file that can be written: ending in .svg or .pdf, in a folder that exists."""
    path = Path(path).expanduser()
    if path.suffix.lower() not in (".svg", ".pdf"):
        raise ValueError(f"{path}: save_svg writes SVG or PDF files; give a path ending in .svg or .pdf")
    if not path.parent.is_dir():
        raise ValueError(f"{path}: the folder {path.parent} does not exist")
    return path


def _xml_id(name: str, used: set) -> str:
    """An XML id made of `name` (letters, digits, '-', '_', '.'; starting with a letter or '_'), unique."""
    base = "".join(c if c.isascii() and (c.isalnum() or c in "-_.") else "_" for c in name) or "_"
    if not (base[0].isalpha() or base[0] == "_"):
        base = "s_" + base
    out, n = base, 2
    while out in used:
        out, n = f"{base}-{n}", n + 1
    used.add(out)
    return out


def svg_document(
    scene: Scene,
    width: int = 800,
    height: int = 600,
    raster: bool = False,
    dpi: float = 96.0,
    line_scale: float = 1.0,
    transparent: bool = False,
    folder=None,
) -> str:
    """The SVG text `save_svg` writes (see there)."""
    if not isinstance(scene, Scene):
        raise ValueError(f"save_svg needs a sline_widget.Scene, got {type(scene).__name__}")
    width, height = pixels(width, "width", MAX_SVG_SIZE), pixels(height, "height", MAX_SVG_SIZE)
    dpi = number(dpi, "dpi", 1e-3, 1e4)
    line_scale = number(line_scale, "line_scale", 0.0, 100.0)
    if line_scale == 0:
        raise ValueError("line_scale must be above 0 (a factor on every stroke width), got 0")
    for what, value in (("raster", raster), ("transparent", transparent)):
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{what} must be True or False, got {value!r}")
    fills = get_renderer().fills(scene, width, height) if raster else None
    lines = scene_lines(scene, width, height, fills)
    pt = 72.0 / dpi  # points per pixel: coordinates and stroke widths are in points, the SVG's user unit
    w_pt, h_pt = width * pt, height * pt
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
        f'xmlns:inkscape="{INKSCAPE}" version="1.1" width="{w_pt:.3f}pt" height="{h_pt:.3f}pt" '
        f'viewBox="0 0 {w_pt:.3f} {h_pt:.3f}">',
        "<title>sline-widget</title>",
        '<metadata id="sline-widget-scene">'
        + escape(scene.to_json(indent=None, relative_to=folder, names_only=folder is None))
        + "</metadata>",
    ]
    if not transparent:
        out.append(f'<rect id="background" width="{w_pt:.3f}" height="{h_pt:.3f}" fill="{to_hex(scene.background)}"/>')
    if raster:
        from .export import encode_png

        data = base64.b64encode(encode_png(fills, transparent=True, level=6)).decode("ascii")
        out.append(
            f'<g id="fills" inkscape:groupmode="layer" inkscape:label="hatching and shading">'
            f'<image width="{w_pt:.3f}" height="{h_pt:.3f}" preserveAspectRatio="none" '
            f'xlink:href="data:image/png;base64,{data}"/></g>'
        )
    used: set = {"background", "fills", "sline-widget-scene"}
    for s in scene:
        if s.name not in lines:
            continue
        opacity = "" if s.opacity >= 1 else f' opacity="{s.opacity:.4g}"'
        out.append(
            f'<g id="{_xml_id(s.name, used)}" inkscape:groupmode="layer" inkscape:label={quoteattr(s.name)} '
            f'fill="none" stroke="{to_hex(s.line_color)}" stroke-linecap="round" stroke-linejoin="round"{opacity}>'
        )
        for kind in KINDS:
            pieces = [p for p in lines[s.name] if p.kind == kind]
            if not pieces:
                continue
            out.append(f'<g class="{kind}" inkscape:label="{kind}">')
            for piece in pieces:
                xy = " ".join(f"{x:.2f},{y:.2f}" for x, y in piece.points * pt)
                tag = "polygon" if piece.closed else "polyline"
                shows = "" if piece.opacity >= 1 else f' stroke-opacity="{piece.opacity:g}"'
                out.append(f'<{tag} stroke-width="{piece.width * pt * line_scale:.3f}"{shows} points="{xy}"/>')
            out.append("</g>")
        out.append("</g>")
    if scene.labels:  # over the lines, in a layer of their own
        from .annotations import scene_layout, svg_group

        out += svg_group(scene_layout(scene, width, height, svg=True), pt, scene.background)
    out.append("</svg>")
    return "\n".join(out) + "\n"


def save_svg(
    scene: Scene,
    path,
    width: int = 800,
    height: int = 600,
    raster: bool = False,
    dpi: float = 96.0,
    line_scale: float = 1.0,
    transparent: bool = False,
) -> Path:
    """Write the visible silhouettes, contours and suggestive contours of the view `sw.render(scene, width,
    height)` shows as SVG polylines, hidden parts removed — or, for a path ending in .pdf, the same drawing as
    a PDF (through cairosvg: ``pip install cairosvg``).

    One group (an Inkscape layer) per structure, named by the structure, in its line colour and opacity, with
    a group per kind of line inside; coordinates and stroke widths are in points, the page width × height
    pixels at `dpi` (96: a pixel is a CSS pixel, 0.75 pt).
    raster : the hatching and shading as an embedded PNG layer beneath the lines (width × height pixels).
    line_scale : a factor on every stroke width, for print where the thinnest lines would vanish.
    transparent : no background rectangle.
    The scene's labels (`Scene.label`) go over the lines in a layer "labels": per label a group naming its
    structure, with the leader line as a <polyline>, the anchor as a <circle> and the text as <text>.
    Returns the path written.
    """
    path = vector_path(path)
    text = svg_document(scene, width, height, raster, dpi, line_scale, transparent, folder=path.parent)
    if path.suffix.lower() == ".pdf":
        try:
            import cairosvg
        except ImportError:
            raise ValueError(
                f"{path}: writing PDF needs cairosvg (pip install cairosvg, and the cairo library); "
                "or give a path ending in .svg"
            ) from None
        cairosvg.svg2pdf(bytestring=text.encode("utf-8"), write_to=str(path))
    else:
        path.write_text(text, encoding="utf-8")
    return path
