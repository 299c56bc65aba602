"""The GPU side of a frame: meshes in buffers, the targets of each size, and `Gpu`, the helpers every pass uses.

Nothing here decides what a frame draws (plan.py) or how a pass draws it (passes/); this module only owns GL
objects, made on first use and released when their cache lets go of them.
"""

from __future__ import annotations

import contextlib
import time
import weakref
from collections import OrderedDict, defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import adjacency_indices, face_neighbours
from .programs import program

GPU_CACHE_BYTES = 1 << 30
# the targets kept between frames, newest first (a resizing widget leaves many sizes behind; on llvmpipe they are
# CPU memory): a target past this is released after its frame, unless the frame before drew at its size too, so
# an export of 2400 × 1800 (3.3 GB of targets for the HuBMAP liver with 4× MSAA) does not stay in memory, while
# a view dragged at a size that large keeps its own
TARGET_BYTES = 1 << 30


@dataclass(frozen=True)
class Colors:
    """A per-vertex colouring of the mesh a structure is drawn from: `key` names its content (the GPU keeps a
    buffer per key), `values()` gives the (n, 3) colours in 0–1 when a buffer is first made."""

    key: str
    values: Callable[[], np.ndarray]


def release(*fbos) -> None:
    """Release framebuffers and their attachments (each once, however many framebuffers share it)."""
    done = set()
    for fbo in dict.fromkeys(fbos):  # a single-sampled target draws into its resolve framebuffer
        for a in (*fbo.color_attachments, fbo.depth_attachment):
            if a is not None and a.glo not in done:
                done.add(a.glo)
                a.release()
        fbo.release()


def line_topology(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(the face across each edge, `face_neighbours`; GL's triangles with adjacency, six int32 indices a face)
    of a mesh, for its lines: made once, kept on the mesh."""
    if "line_topology" not in mesh._cache:
        neighbours = face_neighbours(mesh.faces)
        mesh._cache["line_topology"] = (neighbours, adjacency_indices(mesh.faces, neighbours).astype("i4"))
    return mesh._cache["line_topology"]


COLOR_BUFFERS = 4  # per-vertex colourings kept per mesh (structures sharing a mesh may colour it apart)


class MeshBuffers:
    """A mesh on the GPU: positions and normals always, the curvature fields when first needed, and a buffer
    per per-vertex colouring drawn with it (`Colors`). It holds the meshes of its content only weakly
    (`users`), so a mesh that nothing else holds frees its buffers."""

    def __init__(self, ctx, mesh, users: weakref.WeakSet, origin=(0.0, 0.0, 0.0)):
        self.ctx, self._users = ctx, users
        self.origin = tuple(origin)
        self.basic = ctx.buffer(self._basic_data(mesh))
        self.index = ctx.buffer(mesh.faces.astype("i4").tobytes())
        self.fields: Any = None
        self.colors: OrderedDict[str, Any] = OrderedDict()  # Colors.key → its buffer, newest last
        self.candidates: tuple[Any, dict] | None = None  # the faces the line pass looks at this frame, their VAOs
        self._candidates_for: tuple | None = None  # the view they were selected for (tiles and layers share it)
        self.fades: Any = None  # the candidates' suggestive-contour fades, a float each (a storage buffer)
        self._candidate_count = 0
        self.closed = mesh.is_closed
        self._vaos: dict = {}

    def _basic_data(self, mesh) -> bytes:
        # positions relative to the frame's origin, subtracted in double precision: in single precision a
        # mesh at 1e7 from the origin would keep under a unit of resolution
        positions = mesh.vertices - np.asarray(self.origin)
        return np.hstack([positions, mesh.vertex_normals]).astype("f4").tobytes()

    def move_to(self, origin) -> None:
        """Hold the positions relative to `origin` (the same buffer, so its VAOs stay valid)."""
        if tuple(origin) != self.origin:
            self.origin = tuple(origin)
            self.basic.write(self._basic_data(self.mesh))

    @property
    def mesh(self):
        return next(iter(self._users))

    @property
    def nbytes(self) -> int:
        extra = (self.fields.size if self.fields else 0) + (self.candidates[0].size if self.candidates else 0)
        extra += self.fades.size if self.fades is not None else 0
        extra += sum(b.size for b in self.colors.values())
        return self.basic.size + self.index.size + extra

    def _attributes(self, curvature: bool, colors: Colors | None = None) -> list:
        content: list[tuple] = [(self.basic, "3f 3f", "in_position", "in_normal")]
        if curvature:
            content.append((self.curvature(), "3f 2f 3f 4f", "in_field_normal", "in_curvature", "in_e1", "in_dcurv"))
        if colors is not None:
            content.append((self.color_buffer(colors), "3f", "in_color"))
        return content

    def vao(self, prog, curvature: bool, colors: Colors | None = None):
        """The VAO of `prog` over the mesh; with `colors`, its per-vertex colours as in_color (the programs
        compiled with VERTEX_COLOR)."""
        key = (prog.glo, curvature, None if colors is None else colors.key)
        if colors is not None and colors.key in self.colors:
            self.colors.move_to_end(colors.key)  # in use: the last to go
        if key not in self._vaos:
            # skip_errors: a variant may not use every attribute (the own-depth pass needs no normal)
            self._vaos[key] = self.ctx.vertex_array(
                prog, self._attributes(curvature, colors), self.index, skip_errors=True
            )
        return self._vaos[key]

    def color_buffer(self, colors: Colors):
        """The buffer of a per-vertex colouring, uploaded on first use; the oldest past `COLOR_BUFFERS` goes,
        with its VAOs."""
        if colors.key in self.colors:
            self.colors.move_to_end(colors.key)
            return self.colors[colors.key]
        data = np.ascontiguousarray(colors.values(), dtype="f4")
        if data.shape != (len(self.mesh.vertices), 3):
            raise ValueError(f"{data.shape[0]} vertex colours for a mesh of {len(self.mesh.vertices)} vertices")
        self.colors[colors.key] = self.ctx.buffer(data.tobytes())
        while len(self.colors) > COLOR_BUFFERS:
            old, buffer = self.colors.popitem(last=False)
            for key in [k for k in self._vaos if k[2] == old]:
                self._vaos.pop(key).release()
            buffer.release()
        return self.colors[colors.key]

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

    def line_faces(self, prog, key, keep: np.ndarray, fade: np.ndarray):
        """A VAO of triangles with adjacency over the faces `keep` selects (`passes.lines.select_lines`; the
        neighbours tell the mesh's own outline), its vertex count, and a storage buffer of their suggestive
        contours' fades (a float each). `key` names the view they were selected for: the tiles and layers of a
        frame upload them once."""
        if key == self._candidates_for and self.candidates is not None and prog.glo in self.candidates[1]:
            return self.candidates[1][prog.glo], self._candidate_count, self.fades
        faces = line_topology(self.mesh)[1][keep]
        fade = np.ascontiguousarray(fade, "f4")
        if self.fades is None or self.fades.size < max(fade.nbytes, 4):
            if self.fades is not None:
                self.fades.release()
            self.fades = self.ctx.buffer(reserve=max(fade.nbytes, 4), dynamic=True)
        if len(fade):
            self.fades.write(fade.tobytes())
        if self.candidates is None or self.candidates[0].size < max(faces.nbytes, 12):
            if self.candidates is not None:
                for obj in (*self.candidates[1].values(), self.candidates[0]):
                    obj.release()
            self.candidates = (self.ctx.buffer(reserve=max(faces.nbytes, 12), dynamic=True), {})
        buffer, vaos = self.candidates
        if len(faces):
            buffer.write(faces.tobytes())
        if prog.glo not in vaos:
            vaos[prog.glo] = self.ctx.vertex_array(prog, self._attributes(True), buffer, skip_errors=True)
        self._candidates_for, self._candidate_count = key, 6 * len(faces)
        return vaos[prog.glo], self._candidate_count, self.fades

    def release(self):
        for vao in self._vaos.values():
            vao.release()
        if self.candidates is not None:
            for obj in (*self.candidates[1].values(), self.candidates[0]):
                obj.release()
        for b in (self.basic, self.index, self.fields, self.fades, *self.colors.values()):
            if b is not None:
                b.release()


class Preparation:
    """The preparation textures of the line search, shared by every hatching group in turn."""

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


class Ink:
    """One hatching group's result, kept until its fills: R ink, G eye distance of the layer it belongs to;
    for the deferred fill also the shading of that layer, written by the preparation pass."""

    def __init__(self, ctx, size):
        self.ctx, self.size = ctx, size
        self.texture = ctx.texture(size, 2, dtype="f4")
        self.fbo = ctx.framebuffer([self.texture])
        self.shading = None
        self._deferred_fbos = {}
        self._search_fbo = None

    def search_fbo(self, preparation: Preparation):
        """The ink with the preparation pass's depth buffer: the line search runs only where a surface lies."""
        if self._search_fbo is None:
            self._search_fbo = self.ctx.framebuffer([self.texture], preparation.depth)
            self._search_fbo.depth_mask = False
        return self._search_fbo

    def deferred_fbo(self, preparation: Preparation, fade: bool):
        """The preparation targets with this group's shading texture after them."""
        if self.shading is None:
            self.shading = self.ctx.texture(self.size, 4, dtype="f2")
        if fade not in self._deferred_fbos:
            self._deferred_fbos[fade] = self.ctx.framebuffer(
                preparation.targets(fade) + [self.shading], preparation.depth
            )
        return self._deferred_fbos[fade]

    def release(self):
        release(self.fbo)
        for fbo in (*self._deferred_fbos.values(), self._search_fbo):  # their depth is the shared Preparation's
            if fbo is not None:
                fbo.release()
        if self.shading is not None:
            self.shading.release()


class Target:
    """The multisampled frame of one size, its resolve target, and the textures of the passes: the groups'
    own depth and ink, the line layer, the layers of depth peeling."""

    def __init__(self, ctx, width: int, height: int, samples: int):
        size = (width, height)
        self.ctx, self.size = ctx, size
        # one sample means a plain buffer: a 1-sample multisampled one cannot be read back
        samples = samples if samples > 1 else 0
        self.samples = samples
        self.preparation: Preparation | None = None
        self.inks: list[Ink] = []
        # a depth texture, so the translucent layers can discard what lies behind the opaque ones
        self.depth = ctx.depth_texture(size, samples=samples)
        self.draw = ctx.framebuffer(ctx.renderbuffer(size, 4, samples=samples), self.depth)
        self.resolve = ctx.framebuffer(ctx.renderbuffer(size, 4)) if samples > 1 else self.draw
        self.own_pages: list = []  # own-depth textures; the own-depth groups lie side by side in them
        self.own_depth_buffer = None
        self.peels: dict | None = None
        self.lines: tuple | None = None
        self.front_layer: tuple | None = None
        self.occluder_layer: tuple | None = None

    def own_page(self, i: int):
        """The i-th own-depth page: (texture, framebuffer). The pages share one depth buffer (each group's pass
        clears its part of it before drawing; at 2176 × 1800 × 4 samples each buffer is 63 MB)."""
        while len(self.own_pages) <= i:
            tex = self.ctx.texture(self.size, 1, dtype="f4", samples=self.samples)
            self.own_pages.append((tex, self.ctx.framebuffer(tex, self.scratch_depth())))
        return self.own_pages[i]

    def scratch_depth(self):
        """The depth buffer of the passes that keep the nearest surface of some structures in a texture (own
        depth, occluders): each clears it before drawing."""
        if self.own_depth_buffer is None:
            self.own_depth_buffer = self.ctx.depth_renderbuffer(self.size, samples=self.samples)
        return self.own_depth_buffer

    def occluders(self):
        """(texture, framebuffer) of the occluders' nearest surface per sample: eye distance, occlusion
        (passes/occlusion.py). It shares the own-depth pages' depth buffer."""
        if self.occluder_layer is None:
            tex = self.ctx.texture(self.size, 2, dtype="f4", samples=self.samples)
            self.occluder_layer = (tex, self.ctx.framebuffer(tex, self.scratch_depth()))
        return self.occluder_layer

    def front(self):
        """(texture, framebuffer) of the nearest translucent surface per sample (peeling.count_layers)."""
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
            self.peels = {
                "colour": colour,
                "depths": depths,
                "accum": accum,
                "fbos": [ctx.framebuffer(colour, d) for d in depths],
                "accum_fbo": ctx.framebuffer(accum),
            }
        return self.peels

    def hatch(self, i: int) -> tuple[Preparation, Ink]:
        """The shared preparation textures and the i-th hatching group's ink."""
        if self.preparation is None:
            self.preparation = Preparation(self.ctx, self.size)
        while len(self.inks) <= i:
            self.inks.append(Ink(self.ctx, self.size))
        return self.preparation, self.inks[i]

    def _own_framebuffers(self) -> set:
        """The framebuffers of the target's own textures (the preparation's and the inks' release themselves)."""
        fbos = {self.draw, self.resolve, *(fbo for _, fbo in self.own_pages)}
        if self.peels:
            fbos |= {*self.peels["fbos"], self.peels["accum_fbo"]}
        if self.lines:
            fbos.add(self.lines[2])
        if self.front_layer:
            fbos.add(self.front_layer[1])
        if self.occluder_layer:
            fbos.add(self.occluder_layer[1])
        return fbos

    def _framebuffers(self) -> set:
        """Every framebuffer made for the target; between them they hold all its textures and buffers."""
        fbos = self._own_framebuffers()
        if self.preparation:
            fbos |= set(self.preparation._fbos.values())
        for ink in self.inks:
            fbos |= {ink.fbo, *ink._deferred_fbos.values(), *([ink._search_fbo] if ink._search_fbo else [])}
        return fbos

    @property
    def nbytes(self) -> int:
        """The memory of its textures and buffers."""
        sizes = {}
        for fbo in self._framebuffers():
            for a in (*fbo.color_attachments, fbo.depth_attachment):
                if a is not None:
                    item = 4 if a.depth else a.components * int(a.dtype[1])
                    sizes[a.glo] = a.width * a.height * item * max(a.samples, 1)
        return sum(sizes.values())

    def release(self):
        for h in ([self.preparation] if self.preparation else []) + self.inks:
            h.release()
        release(*self._own_framebuffers())


class Gpu:
    """One context's GL objects and the helpers every pass uses: shader variants, uniforms written only when
    they change, mesh buffers and targets (cached), storage buffers, the full-screen triangle, pass timing."""

    def __init__(self, ctx):
        self.ctx = ctx
        self._programs: dict = {}
        self.captures: dict = {}  # transform-feedback programs (passes/readback.py), made on first use
        # the line selection's meshes concatenated (geometry.concatenate), by their digests, and its last
        # result by its key (passes/lines.py select_lines): a drag keeps the one, a frame's tiles the other
        self.line_parts: OrderedDict[tuple, Any] = OrderedDict()
        self.line_selection: tuple | None = None
        self._uniforms: dict = {}  # program → ({name: member}, {name: the value last written}), for `set`
        self._fullscreen_vaos: dict = {}  # program → its vertex-less VAO (fullscreen.glsl)
        self._storage: dict = {}  # name → a storage buffer (depth peeling's marks, the layer count)
        self._buffers: OrderedDict[str, MeshBuffers] = OrderedDict()
        self._users: dict[str, weakref.WeakSet] = {}  # mesh digest → the Mesh objects drawn from its buffers
        self._targets: OrderedDict[tuple, Target] = OrderedDict()
        self._drawn: set = set()  # the target sizes of the frame being drawn, and of the frame before
        self._drawn_before: set = set()
        self._parking = None  # a framebuffer to leave bound when targets go
        self.timing: dict | None = None  # {pass: ms} while `pass_times` is on
        self.origin = (0.0, 0.0, 0.0)  # the frame's model origin (`render_origin`): mesh positions are relative to it

    def program(self, name: str, **defines):
        """A shader variant, compiled once."""
        key = (name, tuple(sorted(defines.items())))
        if key not in self._programs:
            self._programs[key] = program(self.ctx, name, tuple((k, str(v)) for k, v in key[1]))
        return self._programs[key]

    def set(self, prog, values: dict):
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

    def cull(self, buffers: MeshBuffers):
        """Back faces are culled on closed meshes only (an open sheet shows both sides)."""
        if buffers.closed:
            self.ctx.enable(self.ctx.CULL_FACE)
        else:
            self.ctx.disable(self.ctx.CULL_FACE)

    def fullscreen(self, prog):
        """One triangle over the whole target (fullscreen.glsl)."""
        if prog.glo not in self._fullscreen_vaos:
            self._fullscreen_vaos[prog.glo] = self.ctx.vertex_array(prog, [])
        self._fullscreen_vaos[prog.glo].render(vertices=3)

    def storage(self, name: str, nbytes: int, binding: int):
        """A storage buffer of at least `nbytes`, bound at `binding`."""
        buf = self._storage.get(name)
        if buf is None or buf.size < nbytes:
            if buf is not None:
                buf.release()
            buf = self._storage[name] = self.ctx.buffer(reserve=max(nbytes, 256))
        buf.bind_to_storage_buffer(binding)
        return buf

    def release_storage(self, name: str) -> None:
        """Release the storage buffer `name` (`storage` makes a new one when next asked)."""
        buf = self._storage.pop(name, None)
        if buf is not None:
            buf.release()

    def mesh(self, mesh) -> MeshBuffers:
        """The buffers of `mesh` (of any mesh of the same content), uploaded on first use."""
        key = mesh.digest
        users = self._users.setdefault(key, weakref.WeakSet())
        users.add(mesh)
        if key in self._buffers:
            self._buffers.move_to_end(key)
            self._buffers[key].move_to(self.origin)
            return self._buffers[key]
        entry = MeshBuffers(self.ctx, mesh, users, self.origin)
        self._buffers[key] = entry
        while sum(b.nbytes for b in self._buffers.values()) > GPU_CACHE_BYTES and len(self._buffers) > 1:
            old, buffers = self._buffers.popitem(last=False)
            buffers.release()
            self._users.pop(old, None)
        return entry

    @property
    def meshes(self) -> int:
        """How many meshes have buffers on the GPU."""
        return len(self._buffers)

    def release_unused(self) -> None:
        """Release the buffers of meshes that no longer exist (a structure removed from every scene): the
        renderer calls it after each frame, on the thread whose context is current."""
        for key in [k for k in self._buffers if not self._users.get(k)]:
            self._buffers.pop(key).release()
            self._users.pop(key, None)

    def target(self, width: int, height: int, samples: int) -> Target:
        key = (width, height, samples)
        self._drawn.add(key)
        if key in self._targets:
            self._targets.move_to_end(key)
            return self._targets[key]
        self._targets[key] = Target(self.ctx, width, height, samples)
        return self._targets[key]

    def trim_targets(self) -> None:
        """After a frame: keep the targets, newest first, within `TARGET_BYTES`; one past it alone only while
        consecutive frames draw at its size."""
        if self._parking is None:  # made while the framebuffer bound last is still alive (see below)
            self._parking = self.ctx.framebuffer(self.ctx.renderbuffer((1, 1)))
        total, released = 0, False
        for key in reversed(list(self._targets)):
            nbytes = self._targets[key].nbytes
            if total + nbytes > TARGET_BYTES and not (key in self._drawn and key in self._drawn_before):
                self._targets.pop(key).release()
                released = True
            else:
                total += nbytes
        self._drawn_before, self._drawn = self._drawn, set()
        if released:
            # moderngl rebinds the framebuffer bound last whenever it makes one: that must not be a released one
            self._parking.use()

    @property
    def target_bytes(self) -> int:
        """The memory of the targets kept."""
        return sum(t.nbytes for t in self._targets.values())

    @contextlib.contextmanager
    def pass_times(self):
        self.timing = defaultdict(float)
        try:
            yield self.timing
        finally:
            self.timing = None

    @contextlib.contextmanager
    def timed(self, name: str):
        """Adds the time of the block to `timing[name]` while `pass_times` is on (between two glFinish)."""
        if self.timing is None:
            yield
            return
        self.ctx.finish()
        t = time.perf_counter()
        try:
            yield
        finally:
            self.ctx.finish()
            self.timing[name] += (time.perf_counter() - t) * 1e3
