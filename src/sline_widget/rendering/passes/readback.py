"""Images and values read back to the CPU apart from a frame: a structure set's depth image (for the SVG
export's visibility tests, `vector.py`) and the view-dependent fields as the shaders compute them (for comparing
the GLSL with `geometry.view_fields`). The id image of picking is picking.py's."""

from __future__ import annotations

import numpy as np

from ..context import gl_info
from ..programs import program
from ..resources import Gpu, release


def draw_depth(gpu: Gpu, structures, view: bytes, projection: bytes, width: int, height: int) -> np.ndarray:
    """(height, width) float32 eye distance of the nearest front-facing surface of `structures` (row 0 at the
    top), 0 where none lies: what the own-depth pass draws per structure, at the pixel centres. `view` and
    `projection` as the frame's uniforms (model positions relative to `gpu.origin`)."""
    info = gl_info()
    limit = min(int(info["max_renderbuffer_size"]), *(int(v) for v in info["max_viewport_dims"]))
    if max(width, height) > limit:
        raise ValueError(f"a depth image of {width} x {height} exceeds this GL's limit of {limit} pixels a side")
    ctx = gpu.ctx
    texture = ctx.texture((width, height), 1, dtype="f4")
    depth = ctx.depth_renderbuffer((width, height))
    fbo = ctx.framebuffer(texture, depth)
    try:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        prog = gpu.program("surface", OWN_DEPTH=1)
        gpu.set(prog, {"view": view, "projection": projection})
        for s in structures:
            buffers = gpu.mesh(s.mesh)
            gpu.cull(buffers)
            buffers.vao(prog, False).render()
        ctx.disable(ctx.CULL_FACE)
        out = np.frombuffer(fbo.read(components=1, dtype="f4", alignment=1), np.float32)
    finally:
        gpu.target(1, 1, 1).draw.use()  # not the framebuffer released next (Mesa wants a complete one bound)
        release(fbo)
    return out.reshape(height, width)[::-1].copy()


def capture_fields(gpu: Gpu, mesh, camera) -> dict:
    """The view-dependent fields as fields.glsl computes them, per vertex of `mesh` (transform feedback):
    {ndotl, kr_s, dwkr: (n,), k: (n, 3)}."""
    import moderngl

    ctx = gpu.ctx
    prog = gpu.captures.get("fields")
    if prog is None:
        prog = gpu.captures["fields"] = program(
            ctx, "capture_fields", varyings=("out_ndotl", "out_kr_s", "out_dwkr", "out_k")
        )
    gpu.origin = (0.0, 0.0, 0.0)
    b = gpu.mesh(mesh)
    eye = {"eye_model": tuple(camera.eye), "toward_eye": tuple(camera.direction), "orthographic": camera.orthographic}
    gpu.set(prog, eye)
    vao = ctx.vertex_array(prog, b._attributes(True), skip_errors=True)
    n = len(mesh.vertices)
    gpu.target(1, 1, 1).draw.use()  # Mesa wants a complete framebuffer even for transform feedback
    out = ctx.buffer(reserve=n * 6 * 4)
    try:
        vao.transform(out, moderngl.POINTS, vertices=n)
        data = np.frombuffer(out.read(), "f4").reshape(n, 6).astype(np.float64)
    finally:
        vao.release()
        out.release()
    return {"ndotl": data[:, 0], "kr_s": data[:, 1], "dwkr": data[:, 2], "k": data[:, 3:6]}
