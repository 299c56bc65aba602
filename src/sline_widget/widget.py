"""SlineWidget: the scene's current render in a notebook (anywidget). Traits and handlers only, no math."""

from __future__ import annotations

import asyncio
import base64
import io as _io
from pathlib import Path

import anywidget
import traitlets

from .render import render
from .scene import Scene

_STATIC = Path(__file__).parent / "static"


def encode_png(rgba, transparent: bool = False) -> bytes:
    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(rgba if transparent else rgba[..., :3]).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


class SlineWidget(anywidget.AnyWidget):
    """Shows a `Scene` and re-renders whenever the scene, its structures or its camera change.

    >>> w = SlineWidget(sw.examples.protease(), width=640, height=480); w
    """

    _esm = _STATIC / "widget.js"
    _css = _STATIC / "widget.css"

    width = traitlets.Int(640, help="Width of the view in CSS pixels.").tag(sync=True)
    """int: width of the view in pixels (default 640)."""
    height = traitlets.Int(480, help="Height of the view in CSS pixels.").tag(sync=True)
    """int: height of the view in pixels (default 480)."""
    structures = traitlets.List(help="Style of every structure, in scene order.").tag(sync=True)
    """list of dict: {name, gamma, color, line_color, opacity, visible, group, kind} per structure."""
    camera = traitlets.Dict(help="The orbit camera (Camera.state()).").tag(sync=True)
    """dict: target, azimuth, elevation, distance, fov, orthographic, up."""
    frame = traitlets.Bytes(b"", help="The last rendered frame, encoded.").tag(sync=True)
    """bytes: the last frame (PNG or JPEG), kept so a reload or a second view shows it at once."""
    frame_format = traitlets.Unicode("png", help="'png' or 'jpeg'.").tag(sync=True)
    """str: the encoding of `frame`."""
    frame_seq = traitlets.Int(0, help="Bumped with every new frame.").tag(sync=True)
    """int: identical bytes are not re-sent by traitlets, so each frame bumps this counter."""
    error = traitlets.Unicode("", help="A message shown over the view; empty when all is well.").tag(sync=True)
    """str: the last problem (bad input from the front end, a failed render)."""

    def __init__(self, scene: Scene | None = None, **kwargs):
        if scene is not None and not isinstance(scene, Scene):
            raise ValueError(f"SlineWidget needs a sline_widget.Scene, got {type(scene).__name__}")
        super().__init__(**kwargs)
        self._scene = scene if scene is not None else Scene()
        self._pending = False
        self._scene.observe(self._on_scene_change)
        self.observe(self._on_size, names=["width", "height"])
        self._refresh()

    @property
    def scene(self) -> Scene:
        return self._scene

    def _on_scene_change(self, scene, obj, what):
        # many changes in one cell (a group of 80 structures) give one frame, rendered when the cell yields
        if self._pending:
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            self._refresh()
            return
        self._pending = True
        loop.call_soon(self._refresh)

    @traitlets.validate("width", "height")
    def _valid_size(self, proposal):
        value = proposal["value"]
        if not 1 <= value <= 8192:
            raise traitlets.TraitError(f"{proposal['trait'].name} {value} is out of range 1–8192 pixels")
        return value

    def _on_size(self, change):
        self._refresh()

    def _refresh(self):
        self._pending = False
        self.structures = [s.style() for s in self._scene]
        self.camera = self._scene.camera.state()
        try:
            png = encode_png(render(self._scene, self.width, self.height))
        except Exception as e:  # keep the kernel and the view alive; say what went wrong in the view
            self.error = f"render failed: {type(e).__name__}: {e}"
            return
        with self.hold_sync():
            self.frame_format = "png"
            self.frame = png
            self.frame_seq += 1
            self.error = ""

    def save_png(self, path, width: int | None = None, height: int | None = None, scale: float = 1.0,
                 transparent: bool = False) -> Path:
        """Export what the view shows at any size (default: the view's size times `scale`)."""
        from .export import save_png

        w = width or round(self.width * scale)
        h = height or round(self.height * scale)
        return save_png(self._scene, path, w, h, transparent=transparent)

    def _repr_mimebundle_(self, **kwargs):
        # a static PNG beside the live view: nbconvert, GitHub and kernel-less viewers show the figure
        bundle = super()._repr_mimebundle_(**kwargs)
        data = bundle[0] if isinstance(bundle, tuple) else bundle
        if data is None:
            data = {}
        if self.frame:
            data["image/png"] = base64.b64encode(self.frame).decode("ascii")
        return bundle if bundle is not None else data
