"""Time `Scene.add_labels` on a synthetic 256³ label map with 20 labels (goal: under 10 s on this machine).

    python benchmarks/labels.py              # median of 3 runs
    python benchmarks/labels.py --quick      # 1 run
    python benchmarks/labels.py --size 128   # a smaller volume

The volume: 20 ellipsoids of random size (10–45 voxels across each half axis), orientation and place, later ones
overwriting earlier ones where they overlap, so labels touch and cut into each other as organs in a whole-body
segmentation do; 1.2 × 1.0 × 1.5 mm voxels under an oblique affine. Prints a table and writes
benchmarks/results/labels.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import median, metadata, table, write_json, yardstick_ms


def phantom(size: int = 256, n_labels: int = 20, seed: int = 19) -> np.ndarray:
    rng = np.random.default_rng(seed)
    volume = np.zeros((size,) * 3, np.uint8)
    scale = size / 256
    for value in range(1, n_labels + 1):
        half = rng.uniform(10, 45, 3) * scale
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        centre = rng.uniform(0.25, 0.75, 3) * size
        reach = half.max()
        lo = np.maximum(np.floor(centre - reach), 0).astype(int)
        hi = np.minimum(np.ceil(centre + reach) + 1, size).astype(int)
        idx = np.stack(np.meshgrid(*[np.arange(a, b) for a, b in zip(lo, hi)], indexing="ij"), axis=-1)
        local = (idx - centre) @ rotation / half
        inside = (local**2).sum(axis=-1) <= 1
        volume[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]][inside] = value
    return volume


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 run instead of 3")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--labels", type=int, default=20)
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3

    import sline_widget as sw

    volume = phantom(args.size, args.labels)
    affine = np.array(
        [
            [1.2 * np.cos(0.3), -np.sin(0.3), 0.0, -150.0],
            [1.2 * np.sin(0.3), np.cos(0.3), 0.0, -130.0],
            [0.0, 0.0, 1.5, -190.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    present = int(len(np.unique(volume)) - 1)
    yard = yardstick_ms()
    runs, faces = [], 0
    for _ in range(repeat):
        scene = sw.Scene()
        t = time.perf_counter()
        added = scene.add_labels(volume, affine=affine)
        runs.append(time.perf_counter() - t)
        faces = sum(len(s.mesh.faces) for s in added)
    meta = metadata()
    row = {
        "volume": f"{args.size}³",
        "labels": present,
        "structures": len(added),
        "faces": faces,
        "median_s": median(runs),
        "runs": runs,
    }
    print(
        f"\nScene.add_labels — median of {repeat} run(s); {meta['cpu_count']} CPUs ({meta['processor']}); "
        f"yardstick {yard} ms; {meta['date']}"
    )
    print(
        table(
            [dict(row, s=f"{row['median_s']:.2f}")],
            [("volume", "volume"), ("labels", "labels"), ("faces", "faces"), ("s", "seconds")],
        )
    )
    out = write_json(
        "labels", {"benchmark": "labels", "repeat": repeat, "yardstick_ms": yard, **meta, "results": [row]}
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
