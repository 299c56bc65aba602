"""Principal curvatures and directions at irregular vertices (issue 17, defect 8), against libigl's
`principal_curvature`, and the time of the curvature step on real meshes.

    python benchmarks/curvature.py                    # 5k, 20k, 82k faces; timing on the cortex and the liver
    python benchmarks/curvature.py --quick            # 5k and 20k faces, no timing
    python benchmarks/curvature.py --baseline DIR     # also the checkout DIR (its src/), timed A/B alternately

Mesh: trimesh's icosphere (subdivisions 4, 5, 6: 5120, 20480 and 81920 faces, twelve valence-5 vertices among
valence-6 ones, like the fsaverage pial surfaces) pushed onto the ellipsoid x²/a² + y²/b² + z²/c² = 1 with
(a, b, c) = (1, 0.7, 0.45) by scaling its coordinates, so every vertex lies on the surface but the mesh is
stretched unevenly (the setting in which the issue measured 5.5e-2 → 5.1e-2 → 5.0e-2).

Truth, per vertex: the vertex projected onto the exact surface (the closest point q, Newton on the Lagrange
multiplier t of q_i = a_i² p_i/(a_i² + t)); at q, in an orthonormal basis (t1, t2) of the tangent plane, the first
fundamental form is the identity and the second is II(X, Y) = <D_X n, Y> = Xᵀ ∇²F Y / |∇F| for
F = Σ x_i²/a_i² (n = ∇F/|∇F| outward, so a sphere of radius r has +1/r as in the package). Its eigenvalues are
k1 ≥ k2 > 0 (all positive here, so ordering by size is ordering by magnitude) and e1 the eigenvector of k1.
tests/test_geometry.py checks this against the closed forms of K = k1·k2 and H.

Errors: |k − k_true| / max(k1_true), the largest and the median over the vertices, for k1 and k2; the direction
error is the angle between e1 and the true e1 (modulo sign) at the vertices whose true k1 − k2 exceeds 5% of
max(k1_true) (the four umbilics have no direction). The largest errors are also given per vertex class: the
valence-5 vertices, the vertices one or two edges from one, and the rest.

Methods: `ours` = `SurfaceFields.compute(..., smoothing=0)` of the checkout this file is in (its src/ goes first
on sys.path); `baseline` = the same of `--baseline DIR`; `libigl` = `igl.principal_curvature(V, F)` with its
defaults (a quadric fit over a k-ring). libigl is a benchmark-only dependency (`pip install libigl`, the
package's `bench` extra; not a dependency of sline-widget): without it only ours is measured.

Timing: `SurfaceFields.compute` (no cache) at the renderer's σ (`RENDER_SMOOTHING`) and at σ = 0 on the fsaverage5
pial surface and on every part of the HuBMAP male liver (VH_M_Liver.glb, summed over its parts), each run in a
fresh process, this checkout and the baseline alternating; min and median of the runs (wall clock, and the CPU time
of the process: the geometry runs on up to four threads), with the load average and `_common.yardstick_ms` (the
shared host runs the same code up to twice as slowly at times).

Prints tables and writes benchmarks/results/curvature.json.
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
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import DATA, median, metadata, table, write_json, yardstick_ms

AXES = (1.0, 0.7, 0.45)
LEVELS = (4, 5, 6)
PIAL = DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz"
LIVER = DATA / "organs_hubmap" / "VH_M_Liver.glb"
GAP = 0.05  # directions are scored where k1 − k2 > GAP · max(k1)


def _use_src(src: str) -> None:
    """Import sline_widget from `src` (a checkout's src/) rather than an installed copy."""
    sys.path.insert(0, str(Path(src).resolve()))


# -- the ellipsoid and its exact curvature ----------------------------------------------------------------------
def ellipsoid_mesh(level: int):
    import numpy as np
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=level)
    u = np.asarray(s.vertices)
    u = u / np.linalg.norm(u, axis=1)[:, None]
    return u * np.array(AXES), np.asarray(s.faces, dtype=np.int32)


def project(p, axes=AXES):
    """The closest points of the ellipsoid to the points p (n, 3): q_i = a_i² p_i/(a_i² + t), t the root above
    −min a_i² of Σ (a_i p_i/(a_i² + t))² = 1, by Newton from t = 0 (the vertices here lie on the surface up to
    rounding, so t ≈ 0 and the projection only removes that)."""
    import numpy as np

    a2 = np.square(axes)
    t = np.zeros(len(p))
    for _ in range(100):
        d = a2 + t[:, None]
        g = np.sum(a2 * p * p / (d * d), axis=1) - 1.0
        dg = -2.0 * np.sum(a2 * p * p / (d * d * d), axis=1)
        step = g / dg
        t = np.maximum(t - step, -a2.min() * (1 - 1e-12))
        if np.all(np.abs(step) <= 1e-15 * (1 + np.abs(t))):
            break
    return a2 * p / (a2 + t[:, None])


def ellipsoid_truth(p, axes=AXES):
    """k1 ≥ k2, e1 and n at the projections of p onto the ellipsoid, from its fundamental forms there."""
    import numpy as np

    q = project(p, axes)
    a2 = np.square(axes)
    grad = 2 * q / a2
    g = np.linalg.norm(grad, axis=1)
    n = grad / g[:, None]
    # an orthonormal tangent basis (any: II is diagonalised below)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(n, t1)
    hess = 2 / a2  # ∇²F is diagonal
    # I = identity in (t1, t2); II_ij = t_iᵀ ∇²F t_j / |∇F|
    L = np.sum(t1 * hess * t1, axis=1) / g
    M = np.sum(t1 * hess * t2, axis=1) / g
    N = np.sum(t2 * hess * t2, axis=1) / g
    mean, rad = 0.5 * (L + N), np.hypot(0.5 * (L - N), M)
    phi = 0.5 * np.arctan2(2 * M, L - N)
    e1 = np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2
    return mean + rad, mean - rad, e1, n


# -- the methods -------------------------------------------------------------------------------------------------
def ours(v, f):
    from sline_widget.geometry import SurfaceFields, clear_cache

    clear_cache()
    fl = SurfaceFields.compute(v, f, smoothing=0, show_progress=False)
    return fl.k1, fl.k2, fl.e1


def libigl(v, f):
    import igl
    import numpy as np
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=2)  # libigl's sign on an outward unit sphere
    sign = 1.0 if igl.principal_curvature(np.asarray(s.vertices), np.asarray(s.faces))[2].mean() > 0 else -1.0
    pd1, pd2, pv1, pv2, _ = igl.principal_curvature(v, f.astype(np.int64))
    pv1, pv2 = sign * pv1, sign * pv2
    swap = np.abs(pv2) > np.abs(pv1)  # ordered by magnitude, as ours
    k1, k2 = np.where(swap, pv2, pv1), np.where(swap, pv1, pv2)
    return k1, k2, np.where(swap[:, None], pd2, pd1)


def ring_classes(f, n: int) -> dict:
    """Vertex masks by the number of edges to the nearest valence-5 vertex: 0, 1–2, 3 or more."""
    import numpy as np
    import scipy.sparse as sp

    i, j = f[:, [0, 1, 2]].ravel(), f[:, [1, 2, 0]].ravel()
    adj = sp.csr_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    dist = np.full(n, 3)
    reached = np.bincount(f.ravel(), minlength=n) == 5
    dist[reached] = 0
    for k in (1, 2):
        reached = reached | ((adj @ reached.astype(float)) > 0)
        dist[reached & (dist == 3)] = np.minimum(dist[reached & (dist == 3)], k)
    return {"valence5": dist == 0, "rings_1_2": (dist == 1) | (dist == 2), "farther": dist == 3}


def score(method: str, level: int) -> dict:
    import numpy as np

    v, f = ellipsoid_mesh(level)
    t = time.perf_counter()
    k1, k2, e1 = (libigl if method == "libigl" else ours)(v, f)
    seconds = time.perf_counter() - t
    t1, t2, te1, _ = ellipsoid_truth(v)
    top = float(np.abs(t1).max())
    d1, d2 = np.abs(k1 - t1) / top, np.abs(k2 - t2) / top
    e1 = e1 / np.linalg.norm(e1, axis=1)[:, None]
    angle = np.degrees(np.arccos(np.clip(np.abs(np.sum(e1 * te1, axis=1)), 0, 1)))
    scored = (t1 - t2) > GAP * top
    classes = ring_classes(f, len(v))
    worst = int(np.argmax(np.maximum(d1, d2)))
    return {
        "method": method,
        "faces": len(f),
        "vertices": len(v),
        "seconds": seconds,
        "k1_max": float(d1.max()),
        "k1_median": float(np.median(d1)),
        "k2_max": float(d2.max()),
        "k2_median": float(np.median(d2)),
        "dir_max_deg": float(angle[scored].max()),
        "dir_median_deg": float(np.median(angle[scored])),
        "dir_scored_vertices": int(scored.sum()),
        "k_max_by_class": {k: float(np.maximum(d1, d2)[m].max()) for k, m in classes.items()},
        "dir_max_deg_by_class": {k: float(angle[m & scored].max()) for k, m in classes.items() if (m & scored).any()},
        "worst_vertex_class": next(k for k, m in classes.items() if m[worst]),
    }


# -- timing ------------------------------------------------------------------------------------------------------
def load_parts(which: str) -> list:
    import warnings

    import sline_widget as sw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = sw.Scene()
        scene.add(str(PIAL if which == "cortex" else LIVER))
    return [scene[n].mesh for n in scene.names]


def time_fields(which: str, repeat: int) -> dict:
    from sline_widget.geometry import RENDER_SMOOTHING, SurfaceFields, clear_cache

    parts = load_parts(which)
    out: dict = {"faces": sum(len(m.faces) for m in parts), "parts": len(parts)}
    for label, sigma in (("render", RENDER_SMOOTHING), ("exact", 0.0)):
        for m in parts:  # warm up (imports, first-touch of the thread pool)
            SurfaceFields.compute(m, smoothing=sigma, show_progress=False)
        runs, cpu = [], []
        for _ in range(repeat):
            clear_cache()
            t, c = time.perf_counter(), time.process_time()
            for m in parts:
                SurfaceFields.compute(m, smoothing=sigma, show_progress=False)
            runs.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        out[label], out[label + "_cpu"] = runs, cpu
    return out


def child(args) -> dict:
    _use_src(args.src)
    if args.child == "accuracy":
        return score(args.method, args.level)
    return time_fields(args.mesh, args.repeat)


def run_child(src: str, *extra: str) -> dict:
    out = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--src", src, *extra],
        capture_output=True,
        text=True,
        check=True,
        cwd=HERE,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5k and 20k faces only, no timing")
    ap.add_argument("--baseline", metavar="DIR", help="another checkout, measured and timed alongside")
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds (each a fresh process per checkout)")
    ap.add_argument("--child", choices=("accuracy", "timing"), help=argparse.SUPPRESS)
    ap.add_argument("--src", default=str(HERE.parent / "src"), help=argparse.SUPPRESS)
    ap.add_argument("--method", help=argparse.SUPPRESS)
    ap.add_argument("--level", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--mesh", help=argparse.SUPPRESS)
    ap.add_argument("--repeat", type=int, default=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args)))
        return 0
    _use_src(args.src)
    sources = {"ours": args.src}
    if args.baseline:
        sources["baseline"] = str(Path(args.baseline).resolve() / "src")
    try:
        import igl  # noqa: F401

        has_igl = True
    except ImportError:
        print("libigl is not installed (pip install libigl): measuring sline_widget only")
        has_igl = False
    levels = LEVELS[:2] if args.quick else LEVELS
    load_before = os.getloadavg()
    rows = []
    for level in levels:
        for method, src in [*sources.items(), *([("libigl", args.src)] if has_igl else [])]:
            row = run_child(src, "--child", "accuracy", "--method", method, "--level", str(level))
            rows.append(row)
            print(f"  {method:8s} {row['faces']:>6,d} faces  k1 max {row['k1_max']:.2e}", flush=True)
    shown = [
        {
            "faces": f"{r['faces']:,}",
            "method": r["method"],
            **{k: f"{r[k]:.2e}" for k in ("k1_max", "k1_median", "k2_max", "k2_median")},
            "dmax": f"{r['dir_max_deg']:.2f}",
            "dmed": f"{r['dir_median_deg']:.3f}",
            **{f"c_{k}": f"{x:.1e}" for k, x in r["k_max_by_class"].items()},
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
                ("k1_max", "k1 max"),
                ("k1_median", "k1 median"),
                ("k2_max", "k2 max"),
                ("k2_median", "k2 median"),
                ("dmax", "e1 max °"),
                ("dmed", "e1 median °"),
                ("c_valence5", "max: val. 5"),
                ("c_rings_1_2", "1-2 rings off"),
                ("c_farther", "farther"),
            ],
        )
    )
    print("errors relative to max k1; e1 where k1 − k2 > 5% of max k1")
    convergence = {}
    for method in {r["method"] for r in rows}:
        mine = sorted((r for r in rows if r["method"] == method), key=lambda r: r["faces"])
        convergence[method] = {
            "k1_max_ratio_first_to_last": mine[0]["k1_max"] / mine[-1]["k1_max"],
            "k2_max_ratio_first_to_last": mine[0]["k2_max"] / mine[-1]["k2_max"],
        }
    print(
        "largest-error ratio, coarsest / finest:",
        {k: round(v["k1_max_ratio_first_to_last"], 1) for k, v in convergence.items()},
    )

    timing = []
    if not args.quick:
        yard = [yardstick_ms()]
        for which in ("cortex", "liver"):
            kinds = ("render", "exact", "render_cpu", "exact_cpu")
            runs: dict = {name: {k: [] for k in kinds} for name in sources}
            info = {}
            for _ in range(args.rounds):
                for name, src in sources.items():  # A, B, A, B, …
                    out = run_child(src, "--child", "timing", "--mesh", which, "--repeat", "3")
                    info = {"faces": out["faces"], "parts": out["parts"]}
                    for k in kinds:
                        runs[name][k] += out[k]
            for name in sources:
                timing.append(
                    {
                        "mesh": which,
                        "source": name,
                        **info,
                        **{f"{k}_min_s": min(runs[name][k]) for k in kinds},
                        **{f"{k}_median_s": median(runs[name][k]) for k in kinds},
                        "runs": runs[name],
                    }
                )
        yard.append(yardstick_ms())
        print()
        print(
            table(
                [
                    {**t, "faces": f"{t['faces']:,}", **{k: f"{v * 1e3:.0f}" for k, v in t.items() if k.endswith("_s")}}
                    for t in timing
                ],
                [
                    ("mesh", "mesh"),
                    ("source", "checkout"),
                    ("faces", "faces"),
                    ("parts", "parts"),
                    ("render_min_s", "σ=1 min ms"),
                    ("render_median_s", "σ=1 median ms"),
                    ("exact_min_s", "σ=0 min ms"),
                    ("exact_median_s", "σ=0 median ms"),
                    ("render_cpu_min_s", "σ=1 CPU min ms"),
                    ("exact_cpu_min_s", "σ=0 CPU min ms"),
                ],
            )
        )
        print(f"yardstick before/after: {yard} ms")
    load = [round(x, 2) for x in load_before + os.getloadavg()]
    print(f"load average (1, 5, 15 min) before {load[:3]}, after {load[3:]}")
    path = write_json(
        "curvature",
        {
            "benchmark": "curvature",
            "quick": args.quick,
            "mesh": f"icosphere (subdivisions {list(levels)}) scaled onto the ellipsoid with semi-axes {AXES}",
            "sources": sources,
            **metadata(),
            "load_average_before_after": load,
            "accuracy": rows,
            "convergence": convergence,
            "timing": timing,
            "yardstick_ms_before_after": yard if timing else None,
        },
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
