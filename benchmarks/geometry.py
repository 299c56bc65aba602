"""Time and peak memory of `SurfaceFields.compute`, side by side with libigl's `principal_curvature`.

    python benchmarks/geometry.py            # 20k, 100k, 300k, 800k faces
    python benchmarks/geometry.py --quick    # 20k and 100k faces

Meshes are regular grids on the torus R = 1, a = 0.4 (docs/algorithms.md §8; nu ≈ 2.5·nφ, two triangles per cell), so
every method is also scored against the analytic k1 = 1/a and k2 = cos φ/(R + a cos φ). Each measurement runs
in a fresh process: the peak is the rise of the resident set (VmHWM, reset just before the call) over the
process after building the mesh, so numpy and libigl's C++ allocations count alike. Times are the median
of the repeats (the minimum is shown: on a shared machine it is the run least slowed by others), without
any cache. libigl orders (pv1, pv2) as max/min curvature with the same sign as ours
(positive on an outward sphere, checked at run time); both are compared after ordering by magnitude.

Prints a table and writes benchmarks/results/geometry.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("TQDM_DISABLE", "1")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import median, metadata, table, write_json

R, A = 1.0, 0.4
SIZES = (20_000, 100_000, 300_000, 800_000)
METHODS = ("ours", "ours_exact", "libigl")


def torus(faces: int):
    import numpy as np

    nphi = max(8, round((faces / 5) ** 0.5))
    nu = max(8, round(faces / (2 * nphi)))
    u, phi = np.meshgrid(np.arange(nu) * 2 * np.pi / nu, np.arange(nphi) * 2 * np.pi / nphi, indexing="ij")
    v = np.stack([(R + A * np.cos(phi)) * np.cos(u), (R + A * np.cos(phi)) * np.sin(u), A * np.sin(phi)], -1)
    i, j = np.meshgrid(np.arange(nu), np.arange(nphi), indexing="ij")
    a, b = i * nphi + j, ((i + 1) % nu) * nphi + j
    c, d = ((i + 1) % nu) * nphi + (j + 1) % nphi, i * nphi + (j + 1) % nphi
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return v.reshape(-1, 3), f.astype(np.int32), phi.ravel(), (nu, nphi)


def _status_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def _reset_peak() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current RSS (Linux ≥ 4.0)
        return True
    except OSError:
        return False


def child(method: str, faces: int, repeat: int) -> dict:
    """One method on one mesh, in this (fresh) process."""
    import numpy as np

    v, f, phi, grid = torus(faces)
    if method == "libigl":
        import igl

        def run():
            pv1, pv2 = igl.principal_curvature(v, f)[2:4]
            both = np.stack([pv1, pv2], 1)
            order = np.argsort(-np.abs(both), axis=1)
            return np.take_along_axis(both, order, 1).T

        # the sign convention, on an outward unit sphere (warms the module up as well)
        import trimesh

        s = trimesh.creation.icosphere(subdivisions=2)
        sign = 1.0 if igl.principal_curvature(np.asarray(s.vertices), np.asarray(s.faces))[2].mean() > 0 else -1.0
    else:
        from sline_widget import geometry

        smoothing = 0.0 if method == "ours_exact" else geometry.RENDER_SMOOTHING

        def run():
            geometry.clear_cache()
            out = geometry.SurfaceFields.compute(v, f, smoothing=smoothing, cache_dir=None, show_progress=False)
            return out.k1, out.k2

        small = torus(2000)
        geometry.SurfaceFields.compute(small[0], small[1], smoothing=smoothing, show_progress=False)
        sign = 1.0
    base = _status_kb("VmRSS")
    tracked = _reset_peak()
    t, c = time.perf_counter(), time.process_time()
    k1, k2 = run()
    first, cpu = time.perf_counter() - t, time.process_time() - c
    peak_mb = (_status_kb("VmHWM") - base) / 1024 if tracked else None
    times = [first] + [_timed(run) for _ in range(repeat - 1)]
    k1, k2 = sign * k1, sign * k2
    k_u = np.cos(phi) / (R + A * np.cos(phi))
    return {
        "method": method,
        "faces": len(f),
        "vertices": len(v),
        "grid": list(grid),
        "runs_s": times,
        "min_s": min(times),
        "median_s": median(times),
        "cpu_s_first_run": cpu,
        "peak_mb": peak_mb,
        "max_err_k1": float(np.abs(k1 - 1 / A).max()),
        "max_err_k2": float(np.abs(k2 - k_u).max()),
    }


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only 20k and 100k faces")
    ap.add_argument(
        "--repeat", type=int, default=None, help="runs per measurement (default 5, 2 for libigl above 300k faces)"
    )
    ap.add_argument("--child", nargs=3, metavar=("METHOD", "FACES", "REPEAT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]), int(args.child[2]))))
        return 0
    try:
        import igl  # noqa: F401

        methods = METHODS
    except ImportError:
        print("libigl is not installed (pip install libigl): timing sline_widget only")
        methods = METHODS[:2]

    sizes = SIZES[:2] if args.quick else SIZES
    load_before = os.getloadavg()  # other work on a shared 2-core machine inflates every time below
    rows = []
    for faces in sizes:
        for method in methods:
            repeat = args.repeat or (2 if method == "libigl" and faces > 300_000 else 5)
            out = subprocess.run(
                [sys.executable, __file__, "--child", method, str(faces), str(repeat)],
                capture_output=True,
                text=True,
                check=True,
            )
            row = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(f"  {method:10s} {row['faces']:>8,d} faces  {row['min_s']:7.3f} s", flush=True)

    by = {(r["faces"], r["method"]): r for r in rows}
    for r in rows:
        igl_row = by.get((r["faces"], "libigl"))
        if igl_row and r["method"] != "libigl":
            r["speedup_vs_libigl"] = igl_row["min_s"] / r["min_s"]
            r["k1_error_ratio_libigl_over_ours"] = igl_row["max_err_k1"] / max(r["max_err_k1"], 1e-300)
            r["k2_error_ratio_libigl_over_ours"] = igl_row["max_err_k2"] / max(r["max_err_k2"], 1e-300)
    shown = [
        {
            **r,
            "faces": f"{r['faces']:,}",
            "time": f"{r['min_s']:.3f}",
            "med": f"{r['median_s']:.3f}",
            "peak": "" if r["peak_mb"] is None else f"{r['peak_mb']:.0f}",
            "e1": f"{r['max_err_k1']:.1e}",
            "e2": f"{r['max_err_k2']:.1e}",
            "speed": f"{r['speedup_vs_libigl']:.1f}x" if "speedup_vs_libigl" in r else "",
            "ratio": (
                f"{r['k1_error_ratio_libigl_over_ours']:.0f}x / {r['k2_error_ratio_libigl_over_ours']:.0f}x"
                if "speedup_vs_libigl" in r
                else ""
            ),
        }
        for r in rows
    ]
    print()
    print(
        table(
            shown,
            [
                ("faces", "faces"),
                ("method", "method"),
                ("time", "min s"),
                ("med", "median s"),
                ("peak", "peak MB"),
                ("e1", "max|Δk1|"),
                ("e2", "max|Δk2|"),
                ("speed", "vs libigl"),
                ("ratio", "libigl err / ours (k1 / k2)"),
            ],
        )
    )
    print(
        "\nours = SurfaceFields.compute with the renderer's smoothing σ = 1 edge (all fields: normals, areas, k, e,"
        " dcurv, F);\nours_exact = the default, smoothing 0; libigl = igl.principal_curvature (k and directions only)."
    )
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    print(f"load average (1, 5, 15 min) before {load[:3]}, after {load[3:]}")
    path = write_json(
        "geometry",
        {
            "benchmark": "geometry",
            "quick": args.quick,
            "mesh": "torus R=1 a=0.4 regular grid, nu ≈ 2.5 nφ",
            **metadata(),
            "load_average_before_after": load,
            "results": rows,
        },
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
