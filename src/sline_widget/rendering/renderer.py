"""Frames of a scene: the Sline passes of every structure, from its own Γ (DESIGN.md, Rendering).

Per frame, into one multisampled framebuffer:

0. hatching — per structure at Γ in (2, 5): smart seeds and the line search into its own ink texture;
1. opaque fills — structures at Γ = 5 with opacity 1 (plain Phong), front to back;
2. translucent fills — Phong with the per-fragment opacity O_pm (Eqs. 11–12) and the ink: one structure after
   a depth pre-pass, several by depth peeling, so each shows its nearest layer once in the right order;
3. lines — per structure that draws any: its own depth and footprint into a texture, then its contour,
   silhouette and suggestive-contour quads, hidden by its own surface and the opaque fills, over the fill
   they lie on and under the translucent fills in front of them (where a line can lie behind a translucent
   fill, all lines go through a line layer composited before and after that fill, or into each peel layer).

A structure below the shading stages fills nothing, so what lies inside or behind it stays visible (focus and
context). Per-mesh GPU buffers are uploaded once; the curvature fields only when a pass needs them. Output is
RGBA with row 0 at the top; sizes beyond the GL limit are rendered in tiles, each with the matching off-centre
slice of the frustum, so any size comes out seamless.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import OrderedDict, defaultdict

import numpy as np

from ..geometry import radial_derivative
from ..scene import Scene, bounding_sphere
from ..stages import HATCH, LINE_WIDTH, stages
from .context import ensure_live_context, get_context, gl_info, make_current
from .detail import reduced_meshes
from .plan import intersection, plan_frame
from .programs import program

MAX_SIZE = 32768
LAYERS = ("silhouette", "contours", "suggestive", "hatching", "shading")
_LAYER_CODE = {"silhouette": 1, "contours": 2, "suggestive": 3}
_GPU_CACHE_BYTES = 1 << 30


def _release(*fbos) -> None:
    """Release framebuffers and their attachments (each once, however many framebuffers share it)."""
    done = set()
    for fbo in fbos:
        for a in (*fbo.color_attachments, fbo.depth_attachment):
            if a is not None and a.glo not in done:
                done.add(a.glo)
                a.release()
        fbo.release()


class _MeshBuffers:
    """A mesh on the GPU: positions and normals always, the curvature fields when first needed."""

    def __init__(self, ctx, mesh):
        self.ctx, self.mesh = ctx, mesh
        self.basic = ctx.buffer(np.hstack([mesh.vertices, mesh.vertex_normals]).astype("f4").tobytes())
        self.index = ctx.buffer(mesh.faces.astype("i4").tobytes())
        self.fields = None
        self.candidates = None  # the faces the line pass looks at this frame, and their VAOs
        self._candidates_for = None  # the view they were selected for (tiles and layers of a frame share it)
        self._corners = None
        self.closed = mesh.is_closed
        self._vaos: dict = {}

    @property
    def nbytes(self) -> int:
        extra = (self.fields.size if self.fields else 0) + (self.candidates[0].size if self.candidates else 0)
        return self.basic.size + self.index.size + extra

    def _attributes(self, curvature: bool) -> list:
        content = [(self.basic, "3f 3f", "in_position", "in_normal")]
        if curvature:
            content.append((self.curvature(), "3f 2f 3f 4f", "in_field_normal", "in_curvature", "in_e1", "in_dcurv"))
        return content

    def vao(self, prog, curvature: bool):
        key = (prog.glo, curvature)
        if key not in self._vaos:
            # skip_errors: a variant may not use every attribute (the own-depth pass needs no normal)
            self._vaos[key] = self.ctx.vertex_array(prog, self._attributes(curvature), self.index, skip_errors=True)
        return self._vaos[key]

    def curvature(self):
        """The buffer of the fields' normal, k1, k2, e1 and the derivative tensor, made on first use.

        Shading keeps the mesh's own normals; the line and hatching fields use the SurfaceFields normals
        (smoothed against marching-cubes noise), which the curvature belongs to.
        """
        if self.fields is None:
            f = self.mesh.render_fields()
            data = np.hstack([f.normals, f.k1[:, None], f.k2[:, None], f.e1, f.dcurv]).astype("f4")
            self.fields = self.ctx.buffer(data.tobytes())
        return self.fields

    def line_faces(self, prog, camera, suggestive: tuple[float, float] | None):
        """A VAO over only the faces where <n,l> — or, for suggestive contours (`suggestive` = (cos θ_c,
        t_d / F²) given), κ_r·sin²θ — changes sign, and their count. The geometry shader decides exactly; this
        is a generous pre-selection on the CPU (the tests with a margin for float32), since llvmpipe's geometry
        shaders cost ~1 µs a face even when they emit nothing, and a frame's contours touch a few per cent of
        the faces."""
        view = (tuple(camera.eye), tuple(camera.direction), camera.orthographic, suggestive)
        if view == self._candidates_for and prog.glo in self.candidates[1]:
            return self.candidates[1][prog.glo], self._candidate_count
        f = self.mesh.render_fields()  # kept on the mesh since `curvature()`
        p = self.mesh.vertices
        if self._corners is None:
            self._corners = [np.ascontiguousarray(self.mesh.faces[:, k]) for k in range(3)]
        if camera.orthographic:
            l = np.broadcast_to(np.asarray(camera.direction, np.float64), p.shape)
        else:
            l = camera.eye - p
            l /= np.sqrt(np.einsum("ij,ij->i", l, l))[:, None]
        # per vertex, one bit per test: at or above / at or below each threshold (with the margin); a face
        # crosses a threshold when its corners, OR-ed together, have both bits of that test
        ndotl = np.einsum("ij,ij->i", f.normals, l)
        code = (ndotl >= -1e-5).view(np.uint8) | (ndotl <= 1e-5).view(np.uint8) << 1
        if suggestive is not None:
            cos_theta_c, t_d_F2 = suggestive
            x, y = np.einsum("ij,ij->i", f.e1, l), np.einsum("ij,ij->i", f.e2, l)
            kr_s = f.k1 * x * x + f.k2 * y * y
            eps = 1e-5 * max(float(np.abs(kr_s).max()), 1e-300)
            code |= (kr_s >= -eps).view(np.uint8) << 2 | (kr_s <= eps).view(np.uint8) << 3
            # condition 3 of Eq. 9 needs 0 < <n,l> < cos θ_c somewhere on the face
            code |= (ndotl <= cos_theta_c + 1e-5).view(np.uint8) << 4
            # condition 2, D_wκ > t_d·sin θ at a crossing, interpolated from the corners: some corner exceeds
            # t_d·sin θ_c (θ > θ_c there). Two thirds of the faces the sign tests keep on a cortex fail it.
            dwkr = radial_derivative(f, ndotl, x, y, head_on=1e-12)  # as fields.glsl computes it
            # the least t_d·sin θ over θ in [θ_c, 90°]
            bound = t_d_F2 * (math.sqrt(max(1.0 - cos_theta_c ** 2, 0.0)) if t_d_F2 > 0 else 1.0)
            code |= (dwkr >= bound - 1e-4 * max(float(np.abs(dwkr).max()), 1e-300)).view(np.uint8) << 5
        a, b, c = self._corners
        faces_code = code[a] | code[b] | code[c]
        keep = (faces_code & 0b11) == 0b11
        if suggestive is not None:
            keep |= (faces_code & 0b111101) == 0b111101
        faces = self.mesh.faces[keep]
        if self.candidates is None or self.candidates[0].size < max(faces.nbytes, 12):
            if self.candidates is not None:
                for obj in (*self.candidates[1].values(), self.candidates[0]):
                    obj.release()
            self.candidates = (self.ctx.buffer(reserve=max(faces.nbytes, 12), dynamic=True), {})
        buffer, vaos = self.candidates
        if len(faces):
            buffer.write(faces.astype("i4", copy=False).tobytes())
        if prog.glo not in vaos:
            vaos[prog.glo] = self.ctx.vertex_array(prog, self._attributes(True), buffer, skip_errors=True)
        self._candidates_for, self._candidate_count = view, 3 * len(faces)
        return vaos[prog.glo], self._candidate_count

    def release(self):
        for vao in self._vaos.values():
            vao.release()
        if self.candidates is not None:
            for obj in (*self.candidates[1].values(), self.candidates[0]):
                obj.release()
        for b in (self.basic, self.index, self.fields):
            if b is not None:
                b.release()


class _Hatch:
    """The preparation textures of the line search, shared by every structure in turn."""

    def __init__(self, ctx, size):
        self.ctx = ctx
        self.prep = ctx.texture(size, 4, dtype="f4")
        self.flow = ctx.texture(size, 4, dtype="f4")
        self.coarse = ctx.texture(size, 4, dtype="f4")  # the seeds of the next grid level, while fading to it
        self.depth = ctx.depth_renderbuffer(size)
        self._fbos = {}

    def targets(self, fade: bool) -> list:
        """What the preparation pass writes: prep and flow, and the coarse seeds while fading (an output
        less to store per fragment the rest of the time)."""
        return [self.prep, self.flow, self.coarse] if fade else [self.prep, self.flow]

    def fbo(self, fade: bool):
        if fade not in self._fbos:
            self._fbos[fade] = self.ctx.framebuffer(self.targets(fade), self.depth)
        return self._fbos[fade]

    def release(self):
        for obj in (*self._fbos.values(), self.prep, self.flow, self.coarse, self.depth):
            obj.release()


class _Ink:
    """One structure's hatching result, kept until its fill: R ink, G eye distance of the layer it belongs to;
    for the deferred fill also the shading of that layer, written by the preparation pass."""

    def __init__(self, ctx, size):
        self.ctx, self.size = ctx, size
        self.texture = ctx.texture(size, 2, dtype="f4")
        self.fbo = ctx.framebuffer([self.texture])
        self.shading = None
        self._deferred_fbos = {}

    def deferred_fbo(self, hatch: _Hatch, fade: bool):
        """The preparation targets with this structure's shading texture after them."""
        if self.shading is None:
            self.shading = self.ctx.texture(self.size, 4, dtype="f2")
        if fade not in self._deferred_fbos:
            self._deferred_fbos[fade] = self.ctx.framebuffer(hatch.targets(fade) + [self.shading], hatch.depth)
        return self._deferred_fbos[fade]

    def release(self):
        _release(self.fbo)
        for fbo in self._deferred_fbos.values():  # their other attachments belong to the shared _Hatch
            fbo.release()
        if self.shading is not None:
            self.shading.release()


class _Target:
    """The multisampled frame, its resolve target, the structures' own-depth textures, and the layers of
    depth peeling."""

    def __init__(self, ctx, width: int, height: int, samples: int):
        size = (width, height)
        self.ctx, self.size = ctx, size
        # one sample means a plain buffer: a 1-sample multisampled one cannot be read back
        samples = samples if samples > 1 else 0
        self.samples = samples
        self.preparation: _Hatch | None = None
        self.inks: list[_Ink] = []
        # a depth texture, so the translucent layers can discard what lies behind the opaque ones
        self.depth = ctx.depth_texture(size, samples=samples)
        self.draw = ctx.framebuffer(ctx.renderbuffer(size, 4, samples=samples), self.depth)
        self.resolve = ctx.framebuffer(ctx.renderbuffer(size, 4)) if samples > 1 else self.draw
        self.owns: list = []  # own-depth textures, one per structure of a frame that needs its own
        self.peels = None
        self.lines = None
        self.front_layer = None

    def own_layer(self, i: int):
        """The i-th kept (own-depth texture, framebuffer) pair."""
        while len(self.owns) <= i:
            tex = self.ctx.texture(self.size, 1, dtype="f4", samples=self.samples)
            self.owns.append((tex, self.ctx.framebuffer(tex, self.ctx.depth_renderbuffer(self.size,
                                                                                        samples=self.samples))))
        return self.owns[i]

    def front(self):
        """(texture, framebuffer) of the nearest translucent surface per sample (renderer._count_layers)."""
        if self.front_layer is None:
            tex = self.ctx.texture(self.size, 1, dtype="f4", samples=self.samples)
            self.front_layer = (tex, self.ctx.framebuffer(tex))
        return self.front_layer

    def line_layer(self):
        """(colour, depth, framebuffer) of the line layer: every line of a frame with translucent fills."""
        if self.lines is None:
            colour = self.ctx.texture(self.size, 4, samples=self.samples)
            depth = self.ctx.depth_texture(self.size, samples=self.samples)
            self.lines = (colour, depth, self.ctx.framebuffer(colour, depth))
        return self.lines

    def peel_buffers(self):
        """Two depth layers to ping-pong, one colour layer, and the accumulation of the layers so far."""
        if self.peels is None:
            ctx, size, n = self.ctx, self.size, self.samples
            colour = ctx.texture(size, 4, dtype="f2", samples=n)
            depths = [ctx.depth_texture(size, samples=n) for _ in range(2)]
            accum = ctx.texture(size, 4, dtype="f2", samples=n)
            self.peels = {"colour": colour, "depths": depths, "accum": accum,
                          "fbos": [ctx.framebuffer(colour, d) for d in depths],
                          "accum_fbo": ctx.framebuffer(accum)}
        return self.peels

    def hatch(self, i: int) -> tuple[_Hatch, _Ink]:
        """The shared preparation textures and the i-th structure's ink."""
        if self.preparation is None:
            self.preparation = _Hatch(self.ctx, self.size)
        while len(self.inks) <= i:
            self.inks.append(_Ink(self.ctx, self.size))
        return self.preparation, self.inks[i]

    def release(self):
        for h in ([self.preparation] if self.preparation else []) + self.inks:
            h.release()
        fbos = {self.draw, self.resolve, *(fbo for _, fbo in self.owns)}
        if self.peels:
            fbos |= {*self.peels["fbos"], self.peels["accum_fbo"]}
        if self.lines:
            fbos.add(self.lines[2])
        if self.front_layer:
            fbos.add(self.front_layer[1])
        _release(*fbos)


class Superseded(RuntimeError):
    """A frame drawn in steps (`Renderer.frame_steps`) was resumed after another frame was drawn."""


HIDDEN_MARGIN = 1.0  # F: how far behind its structure's own surface a line quad is dropped before drawing
TILE_MARGIN = 128  # pixels: the line search's cap on steps (see `_hatch`)


def _level_blend(x: float) -> float:
    """How far the seeds have faded to the next grid level at x = log2(distance / fit) (a smoothstep over
    the last `HATCH["level_fade"]` of the level)."""
    fade = HATCH["level_fade"]
    if fade <= 0:
        return 0.0
    t = min(max((x - math.ceil(x) + fade) / fade, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


class Renderer:
    """Owns the GL objects of one context. Call it from one thread: an EGL context is current on one thread
    at a time (the widget hands its messages to the kernel's main loop for this reason)."""

    def __init__(self, ctx=None, tile: int = 2048):
        self.ctx = ctx or get_context()
        info = gl_info()
        self.tile = int(min(tile, info["max_renderbuffer_size"], *info["max_viewport_dims"]))
        self.max_samples = max(1, int(info["max_samples"]))
        self.max_sources = min(int(self.ctx.info["GL_MAX_TEXTURE_IMAGE_UNITS"]), 32)  # of the layer count
        self._programs: dict = {}
        self._uniforms: dict = {}  # program → ({name: member}, {name: the value last written}), for `_set`
        self.own_depth = self.program("surface", OWN_DEPTH=1)
        self._fullscreen_vaos: dict = {}  # program → its vertex-less VAO (fullscreen.glsl)
        self._marks = None  # depth peeling's marks of the samples left per structure (unpeeled.glsl)
        self._deepest = None  # the deepest translucent layer of each source (layer_count.glsl)

        self._buffers: OrderedDict[str, _MeshBuffers] = OrderedDict()
        self._targets: OrderedDict[tuple, _Target] = OrderedDict()
        self._lock = threading.Lock()
        self._frames_begun = 0  # tells a frame drawn in steps whether another one was drawn in its pauses
        self.deferred = True  # the deferred fill of `_draw` (False: always the forward one, for comparison)
        self._detail: dict = {}  # structure name → the decimated mesh it is drawn from this frame
        self.last_plan = None  # the plan of the last frame (or tile) drawn
        self._timing: dict | None = None  # {pass: ms} while `pass_times` is on

    def program(self, name: str, **defines):
        """A shader variant, compiled once."""
        key = (name, tuple(sorted(defines.items())))
        if key not in self._programs:
            self._programs[key] = program(self.ctx, name, tuple((k, str(v)) for k, v in key[1]))
        return self._programs[key]

    @contextlib.contextmanager
    def pass_times(self):
        """Time the passes of the frames drawn in this block: yields {pass name: ms}, summed over the frames.
        Each pass runs between two glFinish, which costs the overlap of CPU and GPU work: for benchmarks."""
        self._timing = defaultdict(float)
        try:
            yield self._timing
        finally:
            self._timing = None

    @contextlib.contextmanager
    def _timed(self, name: str):
        if self._timing is None:
            yield
            return
        self.ctx.finish()
        t = time.perf_counter()
        try:
            yield
        finally:
            self.ctx.finish()
            self._timing[name] += (time.perf_counter() - t) * 1e3

    # -- GPU resources -------------------------------------------------------------------------------
    def _mesh(self, mesh) -> _MeshBuffers:
        key = mesh.digest
        if key in self._buffers:
            self._buffers.move_to_end(key)
            return self._buffers[key]
        entry = _MeshBuffers(self.ctx, mesh)
        self._buffers[key] = entry
        while sum(b.nbytes for b in self._buffers.values()) > _GPU_CACHE_BYTES and len(self._buffers) > 1:
            self._buffers.popitem(last=False)[1].release()
        return entry

    @property
    def detail(self) -> dict:
        """{structure name: decimated mesh} of the last frame (empty when it drew the full meshes)."""
        return dict(self._detail)

    def _target(self, width: int, height: int, samples: int) -> _Target:
        key = (width, height, samples)
        if key in self._targets:
            self._targets.move_to_end(key)
            return self._targets[key]
        self._targets[key] = _Target(self.ctx, width, height, samples)
        while len(self._targets) > 4:  # release attachments of sizes no longer used (a resizing widget)
            self._targets.popitem(last=False)[1].release()
        return self._targets[key]

    # -- frames --------------------------------------------------------------------------------------
    def frame(self, scene: Scene, width: int, height: int, transparent: bool = False, samples: int = 4,
              layers: bool = False, max_faces: int | None = None):
        """(height, width, 4) uint8 RGBA, row 0 at the top; alpha 0 where nothing is drawn if `transparent`.

        layers : also return {name: (height, width) uint8 coverage} for silhouette, contours, suggestive,
            hatching and shading — what each stage alone puts on screen, with the same occlusion as the frame.
        max_faces : draw from decimated copies of the meshes when the shown structures have more faces than
            this in all (level of detail for frames streamed while the user drags, `detail.py`); the
            copies are made once per mesh and level.
        """
        steps = self._frame(scene, width, height, transparent, samples, layers, max_faces)
        with self._lock:  # the whole frame: a thread that draws meanwhile waits
            make_current(self.ctx)
            self._frames_begun += 1
            while True:
                try:
                    next(steps)
                except StopIteration as done:
                    return done.value

    def frame_steps(self, scene: Scene, width: int, height: int, transparent: bool = False, samples: int = 4,
                    layers: bool = False, max_faces: int | None = None):
        """`frame` in steps: a generator that pauses after each hatched structure and each layer of depth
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
        width, height = _size(width, "width"), _size(height, "height")
        samples = max(1, min(int(samples), self.max_samples))
        self._detail = reduced_meshes(scene, max_faces)
        image = yield from self._tiled(scene, width, height, transparent, samples, None)
        if transparent:
            _unpremultiply(image)
        if not layers:
            return image
        coverage = {}
        for name in LAYERS:
            coverage[name] = (yield from self._tiled(scene, width, height, True, samples, name))[..., 3].copy()
        return image, coverage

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
                tile = yield from self._draw(scene, width / height, height, x1 - x0, y1 - y0, window,
                                             transparent, samples, layer)
                out[y:y + h, x:x + w] = tile[y - y0:y - y0 + h, x - x0:x - x0 + w]
        return out

    def _draw(self, scene, aspect, full_height, w, h, window, transparent, samples, layer):
        ctx, camera = self.ctx, scene.camera
        target = self._target(w, h, samples)
        target.draw.use()
        clear = (0.0, 0.0, 0.0, 0.0) if transparent or layer else (*scene.background, 1.0)
        target.draw.clear(*clear, depth=1.0)

        eye = camera.eye
        centre, radius = bounding_sphere(scene)
        d = float(np.linalg.norm(eye - centre))
        near = max(d - radius * 1.01, (d + radius) * 1e-4)
        far = d + radius * 1.01
        view = camera.view_matrix()
        projection = camera.projection_matrix(aspect, near, far, window)
        view_projection = projection @ view
        common = {
            "view": view.T.astype("f4").tobytes(),
            "projection": projection.T.astype("f4").tobytes(),
            # one product per frame: a shader compiler does not hoist it out of the per-fragment code
            "view_projection": view_projection.T.astype("f4").tobytes(),
            "viewport": (w, h), "eye_model": tuple(eye), "toward_eye": tuple(camera.direction),
            "orthographic": camera.orthographic, "orthographic_view": camera.orthographic,
        }
        light = scene.light
        common["light"] = (light.ambient, light.diffuse, light.specular, light.shininess)
        plan = plan_frame(scene, self._detail, view_projection, (w, h), full_height, near, max(target.samples, 1),
                          layer, self.deferred, self.max_sources)
        self.last_plan = plan

        inks = {}
        for n, group in enumerate(plan.hatch_groups):
            hatch, ink = target.hatch(n)
            with self._timed("hatching"):
                ink.fbo.use()
                ink.fbo.clear(0.0, 0.0, 0.0, 0.0)
                for e in group:
                    self._hatch(e, common, hatch, ink, camera, full_height, deferred=e.name in plan.deferred)
                    inks[e.name] = ink
            yield

        owns = {}  # structure name → (texture, channel) of its own nearest surface
        for n, group in enumerate(plan.own_groups):
            texture, fbo = target.own_layer(n)
            with self._timed("own_depth"):
                self._own_depth(group, common, fbo)
            owns.update({e.name: (texture, "r") for e in group})
        owns.update({name: (target.inks[n].texture, "g") for name, (kind, n) in plan.own.items() if kind == "ink"})

        target.draw.use()
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<="
        # premultiplied colour; alpha accumulates as coverage so a transparent background composites right
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        mode = plan.fill_mode
        with self._timed("opaque_fills"):
            for e in plan.opaque:
                self._fill(e, common, plan.opaque_scale, mode=mode)
        code, coverage = _LAYER_CODE.get(layer, 0), layer is not None

        def draw_lines():
            with self._timed("lines"):
                for e in plan.lines:
                    self._lines(e, common, camera, target.draw, target.samples, owns[e.name], code, coverage)

        line_layer = None
        if plan.line_layer:
            with self._timed("lines"):
                line_layer = self._line_layer(plan.lines, common, camera, target, owns, code, coverage)
        deepest = self._count_layers(plan, owns, target) if plan.counts_layers else None
        if plan.peeled and (deepest is None or max(deepest.values()) > 1):
            composite = None if line_layer is None else (
                lambda fbo, peel: self._composite_lines(line_layer, fbo, target, peel=peel))
            yield from self._peel(plan, inks, owns, common, target, composite, deepest)
        elif plan.translucent_groups:
            # no two translucent structures cover one sample: each structure's own nearest layer only, told by
            # its own depth, and the line layer split by the nearest of them (one group: one texture holds them)
            split_depth = (target.front()[0], "r") if deepest is not None else owns[plan.translucent[0].name]
            split = {"split_tolerance": 1e-4 * max(e.structure.mesh.feature_size for e in plan.translucent),
                     "projection": common["projection"]}
            if line_layer:
                with self._timed("lines"):
                    self._composite_lines(line_layer, target.draw, target, split=(split_depth, True, split))
            with self._timed("translucent_fills"):
                for e in plan.translucent:
                    ink = inks.get(e.name)
                    if e.name in plan.deferred and target.samples <= 1:
                        self._deferred_fill(e, ink, common, owns[e.name])
                    elif plan.fill_scale and not (layer == "hatching" and ink is None):
                        self._fill(e, common, 1.0, ink=ink, mode=mode, own=owns[e.name])
            if line_layer:
                with self._timed("lines"):
                    self._composite_lines(line_layer, target.draw, target, split=(split_depth, False, split))
            else:
                draw_lines()  # only the fills' own lines, each in its box: over its fill, like over an opaque one
        else:
            draw_lines()

        ctx.disable(ctx.CULL_FACE)
        with self._timed("resolve"):
            if target.resolve is not target.draw:
                ctx.copy_framebuffer(target.resolve, target.draw)
        with self._timed("readback"):
            img = np.frombuffer(target.resolve.read(components=4, alignment=1), np.uint8).reshape(h, w, 4)
        return img[::-1]

    def _count_layers(self, plan, owns, target) -> dict:
        """{structure name: the deepest translucent layer it lies in} (1: never behind another), counted from
        the own-depth textures of `plan.sources` in one full-screen pass (layer_count.glsl), which also leaves
        the nearest of them per sample in `target.front()`."""
        ctx = self.ctx
        with self._timed("count_layers"):
            sources = plan.sources
            n = len(sources)
            texture_of = {}
            for e in plan.translucent:
                texture_of.setdefault(plan.own[e.name], owns[e.name])
            for i, source in enumerate(sources):
                texture_of[source][0].use(location=i)
            if self._deepest is None:
                self._deepest = ctx.buffer(reserve=4 * 32)
            self._deepest.write(np.ones(n, np.uint32).tobytes())
            self._deepest.bind_to_storage_buffer(1)
            prog = self.program("layer_count", SOURCES=n, **({"MULTISAMPLE": 1} if target.samples > 1 else {}))
            prog["Deepest"].binding = 1  # moderngl links every block at binding 0
            picks = {"r": (1.0, 0.0, 0.0, 0.0), "g": (0.0, 1.0, 0.0, 0.0)}
            self._set(prog, {"sources": tuple(range(n)),
                             "channels": tuple(picks[texture_of[src][1]] for src in sources)})
            _, fbo = target.front()
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            ctx.enable_only(0)
            box = None
            for e in plan.translucent:  # only where translucent structures are
                box = e.box if box is None else _union(box, e.box)
            ctx.scissor = None if any(e.box is None for e in plan.translucent) else box
            self._fullscreen(prog)
            ctx.scissor = None
            ctx.memory_barrier()  # the shader's writes, before the buffer is read (llvmpipe reads stale ones)
            deepest = np.frombuffer(self._deepest.read(4 * n), np.uint32)
            target.draw.use()
            ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        return {e.name: int(deepest[sources.index(plan.own[e.name])]) for e in plan.translucent}

    def _peel(self, plan, inks, owns, common, target, composite_lines=None, deepest: dict | None = None):
        """Depth peeling (Everitt 2001): the nearest remaining translucent layer per sample, one pass per
        layer, composited front to back — correct for nested and overlapping structures in any order.

        Each structure shows its own nearest layer only (as with one translucent group), so a sample holds at
        most one layer per group and as many peels as groups suffice. `composite_lines(fbo, peel)` puts into
        each layer the lines between it and the layer before, over its fill; one more pass takes the lines
        behind the last layer. The deferred structures (`plan.deferred`) take their shaded nearest layer from
        their preparation pass: a full-screen pass within their box on screen instead of their mesh. With
        `deepest` ({name: its deepest layer}, `_count_layers`), a structure sits out the layers below it."""
        ctx, layer, mode = self.ctx, plan.layer, plan.fill_mode
        translucent = plan.translucent
        peels = target.peel_buffers()
        ms = target.samples > 1  # the peel layers, like the frame
        peels["accum_fbo"].use()
        peels["accum_fbo"].clear(0.0, 0.0, 0.0, 0.0)
        target.depth.use(location=4)
        marks = self._marks_buffer(len(translucent))
        blank = np.tile(np.array([0, 0xFFFFFFFF, 0xFFFFFFFF, 0, 0], np.uint32), len(translucent)).tobytes()
        # the structures with samples still to peel, each with the box on screen those lie in
        left = [(i, e, None) for i, e in enumerate(translucent)]
        layers = plan.peel_layers if deepest is None else min(max(deepest.values()), plan.peel_layers)
        for k in range(layers + (composite_lines is not None)):
            with self._timed("peel_layers"):
                fbo = peels["fbos"][k % 2]
                fbo.use()
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                ctx.enable_only(ctx.DEPTH_TEST)  # the nearest fragment wins; blending happens when compositing
                ctx.depth_func = "<"
                peels["depths"][(k + 1) % 2].use(location=5)
                peel = {"opaque_depth": 4, "previous_depth": 5, "first_layer": k == 0}
                fills = left if k < layers else []  # the last pass: lines only
                if deepest is not None:
                    fills = [f for f in fills if deepest[f[1].name] > k]
                if fills:
                    marks.write(blank)
                for i, e, box in fills:
                    ink, its = inks.get(e.name), {**peel, "structure_index": i}
                    if e.name in plan.deferred:
                        self._deferred_fill(e, ink, common, owns[e.name], peel=its, within=box)
                        continue
                    visible = not (layer == "hatching" and ink is None)
                    ctx.scissor = box
                    self._fill(e, common, plan.fill_scale if visible else 0.0, ink=ink, mode=mode, peel=its,
                               own=owns[e.name])
                    ctx.scissor = None
                if composite_lines is not None:
                    composite_lines(fbo, peel)  # without writing depth: the layer's stays its fill's
                peels["accum_fbo"].use()
                ctx.enable_only(ctx.BLEND)
                ctx.blend_func = ctx.ONE_MINUS_DST_ALPHA, ctx.ONE  # the new layer goes under what is in front
                self._composite(peels["colour"], ms)
                if fills:
                    left = _still_to_peel(left, np.frombuffer(marks.read(len(blank)), np.uint32).reshape(-1, 5))
            if fills and not left:  # this layer was empty, and it took the lines behind the one before
                break
            yield
        target.draw.use()
        ctx.enable_only(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        self._composite(peels["accum"], ms)
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<="

    def _marks_buffer(self, n: int):
        """The marks of unpeeled.glsl for n structures (5 uints each), bound for the peeling's fills."""
        if self._marks is None or self._marks.size < 20 * n:
            if self._marks is not None:
                self._marks.release()
            self._marks = self.ctx.buffer(reserve=20 * max(n, 64))
        self._marks.bind_to_storage_buffer(0)
        return self._marks

    def _composite(self, texture, ms: bool):
        texture.use(location=6)
        prog = self.program("composite", **({"MULTISAMPLE": 1} if ms else {}))
        self._set(prog, {"source": 6})
        self._fullscreen(prog)

    def _set(self, prog, values: dict):
        """Set the uniforms of `prog` that it has, writing only those whose value changed since the last
        write (a moderngl Program has no __contains__, so `name in prog` would walk all its members)."""
        if prog not in self._uniforms:
            self._uniforms[prog] = ({name: prog[name] for name in prog}, {})
        members, last = self._uniforms[prog]
        for k, v in values.items():
            if k in members and last.get(k, last) != v:
                if isinstance(v, bytes):
                    members[k].write(v)
                else:
                    members[k].value = v
                last[k] = v

    def _cull(self, buffers):
        if buffers.closed:
            self.ctx.enable(self.ctx.CULL_FACE)
        else:
            self.ctx.disable(self.ctx.CULL_FACE)

    def _fill(self, e, common, scale: float, ink: "_Ink | None" = None, mode: int = 0,
              peel: dict | None = None, own: tuple | None = None):
        """Phong with O_pm and hatching ink; `scale` 0 draws depth only. `mode` 1 draws the shading alone,
        2 the hatching alone (for layers). `own`, the structure's own nearest surface (texture, channel),
        keeps only that layer, per sample when the texture is multisampled; `peel` draws one layer of depth
        peeling: behind the previous layer and in front of the opaque depth."""
        s, st = e.structure, e.stages
        buffers = self._mesh(e.mesh)
        F = s.mesh.feature_size  # the structure's own, so a decimated copy draws alike
        curved = not st.plain_phong
        defines = {"CURVATURE": 1} if curved else {}
        if ink is not None:
            defines["HATCH"] = 1
        if own is not None:
            texture, defines["OWN_CHANNEL"] = own
            defines["OWN_TEST"] = 1
            if texture.samples > 1:  # depth peeling's other layers are multisampled alike
                defines["MULTISAMPLE"] = 1
        if peel is not None:
            defines["PEEL"] = 1
        prog = self.program("surface", **defines)
        self._set(prog, common)
        if peel is not None:
            self._set(prog, peel)
        if own is not None:
            texture.use(location=7)
            self._set(prog, {"own_depth": 7, "own_tolerance": 1e-4 * F})
        self._set(prog, {"line_color": s.line_color, "opacity": s.opacity * scale, "layer_mode": mode,
                         **self._shading_uniforms(s, st)})
        if ink is not None:
            ink.texture.use(location=2)
            self._set(prog, {"ink_tex": 2, "ink_depth_tolerance": 0.02 * F})
        self._cull(buffers)
        buffers.vao(prog, curved).render()

    def _shading_uniforms(self, s, st) -> dict:
        return {"color": s.color, "fade": st.fade, "T_P": st.T_P_eq11, "theta_c_p": st.theta_c_p,
                "feature_size": s.mesh.feature_size}

    def _deferred_fill(self, e, ink: _Ink, common, own: tuple, peel: dict | None = None,
                       within: tuple | None = None):
        """The fill of a structure whose preparation pass shaded its nearest layer (`_hatch(deferred=True)`),
        or with `peel` its part of one layer of depth peeling; only within its box on screen (and `within`).
        `own` (texture, channel): its own nearest surface, which gives a multisampled frame the samples."""
        ctx, s = self.ctx, e.structure
        texture, channel = own
        ms = texture.samples > 1
        defines = {**({"PEEL": 1} if peel is not None else {}), **({"MULTISAMPLE": 1, "OWN_CHANNEL": channel} if ms else {})}
        prog = self.program("deferred_fill", **defines)
        ink.shading.use(location=2)
        ink.texture.use(location=3)
        self._set(prog, {"projection": common["projection"], "shading_tex": 2, "ink_tex": 3,
                         "line_color": s.line_color, "opacity": s.opacity})
        if ms:
            texture.use(location=7)
            self._set(prog, {"own_depth": 7, "same_layer": 0.02 * s.mesh.feature_size})
        if peel is not None:
            self._set(prog, {**peel, "tie_offset": peel["structure_index"] * 2.0 ** -20})
        ctx.disable(ctx.CULL_FACE)
        ctx.scissor = intersection(e.box, within)
        self._fullscreen(prog)
        ctx.scissor = None

    def _fullscreen(self, prog):
        """One triangle over the whole target (fullscreen.glsl)."""
        if prog.glo not in self._fullscreen_vaos:
            self._fullscreen_vaos[prog.glo] = self.ctx.vertex_array(prog, [])
        self._fullscreen_vaos[prog.glo].render(vertices=3)

    def _hatch(self, e, common, hatch: _Hatch, ink: _Ink, camera, full_height: int, deferred: bool = False):
        """The preparation pass (smart seeds, screen-space k, O_h; with `deferred` the shading as well) and the
        line search of one structure, within its box on screen, into the ink of its group (cleared before)."""
        ctx, s, st, dist, footprint = self.ctx, e.structure, e.stages, e.distance, e.box
        buffers = self._mesh(e.mesh)
        F = s.mesh.feature_size  # the structure's own, so a decimated copy draws alike
        # cell size follows F and the camera distance in power-of-two steps (paper §3.4.5), so seeds keep
        # their size on screen while zooming and swim only when the level changes
        fit = F / math.sin(math.radians(camera.fov) / 2)
        x = math.log2(max(dist / fit, 1e-6))
        level = 2.0 ** math.ceil(x)
        # over the last part of a level the seeds fade to those of the next, twice as large, so a zoom never
        # switches the pattern at once
        blend = _level_blend(x)
        cell = HATCH["cell"] * F * level
        px_per_unit = full_height / (2 * (camera.distance if camera.orthographic else dist)
                                     * math.tan(math.radians(camera.fov) / 2))
        reach = HATCH["reach"] * cell * px_per_unit
        steps = 1 if s.hatching == "stipple" else int(min(max(round(reach), 2), TILE_MARGIN))
        coarse_steps = 2 if s.hatching == "stipple" else int(min(max(round(2 * reach), 2), TILE_MARGIN))

        fade = blend > 0
        fbo = ink.deferred_fbo(hatch, fade) if deferred else hatch.fbo(fade)
        fbo.use()
        # only the structure's box on screen: nothing outside it is read, since a line search started inside
        # stops at the first texel off the mesh, which the box's margin holds. Cleared whole, 3–4 float
        # targets per hatched structure were most of the liver's preparation passes (26 structures)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=footprint)
        ctx.enable_only(ctx.DEPTH_TEST)
        seeds = self.program("seeds", **({"DEFERRED": 1} if deferred else {}), **({"FADE": 1} if fade else {}))
        self._set(seeds, common)
        lo = s.mesh.bounds[0]
        self._set(seeds, {"bounds_lo": tuple(lo), "cell": cell,
                          "halo": s.halo, "beta": HATCH["beta"], "theta_c_h": st.theta_c_h,
                          **self._shading_uniforms(s, st)})
        self._cull(buffers)
        buffers.vao(seeds, True).render()
        ctx.disable(ctx.CULL_FACE)

        ink.fbo.use()
        ctx.disable(ctx.DEPTH_TEST)
        hatch.prep.use(location=0)
        hatch.flow.use(location=1)
        hatch.coarse.use(location=2)
        search = self.program("line_search", **({"COARSE": 1} if fade else {}))
        self._set(search, {"prep": 0, "flow": 1, "coarse": 2, "coarse_blend": blend,
                           "max_steps": steps, "coarse_steps": coarse_steps, "step_length": 1.0,
                           "tau_w": HATCH["tau_w"], "depth_jump": 0.1 * F})
        # a full-screen pass per structure, but only its box on screen can get ink: on the 26 structures of
        # the HuBMAP liver at Γ 3.5 the line searches took 73–79 ms a frame at 256² and 245–253 at 512²,
        # scissored 30–32 and 55–57
        ink.fbo.scissor = footprint
        self._fullscreen(search)
        ink.fbo.scissor = None

    def _own_depth(self, group, common, fbo):
        """The own nearest surface of each structure of a group (eye distance per sample, 0 off its footprint),
        in one texture: their boxes on screen lie apart."""
        ctx = self.ctx
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable_only(ctx.DEPTH_TEST)
        self._set(self.own_depth, common)
        for e in group:
            buffers = self._mesh(e.mesh)
            self._cull(buffers)
            buffers.vao(self.own_depth, False).render()
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)

    def _line_layer(self, lines, common, camera, target, owns, layer_code: int, coverage: bool):
        """Every line of the frame into the target's line layer, hidden by the opaque fills; the nearest line
        wins a sample. Returns (colour, depth) for `_composite_lines`."""
        colour, depth, fbo = target.line_layer()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        target.depth.use(location=4)
        for e in lines:
            self._lines(e, common, camera, fbo, target.samples, owns[e.name], layer_code, coverage, opaque_depth=4)
        target.draw.use()
        return colour, depth

    def _composite_lines(self, line_layer, fbo, target, peel: dict | None = None, split: tuple | None = None):
        """The line layer into `fbo` at its own depth, without writing depth: `split` ((texture, channel),
        behind, uniforms) keeps only the part behind a structure's nearest layer, or only the rest; `peel`
        one layer of depth peeling (the part behind the layer before)."""
        ctx = self.ctx
        colour, depth = line_layer
        fbo.depth_mask = False  # a Framebuffer's, applied by use(): the depth stays the fills'
        fbo.use()
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<="
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        colour.use(location=6)
        depth.use(location=7)
        defines = {**({"MULTISAMPLE": 1} if target.samples > 1 else {}), **({"PEEL": 1} if peel is not None else {})}
        if split is not None:
            (split_texture, defines["SPLIT_CHANNEL"]), behind, values = split
            defines["SPLIT"] = 1
            split_texture.use(location=1)
        prog = self.program("line_layer", **defines)
        self._set(prog, {"line_colour": 6, "line_depth": 7})
        if peel is not None:
            self._set(prog, peel)
        if split is not None:
            self._set(prog, {"split_depth": 1, "split_behind": behind, **values})
        self._fullscreen(prog)
        fbo.depth_mask = True
        fbo.use()

    def _lines(self, e, common, camera, fbo, samples: int, own, layer_code: int, coverage: bool = False,
               opaque_depth: int | None = None):
        """Contours, silhouettes and suggestive contours of one structure into `fbo`; its own nearest surface
        `own` (texture, channel) hides its back lines and tells the outline from the inside. `coverage` draws
        them in white at full opacity (for the layer images); `opaque_depth`, the texture unit of the opaque
        fills' depth, hides them where `fbo` has a depth buffer of its own (the line layer)."""
        s, st = e.structure, e.stages
        buffers = self._mesh(e.mesh)
        F = s.mesh.feature_size  # the structure's own, so a decimated copy draws alike
        width_F = LINE_WIDTH * F
        fbo.use()
        self.ctx.enable_only(self.ctx.DEPTH_TEST | self.ctx.BLEND)  # quads face either way: no culling
        texture, channel = own
        texture.use(location=0)
        defines = {"OWN_CHANNEL": channel, **({"MULTISAMPLE": 1} if samples > 1 else {}),
                   **({"OPAQUE_TEST": 1} if opaque_depth is not None else {})}
        prog = self.program("lines", **defines)
        self._set(prog, common)
        if opaque_depth is not None:
            self._set(prog, {"opaque_depth": opaque_depth})
        T_contour = max(st.T_S, st.T_C)
        self._set(prog, {
            "own_depth": 0, "width_F": width_F, "T_contour": T_contour, "T_S": st.T_S, "T_C": st.T_C,
            "T_SC": st.T_SC if st.suggestive else 0.0, "t_d_F2": st.t_d / F ** 2,
            "cos_theta_c": math.cos(st.theta_c_sc), "depth_bias": 0.5 * width_F,
            "depth_tolerance": 1e-4 * F, "hidden_margin": HIDDEN_MARGIN * F, "layer": layer_code,
            "line_color": (1.0, 1.0, 1.0) if coverage else s.line_color,
            "opacity": 1.0 if coverage else s.opacity,
        })
        buffers.curvature()
        vao, count = buffers.line_faces(prog, camera,
                                        (math.cos(st.theta_c_sc), st.t_d / F ** 2) if st.suggestive else None)
        if count:
            vao.render(vertices=count)

    def view_fields(self, mesh, camera) -> dict:
        """The view-dependent fields as the shaders compute them (fields.glsl), read back per vertex:
        {ndotl, kr_s, dwkr: (n,), k: (n, 3)} — for comparing the GLSL with `geometry.view_fields`."""
        import moderngl

        with self._lock:
            make_current(self.ctx)
            if not hasattr(self, "_capture"):
                self._capture = program(self.ctx, "capture_fields",
                                        varyings=("out_ndotl", "out_kr_s", "out_dwkr", "out_k"))
            b = self._mesh(mesh)
            prog = self._capture
            self._set(prog, {"eye_model": tuple(camera.eye), "toward_eye": tuple(camera.direction),
                             "orthographic": camera.orthographic})
            vao = self.ctx.vertex_array(prog, b._attributes(True), skip_errors=True)
            n = len(mesh.vertices)
            self._target(1, 1, 1).draw.use()  # Mesa wants a complete framebuffer even for transform feedback
            out = self.ctx.buffer(reserve=n * 6 * 4)
            vao.transform(out, moderngl.POINTS, vertices=n)
            data = np.frombuffer(out.read(), "f4").reshape(n, 6).astype(np.float64)
            vao.release()
            out.release()
        return {"ndotl": data[:, 0], "kr_s": data[:, 1], "dwkr": data[:, 2], "k": data[:, 3:6]}


def _still_to_peel(left: list, marks: np.ndarray) -> list:
    """Of the structures (index, item, box) drawn in a layer of depth peeling, those that marked samples
    still to peel (unpeeled.glsl: marks[index] = left, x0, y0, x1, y1), each with the box of those samples."""
    return [(i, item, (int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1)))
            for i, item, _ in left for marked, x0, y0, x1, y1 in [marks[i]] if marked]


def _union(a: tuple, b: tuple) -> tuple:
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    return x0, y0, max(a[0] + a[2], b[0] + b[2]) - x0, max(a[1] + a[3], b[1] + b[3]) - y0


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


def render(scene: Scene, width: int = 800, height: int = 600, transparent: bool = False, layers: bool = False):
    """Render `scene` to an (height, width, 4) uint8 RGBA array, row 0 at the top.

    transparent : leave the background at alpha 0 (straight, not premultiplied, colours).
    layers : also return a dict of per-stage (height, width) uint8 coverage images
        (silhouette, contours, suggestive, shading), as ``(image, layers)``.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"render needs a sline_widget.Scene, got {type(scene).__name__}")
    return get_renderer().frame(scene, width, height, transparent, layers=layers)
