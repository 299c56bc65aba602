"""What a structure costs: one mesh cut into pieces against the uncut mesh, atlases against their faces merged.

    python benchmarks/structures.py            # tiles and atlases, 512², samples 1 and 4 (~8 min)
    python benchmarks/structures.py --quick    # tiles only, 3 rounds (~2 min)
    python benchmarks/structures.py --passes   # also the per-pass split (Renderer.pass_times) of the last round
    python benchmarks/structures.py --pyvista  # the liver's still frame against PyVista's translucent one (~2 min)
    python benchmarks/structures.py --layers   # sorted layers against depth peeling on the atlases (~4 min)
    python benchmarks/structures.py --layers --export  # and the liver's 2400×1800 frame both ways (~2 min more)

Scenes
* tiles: a wavy height field of 131,072 faces (a 257² grid), seen from straight above, whole and cut into 16 and
  64 square tiles that do not overlap on screen (each tile its own structure), and each cut merged back into one
  structure without welding the cuts ("16 merged", "64 merged"). Each tile is a structure with an outline of its
  own, so the cut draws a grid of silhouettes the uncut mesh has not (8 × 8 squares, about 8× the line length):
  "× merged" is the cost of the structures themselves, the same faces and boundary edges in one structure;
* atlases (from /work/shared/data): the HuBMAP liver (26 structures), the female pelvis (14) and the 17 SPL
  subcortical structures, against the same faces merged into one structure.

Every variant of a scene is drawn at each Γ in one round, the variants alternating (A, B, C, A, B, C, …), so the
ratios compare frames taken in the same machine state; the table gives each variant's median and its ratio to
the uncut or merged scene. Writes benchmarks/results/structures.json.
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
from _common import DATA, median, metadata, table, write_json, yardstick_ms

GAMMAS = (1.5, 2.5, 3.5, 5.0)
SIZE = 512


def height_field(n: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """A (n+1)² grid over [-1, 1]² with a few gentle waves: 2·n² faces, open, seen from above."""
    u = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(u, u, indexing="ij")
    z = 0.06 * np.sin(5 * x) * np.cos(4 * y) + 0.04 * np.sin(9 * x + 3 * y)
    vertices = np.stack([x, y, z], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + (n + 1), a + 1, a + n + 2
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return vertices, faces


def tiles(vertices, faces, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The mesh cut into k × k tiles by face centre (each a mesh of its own)."""
    centre = vertices[faces].mean(1)
    cx = np.clip(((centre[:, 0] + 1) / 2 * k).astype(int), 0, k - 1)
    cy = np.clip(((centre[:, 1] + 1) / 2 * k).astype(int), 0, k - 1)
    out = []
    for t in range(k * k):
        f = faces[cx * k + cy == t]
        used, inverse = np.unique(f, return_inverse=True)
        out.append((vertices[used], inverse.reshape(-1, 3)))
    return out


def scene_of(parts: dict, camera: dict):
    import sline_widget as sw

    scene = sw.Scene()
    for name, mesh in parts.items():
        scene.add(mesh, name=name)
    scene.camera.set(**camera)
    return scene


def merged(scene):
    """The scene's faces as one structure."""
    import sline_widget as sw

    vs, fs, offset = [], [], 0
    for s in scene:
        vs.append(s.mesh.vertices)
        fs.append(s.mesh.faces + offset)
        offset += len(s.mesh.vertices)
    out = sw.Scene()
    out.add(sw.Mesh.from_arrays(np.concatenate(vs), np.concatenate(fs), clean=False), name="merged")
    out.camera.set(**scene.camera.state())
    return out


def tile_scenes() -> tuple[dict, dict]:
    v, f = height_field()
    camera = {"azimuth": 0.0, "elevation": 89.0, "up": "z"}
    scenes = {"uncut": scene_of({"field": (v, f)}, camera)}
    for k in (4, 8):
        cut = scene_of({f"tile_{t}": p for t, p in enumerate(tiles(v, f, k))}, camera)
        scenes[f"{k * k} tiles"], scenes[f"{k * k} merged"] = cut, merged(cut)
    for s in scenes.values():
        s.camera.fit(s)
    twins = {f"{k * k} tiles": f"{k * k} merged" for k in (4, 8)}
    return scenes, {"baseline": "uncut", "twins": twins}


def atlas_scene(name: str):
    import sline_widget as sw

    scene = sw.Scene()
    if name == "liver":
        scene.add(DATA / "organs_hubmap" / "VH_M_Liver.glb")
    elif name == "pelvis":
        scene.add(DATA / "organs_hubmap" / "VH_F_Pelvis.glb")
    else:
        for path in sorted((DATA / "brain_atlas_spl_subcortical").glob("*.vtk")):
            scene.add(path)
    scene.camera.set(azimuth=30, elevation=15)
    return scene


def set_gamma(scene, gamma: float) -> None:
    for s in scene:
        s.gamma = gamma
        s.opacity = 1.0 if gamma >= 5 else 0.6


def bench(
    label: str, scenes: dict, baseline: str, samples: int, rounds: int, passes: bool, log, twins: dict | None = None
) -> list[dict]:
    from sline_widget.rendering import get_renderer

    r = get_renderer()
    times = {(v, g): [] for v in scenes for g in GAMMAS}
    split = {}
    for s in scenes.values():  # warm: fields, buffers, targets, shader variants
        for g in GAMMAS:
            set_gamma(s, g)
            r.frame(s, SIZE, SIZE, samples=samples)
    for k in range(rounds):
        for g in GAMMAS:
            order = list(scenes)
            order = order[k % len(order) :] + order[: k % len(order)]
            for v in order:
                set_gamma(scenes[v], g)
                r.ctx.finish()
                t = time.perf_counter()
                r.frame(scenes[v], SIZE, SIZE, samples=samples)
                times[(v, g)].append((time.perf_counter() - t) * 1e3)
    if passes and hasattr(r, "pass_times"):
        for v, s in scenes.items():
            for g in GAMMAS:
                set_gamma(s, g)
                with r.pass_times() as acc:
                    r.frame(s, SIZE, SIZE, samples=samples)
                split[(v, g)] = dict(acc)
    rows = []
    for v, s in scenes.items():
        for g in GAMMAS:
            ms, base = median(times[(v, g)]), median(times[(baseline, g)])
            row = {
                "scene": label,
                "variant": v,
                "structures": len(s),
                "faces": sum(len(x.mesh.faces) for x in s),
                "gamma": g,
                "samples": samples,
                "ms": round(ms, 1),
                "ratio": round(ms / base, 2),
                "all_ms": [round(x, 1) for x in times[(v, g)]],
            }
            if v in (twins or {}):
                row["merged_ratio"] = round(ms / median(times[(twins[v], g)]), 2)
            if (v, g) in split:
                row["passes"] = {k: round(x, 1) for k, x in split[(v, g)].items()}
            rows.append(row)
            log(
                f"{label:7s} {v:9s} Γ {g:3.1f} samples {samples}: {ms:8.1f} ms  ×{ms / base:4.2f}"
                + (f" (×{row['merged_ratio']:4.2f} merged)" if "merged_ratio" in row else "")
                + (f"  {row['passes']}" if "passes" in row else "")
            )
    return rows


def sorted_against_peeled(atlases, rounds: int, export: bool, log) -> list[dict]:
    """The translucent atlases (Γ 2.5, 3.5) with their layers sorted in one pass (`Renderer.sorted`) and depth
    peeled, alternating: wall and process CPU time (llvmpipe's threads are the process's, so the CPU time is
    the steadier figure on a loaded host), and how far the pictures differ."""
    from sline_widget.rendering import get_renderer

    r = get_renderer()
    sizes = [(SIZE, SIZE, 1), (SIZE, SIZE, 4)] + ([(2400, 1800, 4)] if export else [])
    rows = []
    for name in atlases:
        scene = atlas_scene(name)
        for gamma in (2.5, 3.5):
            set_gamma(scene, gamma)
            for w, h, samples in sizes:
                if w > SIZE and (name, gamma) != ("liver", 3.5):
                    continue
                times: dict = {True: [], False: []}
                frames = {}
                n = rounds if w == SIZE else 1
                for k in range(n + 1):  # the first round warms
                    for mode in (True, False):
                        r.sorted = mode
                        r.ctx.finish()
                        wall, cpu = time.perf_counter(), time.process_time()
                        frames[mode] = r.frame(scene, w, h, samples=samples)
                        if k or n == 1:
                            times[mode].append(((time.perf_counter() - wall) * 1e3, (time.process_time() - cpu) * 1e3))
                        if mode:
                            sorted_plan = r.last_plan.sorted_layers
                r.sorted = True
                off = np.abs(frames[True].astype(int) - frames[False].astype(int)).max(-1)
                row = {
                    "scene": name,
                    "gamma": gamma,
                    "size": f"{w}x{h}",
                    "samples": samples,
                    "sorted_ms": round(median([t[0] for t in times[True]]), 1),
                    "peeled_ms": round(median([t[0] for t in times[False]]), 1),
                    "sorted_cpu_ms": round(median([t[1] for t in times[True]]), 1),
                    "peeled_cpu_ms": round(median([t[1] for t in times[False]]), 1),
                    "mean_difference": round(float(off.mean()), 3),
                    "pixels_off_by_more_than_3": round(float((off > 3).mean()), 4),
                    "last_tile_sorted": sorted_plan,
                }
                row["cpu_ratio"] = round(row["sorted_cpu_ms"] / row["peeled_cpu_ms"], 2)
                rows.append(row)
                log(
                    f"{name:7s} Γ {gamma} {w}x{h} samples {samples}: sorted {row['sorted_ms']:.0f} ms "
                    f"(CPU {row['sorted_cpu_ms']:.0f}), peeled {row['peeled_ms']:.0f} ms "
                    f"(CPU {row['peeled_cpu_ms']:.0f}), CPU ×{row['cpu_ratio']}; "
                    f"pixels off by > 3: {row['pixels_off_by_more_than_3']:.2%}"
                )
    return rows


def pyvista_worker(spec_path: str) -> None:
    """In a child process (a VTK EGL window in ours breaks our EGL context): the meshes drawn translucent
    (opacity 0.5, smooth shading, 4× MSAA; no depth peeling, which renders blank through EGL on llvmpipe),
    `frames` renders each with its read-back, orbiting 1° between them."""
    import pyvista as pv

    spec = json.loads(Path(spec_path).read_text())
    data = np.load(spec["meshes"])
    pl = pv.Plotter(off_screen=True, window_size=spec["size"])
    pl.set_background("white")
    for k in range(len(data.files) // 2):
        v, f = data[f"v{k}"], data[f"f{k}"]
        mesh = pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel())
        pl.add_mesh(mesh, color="#bab0ac", opacity=0.5, smooth_shading=True)
    pl.enable_anti_aliasing("msaa", multi_samples=4)
    cam = spec["camera"]
    pl.camera.position, pl.camera.focal_point, pl.camera.up = cam["position"], cam["focal_point"], cam["view_up"]
    pl.camera.view_angle = cam["view_angle"]
    pl.renderer.ResetCameraClippingRange()
    pl.screenshot(return_img=True)
    times = []
    for _ in range(spec["frames"]):
        pl.camera.azimuth += 1.0
        t = time.perf_counter()
        pl.render()
        pl.screenshot(return_img=True)
        times.append((time.perf_counter() - t) * 1e3)
    Path(spec["out"]).write_text(json.dumps({"times_ms": times, "vtk": pv.vtk_version_info[:]}))


def layers_per_pixel(scene, size: int = SIZE) -> float:
    """The structures' summed footprints over their union on screen (`Renderer.depth` of each): how many
    layers the hatching shades per covered pixel, one per structure, where PyVista's translucent frame shades
    each fragment once without hatching."""
    from sline_widget.rendering import get_renderer

    cover = np.stack([get_renderer().depth(scene, [s], size, size) > 0 for s in scene])
    return float(cover.sum() / max(cover.any(0).sum(), 1))


def versus_pyvista(rounds: int, log) -> list[dict]:
    """The liver at Γ 3.5 (512², 4× MSAA) against PyVista's translucent frame of the same meshes, alternating
    blocks of 5 frames; and the 2400 × 1800 PNG."""
    import sline_widget as sw
    from sline_widget.rendering import get_renderer

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from phong import camera_of

    scene = atlas_scene("liver")
    set_gamma(scene, 3.5)
    for s in scene:
        s.opacity = 1.0
    r = get_renderer()
    r.frame(scene, SIZE, SIZE)
    rows, ours, theirs = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        np.savez(
            Path(tmp) / "m.npz",
            **{f"{c}{k}": a for k, s in enumerate(scene) for c, a in (("v", s.mesh.vertices), ("f", s.mesh.faces))},
        )
        spec = {
            "meshes": str(Path(tmp) / "m.npz"),
            "size": [SIZE, SIZE],
            "camera": camera_of(scene),
            "frames": 5,
            "out": str(Path(tmp) / "out.json"),
        }
        (Path(tmp) / "spec.json").write_text(json.dumps(spec))
        env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow")
        for _ in range(rounds):
            for _ in range(5):
                scene.camera.orbit(1.0)
                t = time.perf_counter()
                r.frame(scene, SIZE, SIZE)
                ours.append((time.perf_counter() - t) * 1e3)
            scene.camera.orbit(-5.0)
            proc = subprocess.run(
                [sys.executable, os.path.abspath(__file__), "--pyvista-worker", str(Path(tmp) / "spec.json")],
                env=env,
                capture_output=True,
                text=True,
            )
            if proc.returncode:
                log(f"PyVista worker failed: {(proc.stderr or proc.stdout)[-800:]}")
                return []
            theirs += json.loads(Path(spec["out"]).read_text())["times_ms"]
    t = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        sw.save_png(scene, Path(tmp) / "liver.png", width=2400, height=1800)
    png_s = time.perf_counter() - t
    rows.append(
        {
            "scene": "liver",
            "ours_ms": round(median(ours), 1),
            "pyvista_ms": round(median(theirs), 1),
            "ratio": round(median(ours) / median(theirs), 2),
            "png_2400x1800_s": round(png_s, 2),
            "layers_per_pixel": round(layers_per_pixel(scene), 2),
            "ours_all_ms": [round(x) for x in ours],
            "pyvista_all_ms": [round(x) for x in theirs],
        }
    )
    log(
        f"liver Γ 3.5 512² MSAA: ours {median(ours):.0f} ms, PyVista translucent {median(theirs):.0f} ms "
        f"(×{median(ours) / median(theirs):.2f}); 2400×1800 PNG {png_s:.1f} s; "
        f"{rows[-1]['layers_per_pixel']} layers a covered pixel"
    )
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiles only, 3 rounds")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--samples", type=int, nargs="+", default=[1, 4])
    p.add_argument("--atlases", nargs="*", default=["liver", "pelvis", "spl"])
    p.add_argument("--passes", action="store_true", help="also record the per-pass split")
    p.add_argument("--pyvista", action="store_true", help="only the liver against PyVista, and its 2400×1800 PNG")
    p.add_argument("--layers", action="store_true", help="only the sorted layers against depth peeling")
    p.add_argument("--export", action="store_true", help="with --layers: also the liver's 2400×1800 frame")
    p.add_argument("--pyvista-worker", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.pyvista_worker:
        pyvista_worker(a.pyvista_worker)
        return 0
    rounds = 3 if a.quick else a.rounds
    log = lambda m: print(m, flush=True)
    meta = {**metadata(), "yardstick_ms_start": yardstick_ms()}
    log(f"yardstick {meta['yardstick_ms_start']} ms")
    if a.layers:
        rows = sorted_against_peeled(a.atlases, 3 if a.quick else a.rounds, a.export, log)
        meta["yardstick_ms_end"] = yardstick_ms()
        print(f"wrote {write_json('structures_layers', {'meta': meta, 'rows': rows})}")
        return 0
    if a.pyvista:
        rows = versus_pyvista(a.rounds, log)
        meta["yardstick_ms_end"] = yardstick_ms()
        print(f"wrote {write_json('structures_pyvista', {'meta': meta, 'rows': rows})}")
        return 0
    groups = [("tiles", *tile_scenes())]
    if not a.quick and DATA.exists():
        for name in a.atlases:
            s = atlas_scene(name)
            groups.append((name, {"structures": s, "merged": merged(s)}, {"baseline": "merged"}))
    rows = []
    for label, scenes, opts in groups:
        for samples in a.samples:
            rows += bench(label, scenes, opts["baseline"], samples, rounds, a.passes, log, opts.get("twins"))
    meta["yardstick_ms_end"] = yardstick_ms()
    print(
        table(
            rows,
            [
                ("scene", "scene"),
                ("variant", "variant"),
                ("structures", "n"),
                ("gamma", "Γ"),
                ("samples", "samples"),
                ("ms", "ms"),
                ("ratio", "× base"),
                ("merged_ratio", "× merged"),
            ],
        )
    )
    print(f"yardstick {meta['yardstick_ms_start']} → {meta['yardstick_ms_end']} ms")
    path = write_json("structures", {"meta": meta, "rows": rows})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
