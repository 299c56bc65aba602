"""Phong frame time of sline_widget (render + read-back) against PyVista/VTK off-screen, on the same machine.

    python benchmarks/phong.py            # 20k, 82k, 328k, 737k faces at 512² and 1024², 11 frames, 2 passes
    python benchmarks/phong.py --quick    # 20k and 82k faces at 512², 3 frames, 1 pass

Meshes: the fsaverage5 left pial surface (/work/shared/data/brain_cortex_fsaverage5/pial_left.gii.gz, 20480
faces, closed) with every triangle split n×n (each edge into n equal parts, shared edge points made once, so the
mesh stays closed and keeps its shape): n = 1, 2, 4, 6 → 20480, 81920, 327680, 737280 faces. (20480·n² has no
exact 100k/300k/800k; decimating to exact counts opened the surface, which would switch off back-face culling.)
Without the shared data an icosphere is used.

Ours: one warm-up frame (uploads), then `sw.render(scene, w, h)` per frame (4× MSAA) and
`get_renderer().frame(scene, w, h, samples=1)` (no AA; see the samples=1 note in the JSON), camera +1° azimuth
between frames.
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
import numpy as np
from _common import DATA, RESULTS, median, mesh_summary, metadata, table, write_json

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


def make_meshes(labels, splits=SPLITS):
    """The shared pial surface (or an icosphere) with every triangle split n×n, per label of `splits`."""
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
        n = splits[label]
        t = time.perf_counter()
        v, f = split_faces(base.vertices, base.faces, n)
        mesh = sw.Mesh.from_arrays(v, f, where=f"pial split {n}x{n}")
        out[label] = {"mesh": mesh, "n": n, "build_s": time.perf_counter() - t}
    return out, source


# -- ours ---------------------------------------------------------------------------------------------------
SINGLE_SAMPLE = {"bug": None, "workaround": None}


def _probe_frame(size: int):
    import sline_widget as sw
    from sline_widget.rendering import get_renderer

    r = get_renderer()
    scene = sw.Scene()
    scene.add((np.array([[-1.0, -1, 0], [1, -1, 0], [0, 1, 0]]), np.array([[0, 1, 2]])))
    _ = r.ctx.error  # reading it clears it
    img = r.frame(scene, size, size, samples=1)
    err = r.ctx.error
    return err, float((img[..., 3] == 255).mean())


def probe_single_sample() -> dict:
    """Does `frame(samples=1)` give a real image? It asked moderngl for samples=1 attachments, which are
    *multisampled* (1 sample): glReadPixels cannot read them (GL_INVALID_OPERATION, a black alpha-0 frame).
    If so, work around it here (not in src): this process's context maps samples=1 to 0 (not multisampled)."""
    from sline_widget.rendering import get_renderer

    err, opaque = _probe_frame(32)
    if err == "GL_NO_ERROR" and opaque == 1.0:
        return SINGLE_SAMPLE
    SINGLE_SAMPLE["bug"] = (
        f"Renderer.frame(samples=1) returns a black alpha-0 frame ({err} on the read: samples=1 "
        f"makes 1-sample multisampled renderbuffers; moderngl wants samples=0); "
        f"{opaque * 100:.0f}% opaque pixels where 100% expected"
    )
    ctx = get_renderer().ctx
    for name in ("renderbuffer", "depth_renderbuffer", "texture", "depth_texture"):
        orig = getattr(ctx, name)

        def patched(*a, _orig=orig, **kw):
            if kw.get("samples") == 1:
                kw["samples"] = 0
            return _orig(*a, **kw)

        setattr(ctx, name, patched)  # instance attribute: only this benchmark's context
    err, opaque = _probe_frame(33)  # a size not cached yet
    SINGLE_SAMPLE["workaround"] = "benchmark maps samples=1 to 0 in ctx.renderbuffer/depth_renderbuffer/texture: " + (
        "works"
        if err == "GL_NO_ERROR" and opaque == 1.0
        else f"did NOT help ({err}, {opaque * 100:.0f}% opaque): noAA times are invalid"
    )
    return SINGLE_SAMPLE


def shading_normals(mesh) -> np.ndarray:
    """The normals the renderer uploads."""
    return mesh.vertex_normals


def camera_of(scene) -> dict:
    c = scene.camera
    view = c.view_matrix()
    return {
        "position": c.eye.tolist(),
        "focal_point": list(c.target),
        "view_up": view[1, :3].tolist(),
        "view_angle": c.fov,
    }


def bench_ours(mesh, sizes, frames, samples_list):
    import sline_widget as sw
    from sline_widget.rendering import get_renderer

    renderer = get_renderer()
    results, cameras, images = {}, {}, {}
    for w, h in sizes:
        for samples in samples_list:
            scene = sw.Scene()
            scene.add((mesh.vertices, mesh.faces), name="pial")
            start = scene.camera.state()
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
    """Where one frame's time goes, by the public frame call plus stand-alone copies of its steps.

    whole frame: `frame(scene, w, h, samples)`. CPU setup: the `bounding_sphere` calls a frame makes (the
    scene's, then each structure's). MSAA resolve and read-back + flip: the same GL calls on framebuffers of the
    frame's size and samples. Draw = whole − the others. Same draw at 64²: `frame` at 64×64, whose time is the
    per-vertex and per-triangle work (llvmpipe runs the vertex stage and binning on the calling thread).
    """
    import sline_widget as sw
    from sline_widget.rendering import get_renderer
    from sline_widget.scene import bounding_sphere

    r = get_renderer()
    ctx = r.ctx
    scene = sw.Scene()
    scene.add((mesh.vertices, mesh.faces), name="pial")
    s = scene["pial"]

    def med(fn, n=repeat):
        ts = []
        for _ in range(n):
            scene.camera.orbit(1.0)
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        return median(ts)

    # first-frame work, on a fresh (uncleaned) copy so nothing is cached
    fresh = sw.Mesh.from_arrays(mesh.vertices, mesh.faces, clean=False)
    upload = {}
    t = time.perf_counter()
    normals = shading_normals(fresh)
    upload["normals_s"] = time.perf_counter() - t
    for name, fn in (("digest", lambda: fresh.digest), ("is_closed", lambda: fresh.is_closed)):
        t = time.perf_counter()
        fn()
        upload[name + "_s"] = time.perf_counter() - t
    try:
        from sline_widget.geometry import feature_size

        t = time.perf_counter()
        feature_size(fresh.vertices)
        upload["feature_size_s"] = time.perf_counter() - t
    except ImportError:
        pass
    t = time.perf_counter()
    data = np.hstack([fresh.vertices, normals]).astype("f4")
    vbo, ibo = ctx.buffer(data.tobytes()), ctx.buffer(fresh.faces.astype("i4").tobytes())
    ctx.finish()
    upload["buffers_s"] = time.perf_counter() - t
    vbo.release()
    ibo.release()

    r.frame(scene, w, h, samples=samples)  # warm
    whole = med(lambda: r.frame(scene, w, h, samples=samples))
    r.frame(scene, 64, 64, samples=samples)
    small = med(lambda: r.frame(scene, 64, 64, samples=samples))
    cpu = med(lambda: (bounding_sphere(scene), bounding_sphere(s), scene.camera.view_matrix()))

    ms = ctx.framebuffer(
        ctx.renderbuffer((w, h), 4, samples=samples if samples > 1 else 0),
        ctx.depth_renderbuffer((w, h), samples=samples if samples > 1 else 0),
    )
    single = ctx.framebuffer(ctx.renderbuffer((w, h), 4)) if samples > 1 else ms
    ms.use()
    ms.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
    ctx.finish()

    def resolve():
        ctx.copy_framebuffer(single, ms)
        ctx.finish()

    def read_flip():
        out = np.empty((h, w, 4), np.uint8)
        out[:] = np.frombuffer(single.read(components=4, alignment=1), np.uint8).reshape(h, w, 4)[::-1]

    res = med(resolve) if samples > 1 else 0.0
    rd = med(read_flip)
    for fbo in {ms, single}:
        for a in (*fbo.color_attachments, fbo.depth_attachment):
            if a is not None:
                a.release()
        fbo.release()
    return {
        "size": [w, h],
        "samples": samples,
        "closed_culled": bool(mesh.is_closed),
        "upload": upload,
        "whole_frame_s": whole,
        "cpu_setup_s": cpu,
        "resolve_s": res,
        "read_flip_s": rd,
        "draw_s": whole - cpu - res - rd,
        "frame_at_64px_s": small,
    }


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
        pl.add_mesh(
            poly,
            color=spec["color"],
            smooth_shading=True,
            ambient=lt["ambient"],
            diffuse=lt["diffuse"],
            specular=lt["specular"],
            specular_power=lt["shininess"],
            show_scalar_bar=False,
        )
        pl.render_window.SetMultiSamples(int(job["samples"]) if job["samples"] > 1 else 0)
        if not out.get("window"):
            out["window"] = pl.render_window.GetClassName()

        def set_camera(c, pl=pl):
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
        out["results"].append(
            {
                "label": job["label"],
                "size": w,
                "samples": job["samples"],
                "first_s": first,
                "times": times,
                "median_s": median(times),
            }
        )
    Path(spec["out"]).write_text(json.dumps(out))


def run_pyvista(jobs, light, color, tmp) -> dict:
    spec = {"jobs": jobs, "light": light, "color": color, "out": str(Path(tmp) / "pv_out.json")}
    spec_path = Path(tmp) / "pv_spec.json"
    spec_path.write_text(json.dumps(spec))
    env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow")
    proc = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--pyvista-worker", str(spec_path)],
        env=env,
        capture_output=True,
        text=True,
    )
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
    return {
        "silhouette_iou": float((fa & fb).sum() / max((fa | fb).sum(), 1)),
        "mean_abs_diff_on_surface": float(np.abs(a - b)[both].mean()) if both.any() else None,
        "mean_luma_ours": float(a[both].mean()) if both.any() else None,
        "mean_luma_pyvista": float(b[both].mean()) if both.any() else None,
    }


def save_pngs(ours: np.ndarray, theirs: np.ndarray) -> list[str]:
    from PIL import Image

    RESULTS.mkdir(parents=True, exist_ok=True)
    paths = [RESULTS / "phong_ours_512.png", RESULTS / "phong_pyvista_512.png", RESULTS / "phong_side_by_side_512.png"]
    Image.fromarray(ours[..., :3]).save(paths[0])
    Image.fromarray(theirs[..., :3]).save(paths[1])
    Image.fromarray(np.hstack([ours[..., :3], np.full((ours.shape[0], 8, 3), 128, np.uint8), theirs[..., :3]])).save(
        paths[2]
    )
    return [str(p) for p in paths]


# -- main ---------------------------------------------------------------------------------------------------
def _better(a: dict, b: dict) -> dict:
    """Of two passes of one row, the one with the lower median (a busy neighbour only ever slows a pass);
    every pass's median is kept."""
    best = dict(min(a, b, key=lambda r: r["median_s"]))
    best["pass_medians_s"] = a.get("pass_medians_s", [a["median_s"]]) + [b["median_s"]]
    best["first_s"] = a["first_s"]  # the first pass's: later passes find the mesh already on the GPU
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20k and 100k faces at 512², 3 frames")
    ap.add_argument("--frames", type=int, default=None, help="timed frames per row (default 11; quick 3)")
    ap.add_argument(
        "--passes",
        type=int,
        default=None,
        help="repeat the whole table and keep each row's lowest median (default 2; quick 1)",
    )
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
    passes = args.passes or (1 if args.quick else 2)
    t_start = time.perf_counter()
    probe_single_sample()
    if SINGLE_SAMPLE["bug"]:
        print(f"  note: {SINGLE_SAMPLE['bug']}\n        {SINGLE_SAMPLE['workaround']}", flush=True)
    meshes, source = make_meshes(labels)
    light, color = sw.Light().state(), None
    rows, jobs, saved = [], [], {}
    tmp = tempfile.mkdtemp(prefix="sline_phong_")
    ours_all, pv_rows, pv = {}, {}, {}
    for npass in range(passes):
        for label in labels:
            mesh = meshes[label]["mesh"]
            print(
                f"  pass {npass + 1}/{passes} ours: {label} = {len(mesh.faces)} faces "
                f"({len(mesh.vertices)} vertices, closed={mesh.is_closed})",
                flush=True,
            )
            res, cams, imgs = bench_ours(mesh, sizes, frames, (4, 1))
            prev = ours_all.get(label)
            ours_all[label] = res if prev is None else {k: _better(prev[k], res[k]) for k in res}
            npz = Path(tmp) / f"{label}.npz"
            np.savez(npz, vertices=mesh.vertices, faces=mesh.faces, normals=shading_normals(mesh))
            for w, _ in sizes:
                for samples in (4, 1):
                    save = None
                    if (
                        npass == 0
                        and w == 512
                        and samples == 4
                        and label == ("100k" if "100k" in labels else labels[0])
                    ):
                        save = str(Path(tmp) / "pv_512.npy")
                        saved = {"label": label, "ours": imgs[(512, 4)]}
                    jobs.append(
                        {
                            "label": label,
                            "npz": str(npz),
                            "size": [w, w],
                            "samples": samples,
                            "cameras": cams[w],
                            "save": save,
                        }
                    )
            if color is None:
                s = sw.Scene()
                s.add((mesh.vertices[:3], np.array([[0, 1, 2]])))
                color = list(next(iter(s)).color)
            # PyVista right after ours for the same mesh, so both see the same machine load
            if args.no_pyvista:
                pv = {"error": "skipped (--no-pyvista)"}
            elif "error" not in pv:
                print(f"  pass {npass + 1}/{passes} pyvista: {label} (child process)", flush=True)
                got = run_pyvista(jobs, light, color, tmp)
                pv.update({k: v for k, v in got.items() if k != "results"})
                for r in got.get("results", []):
                    key = (r["label"], r["size"], r["samples"])
                    pv_rows[key] = r if key not in pv_rows else _better(pv_rows[key], r)
            jobs = []

    image_check = None
    if saved and (Path(tmp) / "pv_512.npy").exists():
        theirs = np.load(Path(tmp) / "pv_512.npy")
        image_check = {
            "mesh": saved["label"],
            "files": save_pngs(saved["ours"], theirs),
            **compare_images(saved["ours"], theirs),
        }

    for label in labels:
        mesh = meshes[label]["mesh"]
        for w, _ in sizes:
            o4, o1 = ours_all[label][(w, 4)], ours_all[label][(w, 1)]
            p4, p1 = pv_rows.get((label, w, 4)), pv_rows.get((label, w, 1))
            rows.append(
                {
                    "mesh": label,
                    "faces": len(mesh.faces),
                    "vertices": len(mesh.vertices),
                    "size": w,
                    "ours_msaa4_ms": o4["median_s"] * 1e3,
                    "pv_msaa4_ms": p4 and p4["median_s"] * 1e3,
                    "ours_noaa_ms": o1["median_s"] * 1e3,
                    "pv_noaa_ms": p1 and p1["median_s"] * 1e3,
                    "ours_first_frame_ms": o4["first_s"] * 1e3,
                    "ours_msaa4_times_ms": [t * 1e3 for t in o4["times"]],
                    "ours_noaa_times_ms": [t * 1e3 for t in o1["times"]],
                    "pv_msaa4_times_ms": p4 and [t * 1e3 for t in p4["times"]],
                    "pv_noaa_times_ms": p1 and [t * 1e3 for t in p1["times"]],
                }
            )

    big = labels[-1]
    try:  # replays Renderer internals: a refactor of src may break it; the table above stays valid
        bd = [breakdown(meshes[big]["mesh"], *sizes[-1], samples=s, repeat=3 if args.quick else 5) for s in (4, 1)]
    except Exception as e:
        bd = {"error": f"{type(e).__name__}: {e}"}
    wall = time.perf_counter() - t_start

    meta = metadata()
    f1 = lambda x: "" if x is None else f"{x:.1f}"
    f2 = lambda x: "" if x is None else f"{x:.2f}"
    fmt = [
        {
            "mesh": r["mesh"],
            "faces": r["faces"],
            "size": f"{r['size']}²",
            "o4": f1(r["ours_msaa4_ms"]),
            "p4": f1(r["pv_msaa4_ms"]),
            "r4": f2(r["pv_msaa4_ms"] and r["ours_msaa4_ms"] / r["pv_msaa4_ms"]),
            "o1": f1(r["ours_noaa_ms"]),
            "p1": f1(r["pv_noaa_ms"]),
            "r1": f2(r["pv_noaa_ms"] and r["ours_noaa_ms"] / r["pv_noaa_ms"]),
            "ff": f1(r["ours_first_frame_ms"]),
        }
        for r in rows
    ]
    print(
        f"\nPhong frame (render + read-back), median of {frames} frames (+1° azimuth per frame), lowest of "
        f"{passes} pass(es); "
        f"ours: {meta['gl_renderer']}; PyVista {pv.get('pyvista', '?')}: {pv.get('gl', pv.get('error', '?'))}; "
        f"{meta['cpu_count']} CPUs; {meta['date']}"
    )
    print(f"mesh: {source}, split n×n")
    print(
        table(
            fmt,
            [
                ("mesh", "mesh"),
                ("faces", "faces"),
                ("size", "size"),
                ("o4", "ours MSAA4 ms"),
                ("p4", "PyVista MSAA4 ms"),
                ("r4", "ours/PV"),
                ("o1", "ours noAA ms"),
                ("p1", "PyVista noAA ms"),
                ("r1", "ours/PV"),
                ("ff", "ours 1st frame ms*"),
            ],
        )
    )
    print(
        "* first frame at that size in pass 1: mesh upload (normals, buffers) in each mesh's first row only, "
        "new framebuffers in every row"
    )
    if isinstance(bd, dict):
        print(f"\nbreakdown failed: {bd['error']}")
    else:
        print(
            f"\nwhere the time goes, ours, {big} ({len(meshes[big]['mesh'].faces)} faces) at {sizes[-1][0]}² (medians):"
        )
        print(
            table(
                [
                    {
                        "samples": b["samples"],
                        **{
                            k: f"{b[k + '_s'] * 1e3:.1f}"
                            for k in ("whole_frame", "cpu_setup", "draw", "resolve", "read_flip", "frame_at_64px")
                        },
                    }
                    for b in bd
                ],
                [
                    ("samples", "samples"),
                    ("whole_frame", "whole frame"),
                    ("cpu_setup", "CPU setup"),
                    ("draw", "clear+draw (rest)"),
                    ("resolve", "MSAA resolve"),
                    ("read_flip", "read-back+flip"),
                    ("frame_at_64px", "whole frame at 64²"),
                ],
            )
        )
        up = bd[0]["upload"]
        print("first-frame upload work: " + ", ".join(f"{k[:-2]} {v * 1e3:.0f} ms" for k, v in up.items()))
    if image_check:
        print(
            f"\nimage check ({image_check['mesh']}, 512², MSAA4): silhouette IoU {image_check['silhouette_iou']:.3f}, "
            f"mean |diff| on surface {image_check['mean_abs_diff_on_surface']:.1f}/255, "
            f"mean level ours {image_check['mean_luma_ours']:.0f} vs PyVista {image_check['mean_luma_pyvista']:.0f}; "
            f"{', '.join(image_check['files'])}"
        )
    elif "error" in pv:
        print(f"\nPyVista: {pv['error']}")
    print(f"wall {wall:.0f} s")
    out = write_json(
        "phong",
        {
            "benchmark": "phong",
            "quick": args.quick,
            "frames": frames,
            "passes": passes,
            **meta,
            "pyvista": {k: v for k, v in pv.items() if k != "results"},
            "mesh_source": source,
            "meshes": mesh_summary(meshes),
            "material": {"color": color, **light},
            "results": rows,
            "breakdown": bd,
            "image_check": image_check,
            "notes": [
                "PyVista runs in a child process: in one process a VTK EGL render leaves no current EGL context "
                "(and, when sline_widget's context was made first, terminates its display), after which "
                "sw.render silently returns background-only frames.",
                *([SINGLE_SAMPLE["bug"], SINGLE_SAMPLE["workaround"]] if SINGLE_SAMPLE["bug"] else []),
                "ours culls back faces of closed meshes; PyVista draws both sides (VTK default).",
            ],
            "wall_s": wall,
        },
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
