"""Phong frame time of sline_widget (render + read-back) against PyVista/VTK off-screen, on the same machine.

    python benchmarks/phong.py            # 20k, 82k, 328k, 737k faces at 512² and 1024², 11 frames each
    python benchmarks/phong.py --quick    # 20k and 82k faces at 512², 3 frames

Meshes: the fsaverage5 left pial surface (/work/shared/data/brain_cortex_fsaverage5/pial_left.gii.gz, 20480
faces, closed) with every triangle split n×n (each edge into n equal parts, shared edge points made once, so the
mesh stays closed and keeps its shape): n = 1, 2, 4, 6 → 20480, 81920, 327680, 737280 faces. (20480·n² has no
exact 100k/300k/800k; decimating to exact counts opened the surface, which would switch off back-face culling.)
Without the shared data an icosphere is used.

Ours: one warm-up frame (uploads), then `sw.render(scene, w, h)` per frame (4× MSAA) and
`get_renderer().frame(scene, w, h, samples=1)` (no AA), camera +1° azimuth between frames.
PyVista: `Plotter(off_screen=True)` on vtkEGLRenderWindow, same mesh and vertex normals, smooth shading, one
headlight, same material (ambient/diffuse/specular/shininess), same camera (eye, focal point, view up, view angle),
`render_window.SetMultiSamples(4 or 0)`; per frame set the camera, `pl.render()` + `pl.screenshot(return_img=True)`.
PyVista runs in a child process: a VTK EGL render window in the same process leaves sline_widget's EGL context
unusable (see the report in results/phong.json, "notes").

Writes benchmarks/results/phong.json and phong_{ours,pyvista,side_by_side}_512.png.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import DATA, RESULTS, median, metadata, table, write_json  # noqa: E402

import numpy as np  # noqa: E402

PIAL = DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz"
SPLITS = {"20k": 1, "100k": 2, "300k": 4, "800k": 6}  # label → n (faces = 20480·n²)


# -- meshes -----------------------------------------------------------------------------------------------
def split_faces(vertices: np.ndarray, faces: np.ndarray, n: int):
    """Split every triangle into n² by dividing each edge into n; points on shared edges are made once.

    A grid point of face (a, b, c) is (k·a + i·b + j·c)/n with i + j + k = n; it is keyed by its (vertex, weight)
    pairs sorted by vertex id, so neighbouring faces produce the same key for the same edge point.
    """
    if n == 1:
        return vertices, faces
    ij = [(i, j) for j in range(n + 1) for i in range(n + 1 - j)]
    slot = {p: s for s, p in enumerate(ij)}
    w = np.array([(n - i - j, i, j) for i, j in ij])  # weights of (a, b, c), (G, 3)
    tris = []
    for i, j in ij:
        if i + j < n:
            tris.append((slot[i, j], slot[i + 1, j], slot[i, j + 1]))
        if i + j < n - 1:
            tris.append((slot[i + 1, j], slot[i + 1, j + 1], slot[i, j + 1]))
    tris = np.array(tris)
    m, g = len(faces), len(ij)
    ids = np.broadcast_to(faces[:, None, :].astype(np.int64), (m, g, 3)).copy()
    wts = np.broadcast_to(w[None], (m, g, 3)).copy()
    ids[wts == 0] = -1
    order = np.argsort(ids, axis=2, kind="stable")
    ids, wts = np.take_along_axis(ids, order, 2), np.take_along_axis(wts, order, 2)
    keys = np.concatenate([ids, wts], axis=2).reshape(m * g, 6)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    uid, uw = uniq[:, :3], uniq[:, 3:].astype(np.float64)
    pts = (vertices[np.maximum(uid, 0)] * uw[..., None]).sum(axis=1) / n
    grid = inverse.reshape(m, g)
    new_faces = grid[:, tris].reshape(-1, 3)
    return pts, new_faces


def make_meshes(labels):
    import sline_widget as sw
    from sline_widget.io import load

    if PIAL.exists():
        base = load(PIAL)[0].mesh
        source = f"{PIAL} (fsaverage5 left pial, {len(base.faces)} faces)"
    else:
        import trimesh

        ico = trimesh.creation.icosphere(5)  # 20480 faces
        base = sw.Mesh.from_arrays(ico.vertices, ico.faces)
        source = "trimesh icosphere(5), 20480 faces (shared data absent)"
    out = {}
    for label in labels:
        n = SPLITS[label]
        t = time.perf_counter()
        v, f = split_faces(base.vertices, base.faces, n)
        mesh = sw.Mesh.from_arrays(v, f, where=f"pial split {n}x{n}")
        out[label] = {"mesh": mesh, "n": n, "build_s": time.perf_counter() - t}
    return out, source


# -- ours ---------------------------------------------------------------------------------------------------
SINGLE_SAMPLE = {"bug": None}


def probe_single_sample() -> dict:
    """Does `frame(samples=1)` give a real image? (It asked moderngl for a 1-sample *multisampled*
    renderbuffer, which glReadPixels cannot read: GL_INVALID_OPERATION and a black, alpha-0 frame.)"""
    import sline_widget as sw
    from sline_widget.render import get_renderer

    r = get_renderer()
    scene = sw.Scene()
    scene.add((np.array([[-1.0, -1, 0], [1, -1, 0], [0, 1, 0]]), np.array([[0, 1, 2]])))
    r.ctx.error  # clear
    img = r.frame(scene, 32, 32, samples=1)
    err = r.ctx.error
    broken = err != "GL_NO_ERROR" or not (img[..., 3] == 255).all()
    SINGLE_SAMPLE["bug"] = (f"frame(samples=1) is broken ({err}, {int((img[..., 3] == 255).mean() * 100)}% opaque "
                            "pixels, background white expected): timed with a benchmark-side workaround "
                            "(single-sample attachments put into Renderer._targets)") if broken else None
    return SINGLE_SAMPLE


def single_sample_target(renderer, w, h):
    """The workaround: non-multisampled attachments (samples=0 in moderngl) under the (w, h, 1) key."""
    if not SINGLE_SAMPLE["bug"] or (w, h, 1) in renderer._targets:
        return
    ctx = renderer.ctx
    fbo = ctx.framebuffer(ctx.renderbuffer((w, h), 4), ctx.depth_renderbuffer((w, h)))
    renderer._targets[(w, h, 1)] = (fbo, fbo)


def camera_of(scene) -> dict:
    c = scene.camera
    view = c.view_matrix()
    return {"position": c.eye.tolist(), "focal_point": list(c.target), "view_up": view[1, :3].tolist(),
            "view_angle": c.fov}


def bench_ours(mesh, sizes, frames, samples_list):
    import sline_widget as sw
    from sline_widget.render import get_renderer

    renderer = get_renderer()
    results, cameras, images = {}, {}, {}
    for w, h in sizes:
        for samples in samples_list:
            scene = sw.Scene()
            scene.add((mesh.vertices, mesh.faces), name="pial")
            start = scene.camera.state()
            if samples == 1:
                single_sample_target(renderer, w, h)
            t = time.perf_counter()
            img = renderer.frame(scene, w, h, samples=samples) if samples != 4 else sw.render(scene, w, h)
            first = time.perf_counter() - t
            images[(w, samples)] = img
            cams, times = [], []
            for _ in range(frames):
                scene.camera.orbit(1.0)
                cams.append(camera_of(scene))
                t = time.perf_counter()
                if samples == 4:
                    sw.render(scene, w, h)
                else:
                    renderer.frame(scene, w, h, samples=samples)
                times.append(time.perf_counter() - t)
            scene.camera.set(**start)
            cameras[w] = {"start": camera_of(scene), "frames": cams}
            results[(w, samples)] = {"first_s": first, "times": times, "median_s": median(times)}
    return results, cameras, images


def breakdown(mesh, w, h, samples, repeat=5) -> dict:
    """Where one frame's time goes, by replaying Renderer._draw's steps with glFinish between them."""
    import sline_widget as sw
    from sline_widget.render import get_renderer
    from sline_widget.scene import bounding_sphere

    r = get_renderer()
    ctx = r.ctx
    scene = sw.Scene()
    scene.add((mesh.vertices, mesh.faces), name="pial")
    s = scene["pial"]
    # upload (what the warm-up frame pays): normals, interleave, buffers
    fresh = sw.Mesh.from_arrays(mesh.vertices, mesh.faces, clean=False)
    t0 = time.perf_counter()
    fresh.vertex_normals
    t1 = time.perf_counter()
    fresh.digest
    t2 = time.perf_counter()
    fresh.is_closed
    t3 = time.perf_counter()
    data = np.hstack([fresh.vertices, fresh.vertex_normals]).astype("f4")
    vbo = ctx.buffer(data.tobytes())
    ibo = ctx.buffer(fresh.faces.astype("i4").tobytes())
    ctx.finish()
    t4 = time.perf_counter()
    vbo.release()
    ibo.release()
    upload = {"vertex_normals_s": t1 - t0, "digest_s": t2 - t1, "is_closed_s": t3 - t2, "buffers_s": t4 - t3}

    if samples == 1:
        single_sample_target(r, w, h)
    r.frame(scene, w, h, samples=samples)  # warm
    vao, _, _, closed = r._mesh_buffers(s.mesh)
    draw, resolve = r._target(w, h, samples)
    steps = {k: [] for k in ("cpu_setup", "clear_draw", "resolve", "read", "flip_copy", "whole_frame")}
    for _ in range(repeat):
        scene.camera.orbit(1.0)
        t = time.perf_counter()
        bounding_sphere(scene)
        bounding_sphere(s)
        scene.camera.view_matrix()
        steps["cpu_setup"].append(time.perf_counter() - t)
        # state as Renderer._draw sets it (matrices from the last real frame are fine for timing)
        draw.use()
        ctx.finish()
        t = time.perf_counter()
        draw.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND | (ctx.CULL_FACE if closed else 0))
        vao.render()
        ctx.finish()
        steps["clear_draw"].append(time.perf_counter() - t)
        t = time.perf_counter()
        if resolve is not draw:
            ctx.copy_framebuffer(resolve, draw)
            ctx.finish()
        steps["resolve"].append(time.perf_counter() - t)
        t = time.perf_counter()
        raw = resolve.read(components=4, alignment=1)
        steps["read"].append(time.perf_counter() - t)
        t = time.perf_counter()
        out = np.empty((h, w, 4), np.uint8)
        out[:] = np.frombuffer(raw, np.uint8).reshape(h, w, 4)[::-1]
        steps["flip_copy"].append(time.perf_counter() - t)
        ctx.disable(ctx.CULL_FACE)
        t = time.perf_counter()
        r.frame(scene, w, h, samples=samples)
        steps["whole_frame"].append(time.perf_counter() - t)
    # the same draw into a 64² target: what is left is per-vertex/per-triangle work (llvmpipe runs the
    # vertex stage and binning on the calling thread), not per-pixel work
    if samples == 1:
        single_sample_target(r, 64, 64)
    r.frame(scene, 64, 64, samples=samples)
    small, _ = r._target(64, 64, samples)
    geo = []
    for _ in range(repeat):
        small.use()
        ctx.finish()
        t = time.perf_counter()
        small.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND | (ctx.CULL_FACE if closed else 0))
        vao.render()
        ctx.finish()
        geo.append(time.perf_counter() - t)
    ctx.disable(ctx.CULL_FACE)
    steps["draw_at_64px"] = geo
    return {"size": [w, h], "samples": samples, "closed_culled": bool(closed), "upload": upload,
            **{k + "_s": median(v) for k, v in steps.items()}}


# -- PyVista (child process) --------------------------------------------------------------------------------
def pyvista_worker(spec_path: str) -> None:
    os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
    import pyvista as pv

    spec = json.loads(Path(spec_path).read_text())
    out = {"pyvista": pv.__version__, "results": []}
    try:
        out["gl"] = pv.GPUInfo().renderer
    except Exception as e:
        out["gl"] = f"? ({type(e).__name__})"
    for job in spec["jobs"]:
        arrays = np.load(job["npz"])
        poly = pv.PolyData.from_regular_faces(arrays["vertices"], arrays["faces"])
        poly.point_data["Normals"] = arrays["normals"]
        poly.point_data.active_normals_name = "Normals"
        w, h = job["size"]
        pl = pv.Plotter(off_screen=True, window_size=(w, h), lighting="none")
        pl.background_color = "white"
        pl.remove_all_lights()
        pl.add_light(pv.Light(light_type="headlight"))
        lt = spec["light"]
        pl.add_mesh(poly, color=spec["color"], smooth_shading=True, ambient=lt["ambient"], diffuse=lt["diffuse"],
                    specular=lt["specular"], specular_power=lt["shininess"], show_scalar_bar=False)
        pl.render_window.SetMultiSamples(int(job["samples"]) if job["samples"] > 1 else 0)
        if not out.get("window"):
            out["window"] = pl.render_window.GetClassName()

        def set_camera(c):
            cam = pl.camera
            cam.position, cam.focal_point, cam.up = c["position"], c["focal_point"], c["view_up"]
            cam.view_angle = c["view_angle"]
            pl.renderer.ResetCameraClippingRange()

        set_camera(job["cameras"]["start"])
        t = time.perf_counter()
        pl.render()
        img = pl.screenshot(return_img=True)
        first = time.perf_counter() - t
        if job.get("save"):
            np.save(job["save"], img)
        times = []
        for c in job["cameras"]["frames"]:
            t = time.perf_counter()
            set_camera(c)
            pl.render()
            pl.screenshot(return_img=True)
            times.append(time.perf_counter() - t)
        pl.close()
        out["results"].append({"label": job["label"], "size": w, "samples": job["samples"], "first_s": first,
                               "times": times, "median_s": median(times)})
    Path(spec["out"]).write_text(json.dumps(out))


def run_pyvista(jobs, light, color, tmp) -> dict:
    spec = {"jobs": jobs, "light": light, "color": color, "out": str(Path(tmp) / "pv_out.json")}
    spec_path = Path(tmp) / "pv_spec.json"
    spec_path.write_text(json.dumps(spec))
    env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow")
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--pyvista-worker", str(spec_path)],
                          env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout)[-1500:]
        return {"error": f"PyVista worker failed (rc {proc.returncode}): {tail}"}
    return json.loads(Path(spec["out"]).read_text())


# -- images -------------------------------------------------------------------------------------------------
def compare_images(ours: np.ndarray, theirs: np.ndarray) -> dict:
    a = ours[..., :3].astype(np.int16)
    b = theirs[..., :3].astype(np.int16)
    fa, fb = (a < 250).any(axis=2), (b < 250).any(axis=2)  # not the white background
    both = fa & fb
    return {"silhouette_iou": float((fa & fb).sum() / max((fa | fb).sum(), 1)),
            "mean_abs_diff_on_surface": float(np.abs(a - b)[both].mean()) if both.any() else None,
            "mean_luma_ours": float(a[both].mean()) if both.any() else None,
            "mean_luma_pyvista": float(b[both].mean()) if both.any() else None}


def save_pngs(ours: np.ndarray, theirs: np.ndarray) -> list[str]:
    from PIL import Image

    RESULTS.mkdir(parents=True, exist_ok=True)
    paths = [RESULTS / "phong_ours_512.png", RESULTS / "phong_pyvista_512.png", RESULTS / "phong_side_by_side_512.png"]
    Image.fromarray(ours[..., :3]).save(paths[0])
    Image.fromarray(theirs[..., :3]).save(paths[1])
    Image.fromarray(np.hstack([ours[..., :3], np.full((ours.shape[0], 8, 3), 128, np.uint8), theirs[..., :3]])).save(paths[2])
    return [str(p) for p in paths]


# -- main ---------------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20k and 100k faces at 512², 3 frames")
    ap.add_argument("--frames", type=int, default=None, help="timed frames per row (default 11; quick 3)")
    ap.add_argument("--no-pyvista", action="store_true")
    ap.add_argument("--pyvista-worker", metavar="SPEC", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.pyvista_worker:
        pyvista_worker(args.pyvista_worker)
        return 0

    import sline_widget as sw

    labels = ["20k", "100k"] if args.quick else list(SPLITS)
    sizes = [(512, 512)] if args.quick else [(512, 512), (1024, 1024)]
    frames = args.frames or (3 if args.quick else 11)
    t_start = time.perf_counter()
    probe_single_sample()
    if SINGLE_SAMPLE["bug"]:
        print("  note: " + SINGLE_SAMPLE["bug"], flush=True)
    meshes, source = make_meshes(labels)
    light, color = sw.Light().state(), None
    rows, jobs, saved = [], [], {}
    tmp = tempfile.mkdtemp(prefix="sline_phong_")
    ours_all, pv_rows, pv = {}, {}, {}
    for label in labels:
        mesh = meshes[label]["mesh"]
        print(f"  ours: {label} = {len(mesh.faces)} faces ({len(mesh.vertices)} vertices, closed={mesh.is_closed})",
              flush=True)
        res, cams, imgs = bench_ours(mesh, sizes, frames, (4, 1))
        ours_all[label] = res
        npz = Path(tmp) / f"{label}.npz"
        np.savez(npz, vertices=mesh.vertices, faces=mesh.faces, normals=mesh.vertex_normals)
        for w, _ in sizes:
            for samples in (4, 1):
                save = None
                if w == 512 and samples == 4 and label == ("100k" if "100k" in labels else labels[0]):
                    save = str(Path(tmp) / "pv_512.npy")
                    saved = {"label": label, "ours": imgs[(512, 4)]}
                jobs.append({"label": label, "npz": str(npz), "size": [w, w], "samples": samples,
                             "cameras": cams[w], "save": save})
        if color is None:
            s = sw.Scene()
            s.add((mesh.vertices[:3], np.array([[0, 1, 2]])))
            color = list(next(iter(s)).color)
        # PyVista right after ours for the same mesh, so both see the same machine load
        if args.no_pyvista:
            pv = {"error": "skipped (--no-pyvista)"}
        elif "error" not in pv:
            print(f"  pyvista: {label} (child process)", flush=True)
            got = run_pyvista(jobs, light, color, tmp)
            pv.update({k: v for k, v in got.items() if k != "results"})
            pv_rows.update({(r["label"], r["size"], r["samples"]): r for r in got.get("results", [])})
        jobs = []

    image_check = None
    if saved and (Path(tmp) / "pv_512.npy").exists():
        theirs = np.load(Path(tmp) / "pv_512.npy")
        image_check = {"mesh": saved["label"], "files": save_pngs(saved["ours"], theirs),
                       **compare_images(saved["ours"], theirs)}

    for label in labels:
        mesh = meshes[label]["mesh"]
        for w, _ in sizes:
            o4, o1 = ours_all[label][(w, 4)], ours_all[label][(w, 1)]
            p4, p1 = pv_rows.get((label, w, 4)), pv_rows.get((label, w, 1))
            rows.append({"mesh": label, "faces": len(mesh.faces), "vertices": len(mesh.vertices), "size": w,
                         "ours_msaa4_ms": o4["median_s"] * 1e3, "pv_msaa4_ms": p4 and p4["median_s"] * 1e3,
                         "ours_noaa_ms": o1["median_s"] * 1e3, "pv_noaa_ms": p1 and p1["median_s"] * 1e3,
                         "ours_first_frame_ms": o4["first_s"] * 1e3,
                         "ours_msaa4_times_ms": [t * 1e3 for t in o4["times"]],
                         "ours_noaa_times_ms": [t * 1e3 for t in o1["times"]],
                         "pv_msaa4_times_ms": p4 and [t * 1e3 for t in p4["times"]],
                         "pv_noaa_times_ms": p1 and [t * 1e3 for t in p1["times"]]})

    big = labels[-1]
    bd = [breakdown(meshes[big]["mesh"], *sizes[-1], samples=s, repeat=3 if args.quick else 5) for s in (4, 1)]
    wall = time.perf_counter() - t_start

    meta = metadata()
    f1 = lambda x: "" if x is None else f"{x:.1f}"  # noqa: E731
    f2 = lambda x: "" if x is None else f"{x:.2f}"  # noqa: E731
    fmt = [{"mesh": r["mesh"], "faces": r["faces"], "size": f"{r['size']}²",
            "o4": f1(r["ours_msaa4_ms"]), "p4": f1(r["pv_msaa4_ms"]),
            "r4": f2(r["pv_msaa4_ms"] and r["ours_msaa4_ms"] / r["pv_msaa4_ms"]),
            "o1": f1(r["ours_noaa_ms"]), "p1": f1(r["pv_noaa_ms"]),
            "r1": f2(r["pv_noaa_ms"] and r["ours_noaa_ms"] / r["pv_noaa_ms"]),
            "ff": f1(r["ours_first_frame_ms"])} for r in rows]
    print(f"\nPhong frame (render + read-back), median of {frames} frames, +1° azimuth per frame; "
          f"ours: {meta['gl_renderer']}; PyVista {pv.get('pyvista', '?')}: {pv.get('gl', pv.get('error', '?'))}; "
          f"{meta['cpu_count']} CPUs; {meta['date']}")
    print(f"mesh: {source}, split n×n")
    print(table(fmt, [("mesh", "mesh"), ("faces", "faces"), ("size", "size"), ("o4", "ours MSAA4 ms"),
                      ("p4", "PyVista MSAA4 ms"), ("r4", "ours/PV"), ("o1", "ours noAA ms"),
                      ("p1", "PyVista noAA ms"), ("r1", "ours/PV"), ("ff", "ours 1st frame ms")]))
    print(f"\nwhere the time goes, ours, {big} ({len(meshes[big]['mesh'].faces)} faces) at {sizes[-1][0]}² "
          f"(medians, glFinish between steps):")
    print(table([{"samples": b["samples"], **{k: f"{b[k + '_s'] * 1e3:.1f}" for k in
                  ("cpu_setup", "clear_draw", "draw_at_64px", "resolve", "read", "flip_copy", "whole_frame")}}
                  for b in bd],
                [("samples", "samples"), ("cpu_setup", "CPU setup"), ("clear_draw", "clear+draw"),
                 ("draw_at_64px", "same draw at 64²"), ("resolve", "MSAA resolve"), ("read", "read-back"), ("flip_copy", "flip+copy"),
                 ("whole_frame", "whole frame")]))
    up = bd[0]["upload"]
    print("first-frame upload work: " + ", ".join(f"{k[:-2]} {v * 1e3:.0f} ms" for k, v in up.items()))
    if image_check:
        print(f"\nimage check ({image_check['mesh']}, 512², MSAA4): silhouette IoU {image_check['silhouette_iou']:.3f}, "
              f"mean |diff| on surface {image_check['mean_abs_diff_on_surface']:.1f}/255, "
              f"mean level ours {image_check['mean_luma_ours']:.0f} vs PyVista {image_check['mean_luma_pyvista']:.0f}; "
              f"{', '.join(image_check['files'])}")
    elif "error" in pv:
        print(f"\nPyVista: {pv['error']}")
    print(f"wall {wall:.0f} s")
    out = write_json("phong", {
        "benchmark": "phong", "quick": args.quick, "frames": frames, **meta,
        "pyvista": {k: v for k, v in pv.items() if k != "results"},
        "mesh_source": source, "meshes": {k: {"n": v["n"], "faces": len(v["mesh"].faces),
                                              "vertices": len(v["mesh"].vertices), "closed": v["mesh"].is_closed,
                                              "build_s": v["build_s"]} for k, v in meshes.items()},
        "material": {"color": color, **light}, "results": rows, "breakdown": bd, "image_check": image_check,
        "notes": ["PyVista runs in a child process: in one process a VTK EGL render leaves no current EGL context "
                  "(and, when sline_widget's context was made first, terminates its display), after which "
                  "sw.render silently returns background-only frames.",
                  *([SINGLE_SAMPLE["bug"]] if SINGLE_SAMPLE["bug"] else []),
                  "ours culls back faces of closed meshes; PyVista draws both sides (VTK default)."],
        "wall_s": wall})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
