"""How evenly the picture changes along the Γ slider: the issue's seamlessness measure, over the whole sweep and
per stage.

    python benchmarks/sweep.py            # cortex and liver capsule, 160×120 and 512×384 (~2 min)
    python benchmarks/sweep.py --quick    # 160×120 only

For a fixed view, Γ from 0 to 5 in steps of 0.02 (`sw.render`, 4× MSAA); per step the mean absolute change of
the RGB image (0–255). Reported: the largest step over the median step of the whole sweep (the issue asks for at
most 4), the same within each stage (Γ in [k, k+1), which tests/test_hatching.py asserts), each stage's median
step, and where the largest step lies; and the change between the stage images themselves (Γ = k → k+1) with
the least max/median any monotone sweep through those images could reach (`least_ratio`): above 4, no easing
within the stages can meet the issue's criterion while Γ = 0 … 5 keep the paper's stage images (Eq. 7). Meshes:
the fsaverage5 left pial surface (lateral view) and the HuBMAP male liver's capsule alone, as in
benchmarks/flicker.py. Writes benchmarks/results/sweep.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import itertools

import numpy as np
from _common import metadata, table, write_json
from flicker import LIVER, scene_of

GAMMAS = np.round(np.arange(0, 5.0001, 0.02), 4)
STEPS_PER_STAGE = 50


def least_ratio(stage_changes) -> float:
    """The smallest max/median step that any sweep through the same stage images (Γ = 0, 1, …, 5) can have
    when every pixel changes monotonically within a stage, so the steps of stage k sum to D_k = mean |I_k+1 −
    I_k|. The largest step is at least max D_k / 50; a median of M needs half the 250 steps ≥ M, and stage k
    holds at most min(50, D_k / M) of them, so M ≤ M*, the largest M with Σ_k min(50, D_k / M) ≥ 125."""
    d = np.asarray(stage_changes, float)
    n = STEPS_PER_STAGE
    half = len(d) * n / 2
    lo, hi = 0.0, d.max() / n * 1.0000001
    for _ in range(100):  # bisection: the count falls as M grows
        m = (lo + hi) / 2
        lo, hi = (m, hi) if np.minimum(n, d / m).sum() >= half else (lo, m)
    return float(d.max() / n / lo) if lo > 0 else float("inf")


def sweep(which: str, width: int, height: int) -> dict:
    import sline_widget as sw

    scene, name = scene_of(which)
    frames = []
    t = time.perf_counter()
    for g in GAMMAS:
        scene[name].gamma = float(g)
        frames.append(sw.render(scene, width, height)[..., :3].astype(np.int16))
    wall = time.perf_counter() - t
    steps = np.array([np.abs(a - b).mean() for a, b in itertools.pairwise(frames)])
    anchors = [frames[STEPS_PER_STAGE * k] for k in range(6)]
    stage_changes = [float(np.abs(a - b).mean()) for a, b in itertools.pairwise(anchors)]
    per_stage = [steps[50 * k : 50 * (k + 1)] for k in range(5)]
    k = int(steps.argmax())
    return {
        "mesh": f"{which} ({len(scene[name].mesh.faces)} faces)",
        "size": f"{width}x{height}",
        "max_over_median": float(steps.max() / np.median(steps)),
        "stage_changes": stage_changes,
        "least_possible_ratio": least_ratio(stage_changes),
        "max_step_at_gamma": float(GAMMAS[k]),
        "max_step": float(steps.max()),
        "median_step": float(np.median(steps)),
        "stage_medians": [float(np.median(s)) for s in per_stage],
        "stage_max_over_median": [float(s.max() / np.median(s)) for s in per_stage],
        "steps": steps.tolist(),
        "render_s": wall,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    sizes = [(160, 120)] if args.quick else [(160, 120), (512, 384)]
    meshes = ["cortex"] + (["liver"] if LIVER.exists() else [])
    rows = [sweep(m, w, h) for m in meshes for w, h in sizes]
    f = lambda xs: " ".join(f"{x:.2f}" for x in xs)
    print("\nΓ 0 → 5 in steps of 0.02, mean |ΔRGB| per step (0–255); the issue's goal: max / median ≤ 4\n")
    print(
        table(
            [
                {
                    "mesh": r["mesh"],
                    "size": r["size"],
                    "ratio": f"{r['max_over_median']:.1f}",
                    "at": f"{r['max_step_at_gamma']:.2f}",
                    "medians": f(r["stage_medians"]),
                    "within": f(r["stage_max_over_median"]),
                    "changes": f(r["stage_changes"]),
                    "least": f"{r['least_possible_ratio']:.1f}",
                }
                for r in rows
            ],
            [
                ("mesh", "mesh"),
                ("size", "size"),
                ("ratio", "max/median, whole sweep"),
                ("at", "largest step from Γ"),
                ("medians", "median step per stage 0-1 … 4-5"),
                ("within", "max/median within each stage"),
                ("changes", "stage image change D_k"),
                ("least", "least max/median possible"),
            ],
        )
    )
    path = write_json(
        "sweep", {"benchmark": "gamma sweep", **metadata(), "gammas": GAMMAS.tolist(), "rows": rows, "notes": __doc__}
    )
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
