"""Leader-line labels (`Scene.label`): where each goes in a frame, and how it is drawn into a PNG and an SVG.

Per frame, from its structure-id image (`picking.PickImage`, what a click at each pixel picks):

1. *anchors*: a labelled structure's anchor is the point of its visible region farthest from the region's edge
   (its pole of inaccessibility: one distance transform of the id image's edges for all labels). A structure
   whose region nowhere reaches `min_depth` pixels from its edge — hidden, or showing only a sliver — gets no
   label in this view.
2. *columns*: the texts stand in a column left and one right of the scene's box on screen, each label on the
   side of its anchor; a column that would run past the frame's height gives the labels nearest the middle to
   the other. In a column the texts are ordered as their anchors are from top to bottom (so their leaders do not
   cross) and stacked as near to their anchors' heights as they can be without touching: the least-squares
   placement of ordered intervals, pooling neighbours that would overlap (as isotonic regression does) and
   keeping them inside the frame. A column's texts align at its edge toward the scene, or, where the scene's
   box leaves too little room beside it, at the frame's edge, over the scene.
3. *check*: a text that would still overlap another or cross the frame's edge (a frame too small for them) is
   dropped, so what is drawn never overlaps.

The text is Pillow's FreeType rendering of Aileron Regular (the font `ImageFont.load_default(size=)` embeds:
CC0, by Sora Sagano; it covers ASCII and a few signs), or DejaVu Sans from the system or matplotlib for text it
cannot set. In SVG the texts are <text> elements naming Aileron first, with sans-serif fallbacks.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from .picking import PickImage, pick_image
from .scene import LABEL_REFERENCE_HEIGHT, Label, Scene, to_hex

MIN_TEXT_PX = 7.0  # a label's text is never smaller than this, however small the frame
MAX_PICK_PIXELS = 2048 * 2048  # a larger frame's labels are placed from an id image scaled down to this many pixels
# the font an SVG's texts name: DejaVu Sans where this machine has it (the labels are then measured in it, and
# cairo's PDF, which reads no textLength, sets them in it at those widths), else Aileron; sans-serif after it
SVG_FONTS = {"DejaVu Sans": "'DejaVu Sans', Verdana, sans-serif", "Aileron": "Aileron, Helvetica, Arial, sans-serif"}
_DEJAVU = (
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
)


@dataclass(frozen=True)
class PlacedLabel:
    """A label as one frame draws it, in that frame's pixels (x right, y down from the top-left corner): its
    structure and text, colour and text height, the anchor on the structure, the text's box (x0, y0, x1, y1),
    where the text starts on its baseline, and the leader line's points from the text to the anchor."""

    name: str
    text: str
    color: tuple[float, float, float]
    size: float
    anchor: tuple[float, float]
    box: tuple[float, float, float, float]
    baseline: tuple[float, float]
    leader: tuple[tuple[float, float], ...]


@dataclass
class _Item:
    """A label being placed: its text's size in pixels, anchor, visible depth, box width and height, ascent."""

    label: Label
    size: float
    anchor: tuple[float, float]
    depth: float
    w: float
    h: float
    ascent: float


# -- the font ----------------------------------------------------------------------------------------------------
@functools.cache
def _fallback_path() -> str | None:
    for path in _DEJAVU:
        if Path(path).is_file():
            return path
    try:
        import matplotlib

        bundled = Path(matplotlib.__file__).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        return str(bundled) if bundled.is_file() else None
    except ImportError:
        return None


@functools.cache
def _aileron_has(char: str) -> bool:
    from PIL import ImageFont

    font = ImageFont.load_default(size=20)
    return bytes(font.getmask(char)) != bytes(font.getmask("\uffff")) or char == " "


@functools.lru_cache(maxsize=64)
def font(size: float, fallback: bool = False):
    """The label font at `size` pixels: Aileron (Pillow's own), or with `fallback` DejaVu Sans where found."""
    from PIL import ImageFont

    path = _fallback_path() if fallback else None
    return ImageFont.truetype(path, size) if path else ImageFont.load_default(size=size)


def font_for(text: str, size: float, svg: bool = False):
    """The font a label's text is set in: Aileron where it has every character, else DejaVu Sans; in an SVG
    DejaVu Sans where found (`SVG_FONTS`)."""
    return font(size, svg or not all(_aileron_has(c) for c in text))


def svg_font() -> str:
    return SVG_FONTS["DejaVu Sans" if _fallback_path() else "Aileron"]


# -- where the labels go -----------------------------------------------------------------------------------------
def anchors(pick: PickImage, names) -> dict[str, tuple[float, float, float]]:
    """{name: (x, y, depth)} in the id image's pixels: the point of each named structure's visible region
    farthest from the region's edge (or the frame's), and that distance; structures not shown are left out."""
    from scipy import ndimage

    ids = pick.ids
    index = {n: i for i, n in enumerate(pick.names)}
    boxes = ndimage.find_objects(ids + 1)  # per structure index + 1, its box in the image (None where not shown)
    wanted = [n for n in names if n in index and index[n] < len(boxes) and boxes[index[n]] is not None]
    if not wanted:
        return {}
    padded = np.pad(ids, 1, constant_values=-2)
    core = padded[1:-1, 1:-1]
    edge = (
        (core != padded[:-2, 1:-1])
        | (core != padded[2:, 1:-1])
        | (core != padded[1:-1, :-2])
        | (core != padded[1:-1, 2:])
    )
    distance = ndimage.distance_transform_edt(~edge)
    out = {}
    for n in wanted:
        rows, cols = boxes[index[n]]
        inside = np.where(ids[rows, cols] == index[n], distance[rows, cols], -1.0)
        r, c = np.unravel_index(int(np.argmax(inside)), inside.shape)
        out[n] = (float(cols.start + c) + 0.5, float(rows.start + r) + 0.5, float(inside[r, c]))
    return out


def _stack(desired: list[float], heights: list[float], gap: float, lo: float, hi: float) -> list[float]:
    """Tops of intervals of `heights`, in order, at least `gap` apart, within [lo, hi], as near to the `desired`
    tops as can be (least squares: neighbours that would overlap are pooled into one block, placed at the mean
    of their wishes)."""
    blocks: list[list] = []  # [first index, last index + 1, top]
    offsets = np.concatenate([[0.0], np.cumsum(np.asarray(heights) + gap)])

    def height(a, b):
        return offsets[b] - offsets[a] - gap

    def top_of(a, b):
        wish = float(np.mean([desired[i] - (offsets[i] - offsets[a]) for i in range(a, b)]))
        return min(max(wish, lo), max(hi - height(a, b), lo))

    for i in range(len(desired)):
        blocks.append([i, i + 1, top_of(i, i + 1)])
        while len(blocks) > 1:
            (a0, b0, t0), (_, b1, t1) = blocks[-2], blocks[-1]
            if t0 + height(a0, b0) + gap <= t1 + 1e-9:
                break
            blocks[-2:] = [[a0, b1, top_of(a0, b1)]]
    tops = [0.0] * len(desired)
    for a, b, t in blocks:
        for i in range(a, b):
            tops[i] = t + offsets[i] - offsets[a]
    return tops


def layout(
    scene: Scene,
    pick: PickImage,
    width: int,
    height: int,
    labels: list[Label] | None = None,
    min_depth: float | None = None,
    svg: bool = False,
) -> list[PlacedLabel]:
    """The labels of a width × height frame whose structure-id image is `pick` (of that size, or scaled), as
    they are drawn: `labels` (the scene's by default), those whose anchor is hidden left out (see the module's
    notes). min_depth : how far, in the frame's pixels, a structure's visible region must reach from its edge
    for it to be labelled (by default 0.4 % of the frame's height, at least 2). svg : measure the texts in the
    SVG's font (`svg_font`)."""
    labels = list(scene.labels.values()) if labels is None else list(labels)
    if not labels:
        return []
    pw, ph = pick.size
    sx, sy = width / pw, height / ph
    min_depth = max(2.0, 0.004 * height) if min_depth is None else float(min_depth)
    found = anchors(pick, [label.name for label in labels])
    scale = height / LABEL_REFERENCE_HEIGHT
    margin = max(3.0, 0.006 * height)
    items: list[_Item] = []
    for label in labels:
        if label.name not in found:
            continue
        x, y, depth = found[label.name]
        if depth * min(sx, sy) < min_depth:
            continue
        size = max(label.size * scale, MIN_TEXT_PX)
        f = font_for(label.text, size, svg)
        ascent, descent = f.getmetrics()
        items.append(
            _Item(label, size, (x * sx, y * sy), depth, float(f.getlength(label.text)), float(ascent + descent), ascent)
        )
    if not items:
        return []
    shown = pick.ids >= 0
    rows, cols = np.nonzero(shown.any(axis=1))[0], np.nonzero(shown.any(axis=0))[0]
    box = (cols[0] * sx, rows[0] * sy, (cols[-1] + 1) * sx, (rows[-1] + 1) * sy)
    middle = (box[0] + box[2]) / 2
    gap = 0.3 * max(i.size for i in items)
    room = height - 2 * margin

    sides: dict[str, list[_Item]] = {"left": [], "right": []}
    for item in items:
        sides["left" if item.anchor[0] < middle else "right"].append(item)

    def fill(side):
        return sum(i.h + gap for i in sides[side]) - gap

    # a column past the frame's height gives the labels nearest the middle to the other while that one has room
    for full, other in (("left", "right"), ("right", "left")):
        while fill(full) > room and sides[full]:
            nearest = min(sides[full], key=lambda i: abs(i.anchor[0] - middle))
            if fill(other) + nearest.h + gap > room:
                break
            sides[full].remove(nearest)
            sides[other].append(nearest)
    for side in sides:  # still too many for the frame: the least visible go
        while fill(side) > room and sides[side]:
            sides[side].remove(min(sides[side], key=lambda i: i.depth))

    placed = []
    for side, column in sides.items():
        if not column:
            continue
        column.sort(key=lambda i: (i.anchor[1], i.anchor[0] if side == "left" else -i.anchor[0]))
        widest = max(i.w for i in column)
        pad = 1.2 * max(i.size for i in column)  # room for the leader's stub between the texts and the scene
        # beside the scene, aligned at the column's edge toward it; where there is no room for that, at the
        # frame's edge (over the scene, but as little as each text's width allows)
        if side == "left":
            beside = box[0] - pad - widest >= margin
            edge = box[0] - pad if beside else margin
        else:
            beside = box[2] + pad + widest <= width - margin
            edge = box[2] + pad if beside else width - margin
        tops = _stack([i.anchor[1] - i.h / 2 for i in column], [i.h for i in column], gap, margin, height - margin)
        for item, top in zip(column, tops):
            if side == "left":
                x0 = edge - item.w if beside else edge
            else:
                x0 = edge if beside else edge - item.w
            box_i = (x0, top, x0 + item.w, top + item.h)
            placed.append(_placed(item, box_i, side))
    return _without_overlaps(placed, width, height)


def _placed(item: _Item, box: tuple, side: str) -> PlacedLabel:
    label, size = item.label, item.size
    x0, y0, x1, y1 = box
    yc = (y0 + y1) / 2
    ax, ay = item.anchor
    # the leader leaves the text on the side facing its anchor, with a short level stub, then runs straight to it
    toward_right = ax >= (x0 + x1) / 2 if side == "left" else ax > x1
    start = x1 + 0.25 * size if toward_right else x0 - 0.25 * size
    stub = start + (0.5 * size if toward_right else -0.5 * size)
    if (ax - stub) * (stub - start) < 0:  # an anchor nearer than the stub's end: straight to it
        stub = start
    leader = ((float(start), float(yc)), (float(stub), float(yc)), (float(ax), float(ay)))
    box = (float(x0), float(y0), float(x1), float(y1))
    return PlacedLabel(
        label.name, label.text, label.color, size, leader[-1], box, (box[0], box[1] + item.ascent), leader
    )


def _without_overlaps(placed: list[PlacedLabel], width: int, height: int) -> list[PlacedLabel]:
    kept: list[PlacedLabel] = []
    for p in placed:
        x0, y0, x1, y1 = p.box
        if x0 < 0 or y0 < 0 or x1 > width or y1 > height:
            continue
        if any(x0 < q.box[2] and q.box[0] < x1 and y0 < q.box[3] and q.box[1] < y1 for q in kept):
            continue
        kept.append(p)
    return kept


def pick_for_labels(scene: Scene, width: int, height: int) -> PickImage:
    """The id image labels are placed from: the frame's, scaled down past `MAX_PICK_PIXELS`."""
    s = min(1.0, math.sqrt(MAX_PICK_PIXELS / (width * height)))
    return pick_image(scene, max(1, round(width * s)), max(1, round(height * s)))


def scene_layout(
    scene: Scene, width: int, height: int, labels: list[Label] | None = None, svg: bool = False
) -> list[PlacedLabel]:
    """The placed labels of the frame `sw.render(scene, width, height)` draws (none when it has no labels);
    with `svg`, measured in the SVG's font."""
    labels = list(scene.labels.values()) if labels is None else labels
    if not labels:
        return []
    return layout(scene, pick_for_labels(scene, width, height), width, height, labels, svg=svg)


# -- drawing -----------------------------------------------------------------------------------------------------
def draw(image: np.ndarray, placed: list[PlacedLabel], halo=(1.0, 1.0, 1.0)) -> np.ndarray:
    """`image` ((h, w, 4) uint8 RGBA, straight alpha) with the labels drawn over it: leader lines, anchor dots
    and texts, each outlined in `halo` (the background colour) so that it reads over lines and fills. Drawn at
    twice the size and reduced, for smooth leader lines (up to `MAX_PICK_PIXELS`)."""
    if not placed:
        return image
    from PIL import Image, ImageDraw

    h, w = image.shape[:2]
    k = 2 if w * h <= MAX_PICK_PIXELS else 1
    layer = Image.new("RGBA", (w * k, h * k), (0, 0, 0, 0))
    pen = ImageDraw.Draw(layer)
    halo_rgba = (*(round(c * 255) for c in halo), 255)
    # the leaders first, then the anchors' dots, then the texts: no line crosses a text
    for p in placed:
        ink = (*(round(c * 255) for c in p.color), 255)
        line = max(1.0, p.size / 12) * k
        points = [(x * k, y * k) for x, y in p.leader]
        pen.line(points, fill=halo_rgba, width=round(line + 2 * k), joint="curve")
        pen.line(points, fill=ink, width=round(line), joint="curve")
    for p in placed:
        ink = (*(round(c * 255) for c in p.color), 255)
        ax, ay = p.anchor[0] * k, p.anchor[1] * k
        r = max(1.5, 0.16 * p.size) * k
        pen.ellipse((ax - r - k, ay - r - k, ax + r + k, ay + r + k), fill=halo_rgba)
        pen.ellipse((ax - r, ay - r, ax + r, ay + r), fill=ink)
    for p in placed:
        pen.text(
            (p.baseline[0] * k, p.baseline[1] * k),
            p.text,
            font=font_for(p.text, p.size * k),
            fill=(*(round(c * 255) for c in p.color), 255),
            anchor="ls",
            stroke_width=max(1, round(0.14 * p.size * k)),
            stroke_fill=halo_rgba,
        )
    if k > 1:
        layer = layer.reduce(k)
    mode = "RGBA" if image.shape[2] == 4 else "RGB"
    base = Image.fromarray(image if mode == "RGBA" else np.dstack([image, np.full((h, w), 255, np.uint8)]), "RGBA")
    out = np.asarray(Image.alpha_composite(base, layer))
    return out if mode == "RGBA" else out[..., :3].copy()


def annotate(scene: Scene, image: np.ndarray, pick: PickImage | None = None, labels: list[Label] | None = None):
    """`image`, a frame of `scene`, with its labels drawn (`labels`, the scene's by default), placed from `pick`
    (the frame's id image; drawn now if not given)."""
    labels = list(scene.labels.values()) if labels is None else labels
    if not labels:
        return image
    h, w = image.shape[:2]
    pick = pick if pick is not None else pick_for_labels(scene, w, h)
    return draw(image, layout(scene, pick, w, h, labels), scene.background)


def svg_group(placed: list[PlacedLabel], pt: float, halo=(1.0, 1.0, 1.0)) -> list[str]:
    """The SVG of the labels (an Inkscape layer "labels", a group per label naming its structure): the leader
    as a <polyline>, the anchor as a <circle>, the text as <text>, in points (`pt` points a pixel)."""
    if not placed:
        return []
    out = [f'<g id="labels" inkscape:groupmode="layer" inkscape:label="labels" font-family={quoteattr(svg_font())}>']
    white = to_hex(halo)
    for p in placed:
        ink = to_hex(p.color)
        line = max(1.0, p.size / 12) * pt
        xy = " ".join(f"{x * pt:.2f},{y * pt:.2f}" for x, y in p.leader)
        ax, ay = p.anchor
        x, y = p.baseline[0] * pt, p.baseline[1] * pt
        # the width it was placed with, whatever font the viewer has (Aileron's widths, not a fallback's)
        fit = f' textLength="{(p.box[2] - p.box[0]) * pt:.2f}" lengthAdjust="spacingAndGlyphs"'
        out += [
            f'<g class="label" inkscape:label={quoteattr(p.text)} data-structure={quoteattr(p.name)}>',
            f'<polyline points="{xy}" fill="none" stroke="{white}" stroke-width="{line + 2 * pt:.3f}" '
            'stroke-linecap="round" stroke-linejoin="round"/>',
            f'<polyline points="{xy}" fill="none" stroke="{ink}" stroke-width="{line:.3f}" stroke-linecap="round" '
            'stroke-linejoin="round"/>',
            f'<circle cx="{ax * pt:.2f}" cy="{ay * pt:.2f}" r="{max(1.5, 0.16 * p.size) * pt:.2f}" fill="{ink}" '
            f'stroke="{white}" stroke-width="{pt:.3f}"/>',
            # the halo as a text of its own beneath (paint-order is not read everywhere: cairosvg, older viewers)
            f'<text x="{x:.2f}" y="{y:.2f}" font-size="{p.size * pt:.2f}" fill="{white}" stroke="{white}" '
            f'stroke-width="{2 * max(1, round(0.14 * p.size)) * pt:.3f}" stroke-linejoin="round"'
            f'{fit} aria-hidden="true">{escape(p.text)}</text>',
            f'<text x="{x:.2f}" y="{y:.2f}" font-size="{p.size * pt:.2f}" fill="{ink}"{fit}>{escape(p.text)}</text>',
            "</g>",
        ]
    out.append("</g>")
    return out
