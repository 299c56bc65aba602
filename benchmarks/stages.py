"""Frame time of every Sline stage (Γ 0 … 5), with the per-pass split, against the Phong-only frame and PyVista.

    python benchmarks/stages.py            # 82k and 737k faces, 512² and 1024², MSAA 4 and none (~6 min)
    python benchmarks/stages.py --quick    # 82k faces at 512² only (~1 min)
    python benchmarks/stages.py --passes 2 # everything twice, each row's lower median kept (~8 min)

Meshes: the fsaverage5 left pial surface (/work/shared/data/brain_cortex_fsaverage5/pial_left.gii.gz, 20480
faces, closed), every triangle split n×n with benchmarks/phong.py's closed-mesh `split_faces`: n = 2 → 81920
faces (the "100k" row), n = 6 → 737280 faces (the "800k" row). 20480·n² has no exact 100k or 800k.

Per (mesh, size, samples) group: warm-up frames (curvature fields, buffers, framebuffers, shader variants),
then `frames` rounds; each round visits every Γ (order rotated per round, so load drifts spread over all Γ) and
renders, at the same camera (start ± ≤2° azimuth, the same offsets for every Γ):

* a plain frame — `sw.render(scene, w, h)` (4× MSAA) or `get_renderer().frame(scene, w, h, samples=1)`;
  its wall time (render + resolve + read-back + flip) is the "total" of the tables;
* a timed frame — the same call inside `Renderer.pass_times()`, the renderer's own hook, which runs each
  pass between two `ctx.finish()`: seeds (the hatching's preparation passes), line search, own depth, the
  opaque fills, lines (the geometry-shader pass, the line layer and its composites), the layer count, the
  translucent fills drawn in one pass, the peel layers (fills, lines and compositing of each), the MSAA
  resolve and the read-back; "rest" = timed total − the passes (clears, CPU set-up, the flip and copy into
  the output). The finishes cost some overlap, so the split sums to a bit more than the plain total; both
  are reported.

PyVista: its off-screen Phong frame (vtkEGLRenderWindow, MSAA 4 / none) of the same mesh, normals, material,
size and cameras, in a child process (a VTK EGL window in this process breaks our EGL context), through
benchmarks/phong.py's worker, run right after ours for the same mesh so both see similar machine load.

Writes benchmarks/results/stages.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np
from _common import median, mesh_summary, metadata, table, write_json
from phong import (
    SINGLE_SAMPLE,
    camera_of,
    probe_single_sample,
    run_pyvista,
    shading_normals,
)
from phong import make_meshes as split_meshes

GAMMAS = (0.0, 1.0, 1.5, 2.5, 3.5, 4.5, 5.0)
MESHES = {"100k": 2, "800k": 6}  # label → n (faces = 20480·n²)
PASSES = (
    "seeds",
    "line_search",
    "own_depth",
    "opaque_fills",
    "lines",
    "count_layers",
    "translucent_fills",
    "peel_layers",
    "resolve",
    "readback",
    "rest",
)
OFFSETS = (0.0, 1.0, -1.0, 2.0, -2.0)  # azimuth offsets from the start view, per round


def load_avg() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


# -- the pass timer -------------------------------------------------------------------------------------
class PassTimer:
    """The renderer's own timing hook (`Renderer.pass_times`: each pass between two glFinish) around one frame;
    "rest" is the frame's wall time less its passes (CPU set-up, clears, the flip into the output)."""

    def __init__(self, renderer):
        self.r = renderer

    def timed_frame(self, fn) -> tuple[float, dict]:
        self.r.ctx.finish()
        with self.r.pass_times() as acc:
            t = time.perf_counter()
            fn()
            total = (time.perf_counter() - t) * 1e3
        split = {k: acc.get(k, 0.0) for k in PASSES if k != "rest"}
        split["rest"] = total - sum(split.values())
        return total, split


# -- meshes -----------------------------------------------------------------------------------------------
def make_meshes(labels):
    meshes, source = split_meshes(labels, MESHES)
    return meshes, f"{source}, split n×n"


# -- ours ---------------------------------------------------------------------------------------------------
def bench_group(mesh, size, samples, rounds, timed_rounds, warm_all, timer, log):
    """One (mesh, size, samples) group; returns {gamma: row} and the cameras used (for PyVista)."""
    import sline_widget as sw
    from sline_widget.geometry import SurfaceFields
    from sline_widget.rendering import get_renderer

    r = get_renderer()
    scene = sw.Scene()
    scene.add((mesh.vertices, mesh.faces), name="pial")
    s = scene["pial"]
    start = scene.camera.state()

    def frame():
        if samples == 4:
            return sw.render(scene, size, size)
        return r.frame(scene, size, size, samples=samples)

    warm = {}
    if warm_all:  # first group of a mesh: the curvature fields (timed on their own) and every shader variant
        t = time.perf_counter()
        SurfaceFields.compute(mesh.vertices, mesh.faces, show_progress=False)
        warm["surface_fields_s"] = time.perf_counter() - t
    t = time.perf_counter()
    for g in GAMMAS if warm_all else (3.5,):
        s.gamma = g
        frame()
    warm["warm_up_s"] = time.perf_counter() - t

    plain, timed, split, cpu, loads = (defaultdict(list) for _ in range(5))
    for k in range(rounds):
        order = GAMMAS[k % len(GAMMAS) :] + GAMMAS[: k % len(GAMMAS)]
        scene.camera.set(**start)
        scene.camera.orbit(OFFSETS[k % len(OFFSETS)])
        loads["before"].append(load_avg())
        for g in order:
            s.gamma = g
            c, t = time.process_time(), time.perf_counter()
            frame()
            plain[g].append((time.perf_counter() - t) * 1e3)
            cpu[g].append((time.process_time() - c) * 1e3)
            if k < timed_rounds:
                total, parts = timer.timed_frame(frame)
                timed[g].append(total)
                split[g].append(parts)
    loads["after"].append(load_avg())
    scene.camera.set(**start)
    cams = {"start": camera_of(scene), "frames": []}
    for k in range(max(rounds, 3)):
        scene.camera.set(**start)
        scene.camera.orbit(OFFSETS[k % len(OFFSETS)])
        cams["frames"].append(camera_of(scene))
    rows = {}
    for g in GAMMAS:
        rows[g] = {
            "total_ms": median(plain[g]),
            "total_times_ms": plain[g],
            "cpu_ms": median(cpu[g]),
            "timed_total_ms": median(timed[g]),
            "timed_times_ms": timed[g],
            "split_ms": {p: median([sp[p] for sp in split[g]]) for p in PASSES},
        }
    log(
        f"    {len(mesh.faces)} faces {size}² samples={samples}: "
        + "  ".join(f"Γ{g:g} {rows[g]['total_ms']:.0f}" for g in GAMMAS)
        + f" ms; load {load_avg()}"
    )
    return rows, cams, warm, dict(loads)


# -- main ---------------------------------------------------------------------------------------------------
def _better(a: dict, b: dict) -> dict:
    """Of one row's two passes: the plain total (and CPU time) of the pass with the lower plain median, the split of
    the pass with the lower timed median (a busy neighbour only ever slows a pass); every pass's median is kept."""
    best = dict(min(a, b, key=lambda r: r["total_ms"]))
    t = min(a, b, key=lambda r: r["timed_total_ms"] if r["timed_total_ms"] is not None else float("inf"))
    best["timed_total_ms"], best["split_ms"] = t["timed_total_ms"], t["split_ms"]
    best["pass_total_ms"] = a.get("pass_total_ms", [a["total_ms"]]) + [b["total_ms"]]
    best["pass_cpu_ms"] = a.get("pass_cpu_ms", [a["cpu_ms"]]) + [b["cpu_ms"]]
    return best


def f0(x):
    return "" if x is None else f"{x:.0f}" if x >= 100 else f"{x:.1f}"


def f2(x):
    return "" if x is None else f"{x:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100k faces at 512² only, 2 rounds")
    ap.add_argument(
        "--rounds",
        type=int,
        default=None,
        help="rounds per group (each: a plain and a timed frame per Γ); default 100k 3, 800k 3, quick 2",
    )
    ap.add_argument(
        "--timed-rounds",
        type=int,
        default=None,
        help="of those, rounds that also render a timed (per-pass) frame; default 100k 3, 800k 2, quick 2",
    )
    ap.add_argument(
        "--passes",
        type=int,
        default=1,
        help="repeat everything, keep each row's lowest median (like phong.py); default 1 (≈ 4 min each)",
    )
    ap.add_argument("--no-pyvista", action="store_true")
    args = ap.parse_args(argv)

    import sline_widget as sw
    from sline_widget.rendering import get_renderer

    passes = max(1, args.passes)
    t_start = time.perf_counter()
    log = lambda m: print(m, flush=True)
    labels = ["100k"] if args.quick else list(MESHES)
    sizes = [512] if args.quick else [512, 1024]
    rounds = {lab: args.rounds or (2 if args.quick else {"100k": 3, "800k": 3}[lab]) for lab in labels}
    timed_rounds = {
        lab: min(rounds[lab], args.timed_rounds or (2 if args.quick else {"100k": 3, "800k": 2}[lab])) for lab in labels
    }
    load_start = load_avg()
    log(f"load average at start: {load_start}")
    probe_single_sample()  # maps samples=1 → 0 in this process if frame(samples=1) is still broken
    if SINGLE_SAMPLE["bug"]:
        log(f"  note: {SINGLE_SAMPLE['bug']}; {SINGLE_SAMPLE['workaround']}")
    meshes, source = make_meshes(labels)
    timer = PassTimer(get_renderer())
    light = sw.Light().state()
    probe = sw.Scene()
    probe.add((np.eye(3), np.array([[0, 1, 2]])))
    color = list(next(iter(probe)).color)
    tmp = tempfile.mkdtemp(prefix="sline_stages_")

    ours, warmups, loads, pv, pv_info = {}, {}, {}, {}, {}
    for npass in range(passes):
        for label in labels:
            mesh = meshes[label]["mesh"]
            log(
                f"  pass {npass + 1}/{passes} ours: {label} = {len(mesh.faces)} faces ({len(mesh.vertices)} vertices, "
                f"closed={mesh.is_closed}), {rounds[label]} rounds ({timed_rounds[label]} with timed frames)"
            )
            jobs, first = [], npass == 0
            npz = Path(tmp) / f"{label}.npz"
            if npass == 0:
                np.savez(npz, vertices=mesh.vertices, faces=mesh.faces, normals=shading_normals(mesh))
            for size in sizes:
                for samples in (4, 1):
                    rows, cams, warm, ld = bench_group(
                        mesh, size, samples, rounds[label], timed_rounds[label], first, timer, log
                    )
                    first = False
                    key = (label, size, samples)
                    ours[key] = rows if key not in ours else {g: _better(ours[key][g], rows[g]) for g in GAMMAS}
                    warmups[f"pass {npass + 1} {label} {size} {samples}"] = warm
                    loads[f"pass {npass + 1} {label} {size} {samples}"] = ld
                    jobs.append(
                        {
                            "label": label,
                            "npz": str(npz),
                            "size": [size, size],
                            "samples": samples,
                            "cameras": cams,
                            "save": None,
                        }
                    )
            # PyVista right after ours for the same mesh, so both see similar load
            if not args.no_pyvista and "error" not in pv_info:
                log(f"  pass {npass + 1}/{passes} pyvista: {label} (child process)")
                got = run_pyvista(jobs, light, color, tmp)
                pv_info.update({k: v for k, v in got.items() if k != "results"})
                for r in got.get("results", []):
                    key = (r["label"], r["size"], r["samples"])
                    if key in pv:
                        r = dict(
                            min(pv[key], r, key=lambda x: x["median_s"]),
                            pass_medians_s=pv[key].get("pass_medians_s", [pv[key]["median_s"]]) + [r["median_s"]],
                        )
                    pv[key] = r
    wall = time.perf_counter() - t_start
    load_end = load_avg()
    meta = metadata()

    # -- tables ---------------------------------------------------------------------------------------------
    groups = [(lab, size, smp) for lab in labels for size in sizes for smp in (4, 1)]
    aa = {4: "MSAA4", 1: "noAA"}

    def faces(lab):
        return len(meshes[lab]["mesh"].faces)

    log(
        f"\nSline frame (render + read-back), ms, median of the plain frames (lowest of {passes} pass(es)); "
        f"{meta['gl_renderer']}; "
        f"{meta['cpu_count']} CPUs; load average {load_start} at start, {load_end} at end; {meta['date']}"
    )
    log(f"mesh: {source}")
    cols = (
        [("mesh", "mesh"), ("size", "size"), ("aa", "AA")]
        + [(f"g{g:g}", f"Γ{g:g}") for g in GAMMAS]
        + [("pv", "PyVista Phong")]
    )
    trows = []
    for lab, size, smp in groups:
        row = {"mesh": f"{lab} ({faces(lab)})", "size": f"{size}²", "aa": aa[smp]}
        for g in GAMMAS:
            row[f"g{g:g}"] = f0(ours[(lab, size, smp)][g]["total_ms"])
        p = pv.get((lab, size, smp))
        row["pv"] = f0(p and p["median_s"] * 1e3)
        trows.append(row)
    log(table(trows, cols))

    log("\nratio: Sline frame at Γ / Phong-only frame (ours at Γ = 5)")
    rrows = []
    for lab, size, smp in groups:
        base = ours[(lab, size, smp)][5.0]["total_ms"]
        row = {"mesh": lab, "size": f"{size}²", "aa": aa[smp]}
        for g in GAMMAS:
            row[f"g{g:g}"] = f2(ours[(lab, size, smp)][g]["total_ms"] / base)
        rrows.append(row)
    log(table(rrows, cols[:-1]))

    if pv:
        log("\nratio: ours at Γ / PyVista's Phong frame (same mesh, size, AA, cameras)")
        prows = []
        for lab, size, smp in groups:
            p = pv.get((lab, size, smp))
            row = {"mesh": lab, "size": f"{size}²", "aa": aa[smp]}
            for g in GAMMAS:
                row[f"g{g:g}"] = f2(p and ours[(lab, size, smp)][g]["total_ms"] / (p["median_s"] * 1e3))
            prows.append(row)
        log(table(prows, cols[:-1]))
    elif pv_info.get("error"):
        log(f"\nPyVista: {pv_info['error']}")

    log("\nper-pass split, ms (medians of the timed frames, each pass between ctx.finish() calls; exclusive times)")
    scols = (
        [
            ("mesh", "mesh"),
            ("size", "size"),
            ("aa", "AA"),
            ("g", "Γ"),
            ("total", "plain total"),
            ("timed", "timed total"),
        ]
        + [(p, p.replace("_", " ")) for p in PASSES]
        + [("cpu", "CPU ms*")]
    )
    srows = []
    for lab, size, smp in groups:
        for g in GAMMAS:
            o = ours[(lab, size, smp)][g]
            srows.append(
                {
                    "mesh": lab,
                    "size": f"{size}²",
                    "aa": aa[smp],
                    "g": f"{g:g}",
                    "total": f0(o["total_ms"]),
                    "timed": f0(o["timed_total_ms"]),
                    "cpu": f0(o["cpu_ms"]),
                    **{p: f0(o["split_ms"][p]) for p in PASSES},
                }
            )
    log(table(srows, scols))
    log(
        "* process CPU time (all threads, llvmpipe's included) of a plain frame; ≈ 2× total means both cores "
        "were ours, ≈ 1× or less that other jobs had a share"
    )

    goals = []
    log("\ngoals")
    for lab in labels:
        for size in sizes:
            o = ours[(lab, size, 4)]
            o1 = ours[(lab, size, 1)]
            goals.append(
                {
                    "goal": "line pass (Γ 1.5) next to Phong-only",
                    "mesh": lab,
                    "faces": faces(lab),
                    "size": size,
                    "gamma_1.5_msaa4_ms": o[1.5]["total_ms"],
                    "phong_msaa4_ms": o[5.0]["total_ms"],
                    "gamma_1.5_noaa_ms": o1[1.5]["total_ms"],
                    "phong_noaa_ms": o1[5.0]["total_ms"],
                    "lines_pass_msaa4_ms": o[1.5]["split_ms"]["own_depth"] + o[1.5]["split_ms"]["lines"],
                }
            )
            log(
                f"  line pass Γ1.5, {lab} {size}²: frame {f0(o[1.5]['total_ms'])} ms MSAA4 / "
                f"{f0(o1[1.5]['total_ms'])} ms "
                f"noAA vs Phong-only {f0(o[5.0]['total_ms'])} / {f0(o1[5.0]['total_ms'])} ms (ratio "
                f"{f2(o[1.5]['total_ms'] / o[5.0]['total_ms'])} / {f2(o1[1.5]['total_ms'] / o1[5.0]['total_ms'])}); "
                f"own depth + lines passes {f0(goals[-1]['lines_pass_msaa4_ms'])} ms (MSAA4, timed)"
            )
    if "100k" in labels and 512 in sizes:
        for g in (2.5, 3.5):
            for smp in (4, 1):
                ms = ours[("100k", 512, smp)][g]["total_ms"]
                goals.append(
                    {
                        "goal": "full Sline frame, 100k faces, 512² ≤ 70 ms",
                        "gamma": g,
                        "samples": smp,
                        "ms": ms,
                        "met": ms <= 70,
                    }
                )
                log(
                    f"  full Sline frame Γ{g:g}, 100k 512² {aa[smp]}: {f0(ms)} ms — goal ≤ 70 ms "
                    f"{'met' if ms <= 70 else 'NOT met'} ({ms / 70:.1f}× the goal)"
                )
    log(f"wall {wall:.0f} s")

    results = []
    for lab, size, smp in groups:
        for g in GAMMAS:
            results.append(
                {
                    "mesh": lab,
                    "faces": faces(lab),
                    "size": size,
                    "samples": smp,
                    "gamma": g,
                    **ours[(lab, size, smp)][g],
                }
            )
    out = write_json(
        "stages",
        {
            "benchmark": "stages",
            "quick": args.quick,
            "rounds": rounds,
            "timed_rounds": timed_rounds,
            "passes": passes,
            **meta,
            "load_average_start": load_start,
            "load_average_end": load_end,
            "load_average_per_group": loads,
            "mesh_source": source,
            "meshes": mesh_summary(meshes),
            "gammas": GAMMAS,
            "pass_names": PASSES,
            "results": results,
            "warm_up": warmups,
            "pyvista": {**pv_info, "results": [{**r, "times_ms": [t * 1e3 for t in r["times"]]} for r in pv.values()]},
            "goals": goals,
            "notes": [
                (
                    "total_ms: plain frames (no finishes); split_ms: timed frames, exclusive ms per pass between "
                    "ctx.finish() calls; rest = timed total − passes (clear, CPU set-up, flip/copy)."
                ),
                "passes as Renderer.pass_times names them (rendering/passes/).",
                "PyVista samples=1 means SetMultiSamples(0).",
                *([SINGLE_SAMPLE["bug"], SINGLE_SAMPLE["workaround"]] if SINGLE_SAMPLE["bug"] else []),
            ],
            "wall_s": wall,
        },
    )
    log(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
