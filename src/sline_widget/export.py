"""Image files and bytes: PNG (any size, with the scene as metadata) and JPEG through Pillow, the well-kept
imaging library (zlib PNG with text chunks, libjpeg)."""

from __future__ import annotations

import io
from pathlib import Path

from .rendering import render
from .scene import Scene


def encode_png(
    rgba, transparent: bool = False, level: int = 1, scene: Scene | None = None, dpi: float | None = None, folder=None
) -> bytes:
    """PNG bytes of an (h, w, 4) uint8 image; `level` the zlib effort (1 for streaming, 6 for files); with
    `scene`, the software and the scene's JSON as text chunks, so a figure says how it was made; with `dpi`,
    the print resolution (PNG's pHYs chunk), so a layout program places it at its intended size. The scene's
    files are named by their path from `folder` (the PNG's own), or without one by their names only: a figure
    that is shared should not tell where on the author's disk its data lie."""
    from PIL import Image, PngImagePlugin

    meta = None
    if scene is not None:
        meta = PngImagePlugin.PngInfo()
        meta.add_text("Software", "sline-widget")
        meta.add_text("sline-widget-scene", scene.to_json(indent=None, relative_to=folder, names_only=folder is None))
    buf = io.BytesIO()
    extra = {} if dpi is None else {"dpi": (dpi, dpi)}
    Image.fromarray(rgba if transparent else rgba[..., :3]).save(
        buf, format="PNG", pnginfo=meta, compress_level=level, **extra
    )
    return buf.getvalue()


def encode_jpeg(rgba, quality: int = 80) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgba[..., :3]).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def png_path(path) -> Path:
    """`path` as a PNG file that can be written: ending in .png, in a folder that exists."""
    path = Path(path).expanduser()
    if path.suffix.lower() != ".png":
        raise ValueError(f"{path}: sline-widget writes PNG files; give a path ending in .png")
    if not path.parent.is_dir():
        raise ValueError(f"{path}: the folder {path.parent} does not exist")
    return path


def save_png(
    scene: Scene, path, width: int = 1600, height: int = 1200, transparent: bool = False, dpi: float | None = None
) -> Path:
    """Render `scene` at width × height (tiled past the GL limit, so up to 32768²) and write a PNG.

    transparent : an alpha channel with the background left clear, for figures laid over other material.
    dpi : the print resolution to record (e.g. 300: a 2400-pixel-wide figure is then 8 inches wide).
    Returns the path written.
    """
    if dpi is not None and not (isinstance(dpi, (int, float)) and not isinstance(dpi, bool) and 0 < dpi <= 10000):
        raise ValueError(f"dpi must be a number in (0, 10000], got {dpi!r}")
    path = png_path(path)
    img = render(scene, width, height, transparent=transparent)
    path.write_bytes(encode_png(img, transparent, level=6, scene=scene, dpi=dpi, folder=path.parent))
    return path
