"""Frames of a scene: per-structure GPU buffers uploaded once, drawn into a multisampled framebuffer.

Γ = 5 for now: every structure is Phong shaded; the line and hatching passes of the later stages
(DESIGN.md, Rendering) plug in here. Output is RGBA with row 0 at the top. Sizes beyond the GL limit are
rendered in tiles, each with the matching off-centre slice of the frustum, so any size comes out seamless.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

from ..scene import Scene, bounding_sphere
from .context import get_context, gl_info
from .programs import program

MAX_SIZE = 32768
_GPU_CACHE_BYTES = 1 << 30


class Renderer:
    """Owns the GL objects of one context; `frame` is safe to call from any thread (one at a time)."""

    def __init__(self, ctx=None, tile: int = 4096):
        self.ctx = ctx or get_context()
        info = gl_info()
        self.tile = int(min(tile, info["max_renderbuffer_size"], *info["max_viewport_dims"]))
        self.max_samples = int(info["max_samples"])
        self.phong = program(self.ctx, "phong")
        self._buffers: OrderedDict[str, tuple] = OrderedDict()
        self._buffer_bytes = 0
        self._targets: OrderedDict[tuple, tuple] = OrderedDict()
        self._lock = threading.Lock()

    # -- GPU resources -------------------------------------------------------------------------------
    def _mesh_buffers(self, mesh):
        key = mesh.digest
        if key in self._buffers:
            self._buffers.move_to_end(key)
            return self._buffers[key]
        data = np.hstack([mesh.vertices, mesh.vertex_normals]).astype("f4")
        vbo = self.ctx.buffer(data.tobytes())
        ibo = self.ctx.buffer(mesh.faces.astype("i4").tobytes())
        vao = self.ctx.vertex_array(self.phong, [(vbo, "3f 3f", "in_position", "in_normal")], ibo)
        entry = (vao, vbo, ibo, mesh.is_closed)
        self._buffers[key] = entry
        self._buffer_bytes += vbo.size + ibo.size
        while self._buffer_bytes > _GPU_CACHE_BYTES and len(self._buffers) > 1:
            _, (old_vao, old_vbo, old_ibo, _) = self._buffers.popitem(last=False)
            self._buffer_bytes -= old_vbo.size + old_ibo.size
            for obj in (old_vao, old_vbo, old_ibo):
                obj.release()
        return entry

    def _target(self, width: int, height: int, samples: int):
        key = (width, height, samples)
        if key in self._targets:
            self._targets.move_to_end(key)
            return self._targets[key]
        ctx = self.ctx
        draw = ctx.framebuffer(ctx.renderbuffer((width, height), 4, samples=samples),
                               ctx.depth_renderbuffer((width, height), samples=samples))
        resolve = (ctx.framebuffer(ctx.renderbuffer((width, height), 4)) if samples > 1 else draw)
        self._targets[key] = (draw, resolve)
        while len(self._targets) > 2:  # release attachments of sizes no longer used (a resizing widget)
            _, fbos = self._targets.popitem(last=False)
            for fbo in set(fbos):
                for a in (*fbo.color_attachments, fbo.depth_attachment):
                    if a is not None:
                        a.release()
                fbo.release()
        return draw, resolve

    # -- frames --------------------------------------------------------------------------------------
    def frame(self, scene: Scene, width: int, height: int, transparent: bool = False,
              samples: int = 4) -> np.ndarray:
        """(height, width, 4) uint8 RGBA, row 0 at the top; alpha 0 where nothing is drawn if `transparent`."""
        width, height = _size(width, "width"), _size(height, "height")
        samples = max(1, min(int(samples), self.max_samples))
        with self._lock:
            out = np.empty((height, width, 4), np.uint8)
            tw, th = min(width, self.tile), min(height, self.tile)
            for y in range(0, height, th):
                for x in range(0, width, tw):
                    w, h = min(tw, width - x), min(th, height - y)
                    window = (-1 + 2 * x / width, -1 + 2 * (x + w) / width,
                              1 - 2 * (y + h) / height, 1 - 2 * y / height)
                    out[y:y + h, x:x + w] = self._draw(scene, width / height, w, h, window, transparent, samples)
            if transparent:
                _unpremultiply(out)
            return out

    def _draw(self, scene, aspect, w, h, window, transparent, samples):
        ctx, camera, prog = self.ctx, scene.camera, self.phong
        draw, resolve = self._target(w, h, samples)
        draw.use()
        bg = scene.background
        draw.clear(*((0.0, 0.0, 0.0, 0.0) if transparent else (*bg, 1.0)), depth=1.0)

        visible = [s for s in scene if s.visible and s.opacity > 0]
        eye = camera.eye
        centre, radius = bounding_sphere(scene)
        d = float(np.linalg.norm(eye - centre))
        near = max(d - radius * 1.01, (d + radius) * 1e-4)
        far = d + radius * 1.01
        view = camera.view_matrix()
        prog["view"].write(view.T.astype("f4").tobytes())
        prog["projection"].write(camera.projection_matrix(aspect, near, far, window).T.astype("f4").tobytes())
        prog["orthographic"].value = camera.orthographic
        light = scene.light
        prog["light"].value = (light.ambient, light.diffuse, light.specular, light.shininess)

        def distance(s):
            c, _ = bounding_sphere(s)
            return float(np.linalg.norm(eye - c))

        opaque = sorted((s for s in visible if s.opacity >= 1.0), key=distance)
        translucent = sorted((s for s in visible if s.opacity < 1.0), key=distance, reverse=True)
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<="
        # premultiplied colour; alpha accumulates as coverage so a transparent background composites right
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        for s in opaque + translucent:
            vao, _, _, closed = self._mesh_buffers(s.mesh)
            if closed:
                ctx.enable(ctx.CULL_FACE)
            else:
                ctx.disable(ctx.CULL_FACE)
            prog["color"].value = s.color
            if s.opacity < 1.0:
                # depth pre-pass: a translucent shell shows its nearest layer once, not a muddle of all its
                # layers. It draws with opacity 0 (adds nothing under premultiplied blending) rather than with
                # a colour mask, so both passes run the same shader and give bit-identical depths.
                prog["opacity"].value = 0.0
                vao.render()
            prog["opacity"].value = s.opacity
            vao.render()
        ctx.disable(ctx.CULL_FACE)
        if resolve is not draw:
            ctx.copy_framebuffer(resolve, draw)
        img = np.frombuffer(resolve.read(components=4, alignment=1), np.uint8).reshape(h, w, 4)
        return img[::-1]


def _size(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_SIZE:
        raise ValueError(f"{what} must be a whole number of pixels in [1, {MAX_SIZE}], got {value!r}")
    return int(value)


def _unpremultiply(img: np.ndarray) -> None:
    a = img[..., 3:4].astype(np.float32)
    rgb = img[..., :3].astype(np.float32)
    np.divide(rgb * 255.0, a, out=rgb, where=a > 0)
    img[..., :3] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


_renderer: Renderer | None = None
_renderer_lock = threading.Lock()


def get_renderer() -> Renderer:
    global _renderer
    with _renderer_lock:
        if _renderer is None:
            _renderer = Renderer()
        return _renderer


def _forget_renderer() -> None:
    global _renderer
    _renderer = None


def render(scene: Scene, width: int = 800, height: int = 600, transparent: bool = False) -> np.ndarray:
    """Render `scene` to an (height, width, 4) uint8 RGBA array, row 0 at the top.

    transparent : leave the background at alpha 0 (straight, not premultiplied, colours).
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"render needs a sline_widget.Scene, got {type(scene).__name__}")
    return get_renderer().frame(scene, width, height, transparent)
