"""Image files: PNG of any size through Pillow (the well-kept imaging library; zlib PNG with metadata)."""

from __future__ import annotations

from pathlib import Path

from .render import render
from .scene import Scene


def save_png(scene: Scene, path, width: int = 1600, height: int = 1200, transparent: bool = False) -> Path:
    """Render `scene` at width × height (tiled past the GL limit, so up to 32768²) and write a PNG.

    transparent : an alpha channel with the background left clear, for figures laid over other material.
    Returns the path written.
    """
    from PIL import Image, PngImagePlugin

    path = Path(path).expanduser()
    if path.suffix.lower() != ".png":
        raise ValueError(f"{path}: save_png writes PNG files; give a path ending in .png")
    if not path.parent.exists():
        raise ValueError(f"{path}: the folder {path.parent} does not exist")
    img = render(scene, width, height, transparent=transparent)
    meta = PngImagePlugin.PngInfo()
    meta.add_text("Software", "sline-widget")
    meta.add_text("sline-widget-scene", scene.to_json(indent=None))
    mode = "RGBA" if transparent else "RGB"
    Image.fromarray(img if transparent else img[..., :3], mode).save(path, pnginfo=meta, compress_level=6)
    return path
