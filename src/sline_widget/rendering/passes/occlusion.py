"""Hidden-line illustration (`Structure.occlusion`): the nearest surface of every structure that occludes, with
its occlusion, per sample, in one pass over them all before the fills. Every pass that draws colour then fades
what lies behind it toward the page (occlusion.glsl): at 1 a structure hides the lines and fills behind it as
a sheet of paper would, while its own surface and lines stay, so an atlas at Γ 1.5 reads as a line drawing of
its front instead of an x-ray of every contour behind."""

from __future__ import annotations

from . import OCCLUDER_UNIT, Tile


def occluder_depth(tile: Tile) -> None:
    """The occluders' nearest surface (eye distance, occlusion) into the target's occluder texture, left bound
    at `OCCLUDER_UNIT` for the rest of the frame."""
    gpu, ctx = tile.gpu, tile.ctx
    texture, fbo = tile.target.occluders()
    with gpu.timed("occluders"):
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        prog = gpu.program("surface", OCCLUDER=1)
        gpu.set(prog, tile.common)
        for e in tile.plan.occluders:
            gpu.set(prog, {"occlusion": e.structure.occlusion, "tie_depth": e.tie})
            buffers = tile.draw_buffers(e)
            gpu.cull(buffers)
            buffers.vao(prog, False).render()
        ctx.disable(ctx.CULL_FACE)
    texture.use(location=OCCLUDER_UNIT)
    tile.occluded = True
