"""Views that live on without a kernel: a ring of views rendered around the camera beforehand — every
`azimuths`-th of a turn at a few `elevations` about the current one — that a page with no kernel behind it
turns through under the pointer, showing the nearest (`SlineWidget.keep_offline` keeps one in the widget's
saved state; `save_html` writes a page of its own).

Frames are WebP (Pillow's libwebp, decoded by every current browser): on this renderer's pictures, lines on
white and Phong-shaded surfaces, lossy WebP is 1.7–2.5 times smaller than JPEG at the same PSNR (512²: the
protease at 36 dB in 14 KB against 29 KB, the HuBMAP liver's grey lines at 41 dB in 20 KB against 37 KB), and
its lines show no JPEG ringing; lossless WebP is larger on both (liver 1.63 MB for 72 views, protease 2.2). At
quality 75, 24 × 3 views of 512² take 1.0 MB (protease) and 1.56 MB (liver); base64 in a page or in the
notebook's JSON, a third more.
"""

from __future__ import annotations

import base64
import html
import io
import json
import numbers
import os
from pathlib import Path

from .progress import progress as progress_bar
from .rendering import render
from .scene import Scene
from .validation import MAX_STREAM_PIXELS, number, pixels

FORMAT = "webp"
QUALITY = 75
MAX_AZIMUTHS = 360
MAX_ELEVATIONS = 37  # 5° apart from pole to pole
# pixels of all the views of a ring: about 10 MB of WebP, more than a notebook or a page should carry
MAX_RING_PIXELS = 150_000_000
VIEWER = Path(__file__).parent / "static" / "offline.js"  # js/page.js, built as a classic script


def ring_angles(camera, azimuths: int, elevations: int, elevation_step: float) -> tuple[list[float], list[float]]:
    """The azimuths (a full turn from the camera's) and elevations (`elevation_step` apart, centred on the
    camera's and moved, whole, within ±90°) of a ring's views."""
    turn = [(camera.azimuth + 360.0 * i / azimuths) % 360.0 for i in range(azimuths)]
    levels = [camera.elevation + elevation_step * (k - (elevations - 1) / 2) for k in range(elevations)]
    shift = max(-90.0 - levels[0], 0.0) + min(90.0 - levels[-1], 0.0)
    return turn, [round(e + shift, 9) for e in levels]


def _whole(value, what: str, lo: int, hi: int, also: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= int(value) <= hi:
        raise ValueError(f"{what} must be a whole number in [{lo}, {hi}]{also}, got {value!r}")
    return int(value)


def check_ring(azimuths, elevations, elevation_step, width, height, quality) -> tuple[int, int, float, int, int, int]:
    """The arguments of a ring, each checked (a ValueError names the one at fault) and returned as numbers."""
    azimuths = _whole(azimuths, "azimuths (views round the turn)", 1, MAX_AZIMUTHS, " (0 or False drops the views)")
    elevations = _whole(elevations, "elevations (rows of views)", 1, MAX_ELEVATIONS)
    step = number(elevation_step, "elevation_step", 0, 180)
    if step <= 0 or (elevations - 1) * step > 180:
        raise ValueError(
            f"{elevations} elevations {step:g}° apart do not fit between −90° and 90°: elevation_step must be above "
            f"0 and at most {180 / max(elevations - 1, 1):g}°"
        )
    w, h = pixels(width, "width"), pixels(height, "height")
    if w * h > MAX_STREAM_PIXELS:
        raise ValueError(f"offline views of {w}×{h} are larger than the view's frames ({MAX_STREAM_PIXELS} pixels)")
    if azimuths * elevations * w * h > MAX_RING_PIXELS:
        raise ValueError(
            f"{azimuths}×{elevations} offline views of {w}×{h} are {azimuths * elevations * w * h / 1e6:.0f} M pixels, "
            f"past the limit of {MAX_RING_PIXELS / 1e6:.0f} M (about 10 MB in the notebook): fewer or smaller views"
        )
    quality = _whole(quality, "quality", 1, 100, f" (WebP's, {QUALITY} by default)")
    return azimuths, elevations, step, w, h, quality


def render_ring(
    scene: Scene,
    width: int = 512,
    height: int = 512,
    azimuths: int = 24,
    elevations: int = 3,
    elevation_step: float = 20.0,
    quality: int = QUALITY,
    progress: bool = True,
) -> dict:
    """Render the ring of views around `scene`'s camera, by `render` (the view's renderer), from a copy of the
    scene, which is left as it is.

    Returns {format, width, height, azimuths, elevations, camera, frames}: the views' angles in degrees, the
    camera they turn about (`Camera.state()`), and the encoded frames, row by row of elevation, each row a
    turn of azimuths.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"offline views need a sline_widget.Scene, got {type(scene).__name__}")
    azimuths, elevations, elevation_step, width, height, quality = check_ring(
        azimuths, elevations, elevation_step, width, height, quality
    )
    copy = scene.copy()
    turn, levels = ring_angles(copy.camera, azimuths, elevations, elevation_step)
    views = [(a, e) for e in levels for a in turn]
    frames = []
    for azimuth, elevation in progress_bar(views, desc="offline views", total=len(views), show=progress):
        copy.camera.set(azimuth=azimuth, elevation=elevation)
        frames.append(encode_webp(render(copy, width, height), quality))
    return {
        "format": FORMAT,
        "width": width,
        "height": height,
        "azimuths": turn,
        "elevations": levels,
        "camera": scene.camera.state(),
        "frames": frames,
    }


def encode_webp(rgba, quality: int = QUALITY) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgba[..., :3]).save(buf, format="WEBP", quality=quality, method=4)
    return buf.getvalue()


def check_ring_state(ring) -> dict:
    """A ring as the widget's `offline` trait holds it (empty: none), checked: a front end may set any synced
    trait, and the notebook's HTML is made from this one."""
    if ring == {}:
        return ring
    fields = ("format", "width", "height", "azimuths", "elevations", "camera", "frames")
    if not isinstance(ring, dict) or set(ring) != set(fields):
        raise ValueError(f"offline views must be {{}} or a dict of {', '.join(fields)}, as keep_offline makes them")
    turn, levels, frames = ring["azimuths"], ring["elevations"], ring["frames"]
    if ring["format"] != FORMAT or not all(isinstance(ring[k], int) and ring[k] > 0 for k in ("width", "height")):
        raise ValueError(f"offline views are {FORMAT} frames of a positive width and height")
    if not (isinstance(turn, list) and isinstance(levels, list) and isinstance(frames, list)):
        raise ValueError("offline views' azimuths, elevations and frames must be lists")
    for what, angles in (("azimuth", turn), ("elevation", levels)):
        for a in angles:
            number(a, f"an offline view's {what}", -360, 360)
    if not turn or not levels or len(frames) != len(turn) * len(levels):
        raise ValueError(
            f"offline views need a frame for each of {len(turn)} azimuths × {len(levels)} elevations, got {len(frames)}"
        )
    if not all(isinstance(f, (bytes, memoryview)) for f in frames):
        raise ValueError("offline views' frames must be bytes")
    return ring


def nearest_view(ring: dict, azimuth: float, elevation: float) -> int:
    """The index in `ring["frames"]` of the view nearest to `azimuth`, `elevation` (as js/offline.js finds it)."""
    a = min(range(len(ring["azimuths"])), key=lambda i: abs((azimuth - ring["azimuths"][i] + 180) % 360 - 180))
    e = min(range(len(ring["elevations"])), key=lambda i: abs(elevation - ring["elevations"][i]))
    return e * len(ring["azimuths"]) + a


def ring_bytes(ring: dict) -> int:
    """The encoded size of a ring's frames."""
    return sum(len(f) for f in ring.get("frames", ()))


def _json(value) -> str:
    # inside <script>: no "</script>" or "<!--" can close it early
    return json.dumps(value, separators=(",", ":")).replace("<", "\\u003c")


def viewer_script() -> str:
    if not VIEWER.exists():
        raise RuntimeError(
            f"sline-widget's offline viewer {VIEWER} is missing: a git checkout builds it with `npm run build`"
        )
    return VIEWER.read_text(encoding="utf-8")


def ring_html(ring: dict, alt: str = "sline-widget view", viewer: str | None = None) -> str:
    """An HTML fragment that turns through `ring` under drags with no kernel and no network: the first view as
    an image (all a page that strips scripts shows), the frames as base64 and the viewer inline."""
    data = {k: v for k, v in ring.items() if k != "frames"}
    data["frames"] = [base64.b64encode(bytes(f)).decode("ascii") for f in ring["frames"]]
    camera = ring["camera"]
    first = data["frames"][nearest_view(ring, camera["azimuth"], camera["elevation"])]
    first = f"data:image/{ring['format']};base64,{first}"
    # the viewer is a classic script: it finds its ring through document.currentScript, which module scripts lack
    return (
        f'<div class="sline-offline-page" style="position:relative;display:inline-block;max-width:100%;'
        f'touch-action:none;user-select:none;cursor:grab">'
        f'<img src="{first}" width="{ring["width"]}" height="{ring["height"]}" alt="{html.escape(alt)}" '
        f'draggable="false" style="display:block;max-width:100%;height:auto">'
        f'<script type="application/json" class="sline-ring">{_json(data)}</script>'
        f"<script>{viewer or viewer_script()}</script></div>"
    )


def html_path(path) -> Path:
    path = Path(path).expanduser()
    if path.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"{path}: save_html writes an HTML page; give a path ending in .html")
    if not path.parent.is_dir():
        raise ValueError(f"{path}: the folder {path.parent} does not exist")
    return path


def save_html(
    scene,
    path,
    width: int = 512,
    height: int = 512,
    azimuths: int = 24,
    elevations: int = 3,
    elevation_step: float = 20.0,
    quality: int = QUALITY,
    title: str | None = None,
    progress: bool = True,
) -> Path:
    """Write one HTML page that turns `scene` (a Scene or a SlineWidget's) under drags, opened from disk with no
    kernel and no network: a ring of width × height views rendered around the current camera — `azimuths`
    round the turn at `elevations` rows `elevation_step` degrees apart about the current elevation — as WebP
    (`quality`), and the small viewer that shows the nearest, all inline. 24 × 3 views of 512² take 1–2 MB.

    A horizontal drag turns the azimuth, a vertical one the elevation, as far as in the live view. The page
    carries the scene's JSON (files by their path from the page), as PNG figures do. The file appears only once
    all of it is written. Returns the path written.
    """
    from .widget import SlineWidget

    if isinstance(scene, SlineWidget):
        scene = scene.scene
    if not isinstance(scene, Scene):
        raise ValueError(f"save_html needs a sline_widget.Scene or SlineWidget, got {type(scene).__name__}")
    path = html_path(path)
    check_ring(azimuths, elevations, elevation_step, width, height, quality)
    if title is not None and not isinstance(title, str):
        raise ValueError(f"title must be a string, got {title!r}")
    title = title if title is not None else path.stem
    viewer = viewer_script()  # before rendering: a missing viewer says so at once
    ring = render_ring(scene, width, height, azimuths, elevations, elevation_step, quality, progress)
    body = ring_html(ring, alt=title, viewer=viewer)
    scene_json = scene.to_json(indent=None, relative_to=path.parent).replace("<", "\\u003c")
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<meta name="generator" content="sline-widget">\n'
        f"<title>{html.escape(title)}</title>\n</head>\n"
        '<body style="margin:16px;font:13px system-ui,sans-serif;color:#222">\n'
        f"{body}\n"
        f'<script type="application/json" class="sline-scene">{scene_json}</script>\n'
        "</body>\n</html>\n"
    )
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        partial.write_text(page, encoding="utf-8")
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path
