"""Frames of a scene: the frame's plan (plan.py) carried out pass by pass (passes/), tile by tile.

Per frame, into one multisampled framebuffer (docs/design.md, One frame):

0. hatching — per group of hatched structures apart on screen: smart seeds and the line search into one ink;
1. own depth — per group: the nearest surface of each structure whose lines or translucent fill need it; and
   in one pass the occluders' nearest surface, behind which every later pass fades to the page;
2. opaque fills — structures at Γ = 5 with opacity 1 (plain Phong), front to back;
3. lines — contour, silhouette and suggestive-contour quads, hidden by their own surface and the opaque fills,
   over the fill they lie on and under the translucent fills in front of them (through a line layer where a
   line can lie behind another structure's translucent fill);
4. translucent fills — Phong with the per-fragment opacity O_pm (Eqs. 11–12) and the ink, each structure's
   nearest layer once: in one pass where no two overlap, else sorted per sample in one pass where every one is
   hatched, else by depth peeling, its layers counted first.

A structure below the shading stages fills nothing, so what lies inside or behind it stays visible (focus and
context). Output is RGBA with row 0 at the top; sizes beyond the GL limit are rendered in tiles, each with the
matching off-centre slice of the frustum, so any size comes out seamless.
"""

from __future__ import annotations

import threading

import numpy as np

from ..scene import Scene
from ..validation import pixels
from .context import ensure_live_context, get_context, gl_info, make_current, on_release
from .detail import reduced_meshes
from .passes import Own, Tile
from .passes.fills import fill, translucent_apart
from .passes.hatching import TILE_MARGIN, hatch_group
from .passes.lines import draw_lines, line_layer, own_depth
from .passes.occlusion import occluder_depth
from .passes.peeling import count_layers, peel, sort_layers
from .passes.picking import draw_ids
from .passes.readback import capture_fields, draw_depth
from .plan import Plan, plan_frame
from .resources import Gpu
from .view import frame_view, view_from

LAYERS = ("silhouette", "contours", "suggestive", "hatching", "shading")


class Superseded(RuntimeError):
    """A frame drawn in steps (`Renderer.frame_steps`) was resumed after another frame was drawn."""


class Renderer:
    """Draws frames with the GL objects of one context. Call it from one thread: an EGL context is current on
    one thread at a time (the widget hands its messages to the kernel's main loop for this reason)."""

    def __init__(self, ctx=None, tile: int = 2048):
        self.ctx = ctx or get_context()
        self.gpu = Gpu(self.ctx)
        info = gl_info()
        self.tile = int(min(tile, info["max_renderbuffer_size"], *info["max_viewport_dims"]))
        self.max_samples = max(1, int(info["max_samples"]))
        self.max_sources = min(int(self.ctx.info["GL_MAX_TEXTURE_IMAGE_UNITS"]), 32)  # of the layer count
        self._lock = threading.Lock()
        self._frames_begun = 0  # tells a frame drawn in steps whether another one was drawn in its pauses
        self.deferred = True  # the deferred fill (False: always the forward one, for comparison)
        self.sorted = True  # the sorted layers (False: always depth peeling, for comparison)
        self._detail: dict = {}  # structure name → the decimated mesh it is drawn from this frame
        self.last_plan: Plan | None = None  # the plan of the last frame (or tile) drawn

    @property
    def detail(self) -> dict:
        """{structure name: decimated mesh} of the last frame (empty when it drew the full meshes)."""
        return dict(self._detail)

    def pass_times(self):
        """A context manager that times the passes of the frames drawn in it: yields {pass name: ms}, summed
        over the frames. Each pass runs between two glFinish, which costs the overlap of CPU and GPU work:
        for benchmarks."""
        return self.gpu.pass_times()

    # -- frames --------------------------------------------------------------------------------------
    def frame(
        self,
        scene: Scene,
        width: int,
        height: int,
        transparent: bool = False,
        samples: int = 4,
        layers: bool = False,
        max_faces: int | None = None,
    ):
        """(height, width, 4) uint8 RGBA, row 0 at the top; alpha 0 where nothing is drawn if `transparent`.

        layers : also return {name: (height, width) uint8 coverage} for silhouette, contours, suggestive,
            hatching and shading — what each stage alone puts on screen, with the same occlusion as the frame.
        max_faces : draw from decimated copies of the meshes when the shown structures have more faces than
            this in all (level of detail for frames streamed while the user drags, `detail.py`); the
            copies are made once per mesh and level.
        """
        return self._drive(self._frame(scene, width, height, transparent, samples, layers, max_faces))

    def _drive(self, steps):
        """A frame's steps (a generator) drawn at once; its value."""
        with self._lock:  # the whole frame: a thread that draws meanwhile waits
            make_current(self.ctx)
            self._frames_begun += 1
            while True:
                try:
                    next(steps)
                except StopIteration as done:
                    return done.value

    def frame_steps(
        self,
        scene: Scene,
        width: int,
        height: int,
        transparent: bool = False,
        samples: int = 4,
        layers: bool = False,
        max_faces: int | None = None,
    ):
        """`frame` in steps: a generator that pauses after each hatching group and each layer of depth
        peeling and returns the frame, so a kernel can take its messages while a large one is drawn (and drop
        it for a newer state). Resumed after another frame was drawn, it raises `Superseded`."""
        steps = self._frame(scene, width, height, transparent, samples, layers, max_faces)
        mine = None
        while True:
            with self._lock:  # not held in the pauses: this thread may draw something else meanwhile
                if mine is not None and mine != self._frames_begun:
                    raise Superseded("another frame was drawn between the steps of this one")
                make_current(self.ctx)
                if mine is None:
                    self._frames_begun += 1
                    mine = self._frames_begun
                try:
                    next(steps)
                except StopIteration as done:
                    return done.value
            yield

    def _frame(self, scene, width, height, transparent, samples, layers, max_faces):
        width, height = pixels(width, "width"), pixels(height, "height")
        samples = max(1, min(int(samples), self.max_samples))
        self._detail = reduced_meshes(scene, max_faces)
        image = yield from self._tiled(scene, width, height, transparent, samples, None)
        if transparent:
            _unpremultiply(image)
        coverage = {}
        for name in LAYERS if layers else ():
            coverage[name] = (yield from self._tiled(scene, width, height, True, samples, name))[..., 3].copy()
        self.gpu.release_unused()
        self.gpu.trim_targets()
        return (image, coverage) if layers else image

    def _tiled(self, scene, width, height, transparent, samples, layer):
        out = np.empty((height, width, 4), np.uint8)
        tw, th = min(width, self.tile), min(height, self.tile)
        # tiles overlap by the line search's longest reach, so a hatching stroke that crosses a tile border
        # finds its seed in the neighbouring tile and no seam shows
        margin = 0 if (tw, th) == (width, height) else TILE_MARGIN
        for y in range(0, height, th):
            for x in range(0, width, tw):
                w, h = min(tw, width - x), min(th, height - y)
                x0, y0 = max(x - margin, 0), max(y - margin, 0)
                x1, y1 = min(x + w + margin, width), min(y + h + margin, height)
                window = (-1 + 2 * x0 / width, -1 + 2 * x1 / width, 1 - 2 * y1 / height, 1 - 2 * y0 / height)
                tile = yield from self._draw(
                    scene, width / height, height, x1 - x0, y1 - y0, window, transparent, samples, layer
                )
                out[y : y + h, x : x + w] = tile[y - y0 : y - y0 + h, x - x0 : x - x0 + w]
        return out

    def _draw(self, scene, aspect, full_height, w, h, window, transparent, samples, layer):
        """One tile: its plan, then the passes in the plan's order."""
        ctx, camera, gpu = self.ctx, scene.camera, self.gpu
        target = gpu.target(w, h, samples)
        target.draw.use()
        clear = (0.0, 0.0, 0.0, 0.0) if transparent or layer else (*scene.background, 1.0)
        target.draw.clear(*clear, depth=1.0)

        eye = camera.eye
        view, projection, _, gpu.origin = frame_view(scene, aspect, window)
        view_projection = projection @ view
        local_view = view_from(view, gpu.origin)
        light = scene.light
        common = {
            "view": local_view.T.astype("f4").tobytes(),
            "projection": projection.T.astype("f4").tobytes(),
            # one product per frame: a shader compiler does not hoist it out of the per-fragment code
            "view_projection": (projection @ local_view).T.astype("f4").tobytes(),
            "viewport": (w, h),
            "eye_model": tuple(eye - gpu.origin),
            "toward_eye": tuple(camera.direction),
            "orthographic": camera.orthographic,
            "orthographic_view": camera.orthographic,
            "light": (light.ambient, light.diffuse, light.specular, light.shininess),
        }
        plan = plan_frame(
            scene,
            self._detail,
            view_projection,
            (w, h),
            full_height,
            max(target.samples, 1),
            layer,
            self.deferred,
            self.max_sources,
            self.sorted,
        )
        self.last_plan = plan
        tile = Tile(gpu, target, plan, common, camera, full_height)

        for n, group in enumerate(plan.hatch_groups):
            hatch_group(tile, n, group)
            yield
        for n, group in enumerate(plan.own_groups):
            own_depth(tile, n, group)
        if plan.occluders:
            occluder_depth(tile)

        target.draw.use()
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<="
        # premultiplied colour; alpha accumulates as coverage so a transparent background composites right
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        with gpu.timed("opaque_fills"):
            for e in plan.opaque:
                fill(tile, e, plan.opaque_scale, mode=plan.fill_mode)
        lines = line_layer(tile) if plan.line_layer else None
        deepest = count_layers(tile) if plan.counts_layers else None
        # where the translucent structures only touch, each one's own fill (forward, multisampled: its rims
        # shaded per sample from the mesh, not from the pixel centres as the deferred fills take them)
        stacked = plan.peeled and (deepest is None or max(deepest.values()) > 1)
        if stacked and plan.sorted_layers:
            sort_layers(tile, lines)
        elif stacked:
            yield from peel(tile, lines, deepest)
        elif plan.translucent_groups:
            # one group, or several whose structures only touch: the nearest of them splits the line layer
            split = Own.whole(target.front()[0], "r") if deepest is not None else tile.owns[plan.translucent[0].name]
            translucent_apart(tile, lines, split)
        else:
            draw_lines(tile, target.draw)

        ctx.disable(ctx.CULL_FACE)
        with gpu.timed("resolve"):
            if target.resolve is not target.draw:
                ctx.copy_framebuffer(target.resolve, target.draw)
        with gpu.timed("readback"):
            img = np.frombuffer(target.resolve.read(components=4, alignment=1), np.uint8).reshape(h, w, 4)
        return img[::-1]

    def depth(self, scene: Scene, structures, width: int, height: int) -> np.ndarray:
        """(height, width) float32 eye distance of the nearest front-facing surface of `structures` in the
        frame's view (row 0 at the top), 0 where none lies: what the own-depth pass draws per structure, at the
        pixel centres, for tests of visibility on the CPU (`vector.py`)."""
        width, height = pixels(width, "width"), pixels(height, "height")
        with self._lock:
            make_current(self.ctx)
            return draw_depth(self.gpu, structures, *self._view_uniforms(scene, width, height), width, height)

    def ids(self, scene: Scene, width: int, height: int, meshes: dict | None = None) -> np.ndarray:
        """(height, width) int32: per pixel the index in `scene` of the structure a click there picks, -1 where
        none (row 0 at the top) — one pass over the shown structures in the frame's view (`passes/picking.py`
        says what a click through a see-through structure picks). `meshes`: {name: mesh} to draw instead of
        the structures' own (the decimated copies a streamed frame drew, `detail`)."""
        width, height = pixels(width, "width"), pixels(height, "height")
        with self._lock:
            make_current(self.ctx)
            return draw_ids(self.gpu, scene, meshes or {}, *self._view_uniforms(scene, width, height), width, height)

    def _view_uniforms(self, scene: Scene, width: int, height: int) -> tuple[bytes, bytes]:
        """The view and projection uniforms of the whole frame, its model origin set on the GPU."""
        view, projection, _, self.gpu.origin = frame_view(scene, width / height)
        return view_from(view, self.gpu.origin).T.astype("f4").tobytes(), projection.T.astype("f4").tobytes()

    def fills(self, scene: Scene, width: int, height: int, samples: int = 4) -> np.ndarray:
        """(height, width, 4) uint8 RGBA of the frame's fills alone — hatching and shading, without the lines —
        on a clear background (straight alpha): the raster layer beneath a vector export's lines."""
        return self._drive(self._fills(scene, width, height, samples))

    def _fills(self, scene, width, height, samples):
        width, height = pixels(width, "width"), pixels(height, "height")
        samples = max(1, min(int(samples), self.max_samples))
        self._detail = {}
        image = yield from self._tiled(scene, width, height, True, samples, "fills")
        self.gpu.release_unused()
        self.gpu.trim_targets()
        _unpremultiply(image)
        return image

    def view_fields(self, mesh, camera) -> dict:
        """The view-dependent fields as the shaders compute them (fields.glsl), read back per vertex:
        {ndotl, kr_s, dwkr: (n,), k: (n, 3)} — for comparing the GLSL with `geometry.view_fields`."""
        with self._lock:
            make_current(self.ctx)
            return capture_fields(self.gpu, mesh, camera)


def _unpremultiply(img: np.ndarray) -> None:
    a = img[..., 3:4].astype(np.float32)
    rgb = img[..., :3].astype(np.float32)
    np.divide(rgb * 255.0, a, out=rgb, where=a > 0)
    img[..., :3] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


_renderer: Renderer | None = None
_renderer_lock = threading.Lock()


def get_renderer() -> Renderer:
    """The process's renderer, rebuilt if its context was lost (see `context.ensure_live_context`)."""
    global _renderer
    ensure_live_context()
    with _renderer_lock:
        if _renderer is None:
            _renderer = Renderer()
        return _renderer


def _forget_renderer() -> None:
    global _renderer
    _renderer = None


on_release(_forget_renderer)


def render(scene: Scene, width: int = 800, height: int = 600, transparent: bool = False, layers: bool = False):
    """Render `scene` to an (height, width, 4) uint8 RGBA array, row 0 at the top, with its labels
    (`Scene.label`) drawn over it.

    transparent : leave the background at alpha 0 (straight, not premultiplied, colours).
    layers : also return a dict of per-stage (height, width) uint8 coverage images
        (silhouette, contours, suggestive, shading), as ``(image, layers)``.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"render needs a sline_widget.Scene, got {type(scene).__name__}")
    out = get_renderer().frame(scene, width, height, transparent, layers=layers)
    if not scene.labels:
        return out
    from ..annotations import annotate  # the scene's labels, drawn over the frame (not into the layers)

    return (annotate(scene, out[0]), out[1]) if layers else annotate(scene, out)
