"""The first frames of a drag, with and without the warm-up (`SlineWidget._warm`, docs/streaming.md).

    python benchmarks/warm_up.py             # the HuBMAP liver at Γ 3.5, 3 fresh kernels each way (~2 min)
    python benchmarks/warm_up.py --runs 5

Each run is a fresh process (its shader programs not yet compiled): a widget of the liver's 26 structures at Γ 3.5
(640 × 480, the defaults otherwise), its first lossless frame drawn, its decimated copies made; then, "warm",
the widget's warm-up, or, "cold", nothing; then 20 streamed frames while the camera turns 3° a frame, as a drag's
would be drawn (`_render(lossless=False)`, no browser). Runs alternate cold, warm, cold, … The figures: the
first streamed frame, the first three together, the median of the last ten (ms, wall and process CPU), and how
long the warm-up itself took. Writes benchmarks/results/warm_up.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import metadata, write_json

FRAMES = 20


def run(warm: bool) -> dict:
    from structures import atlas_scene, set_gamma

    from sline_widget.rendering import detail
    from sline_widget.widget import SlineWidget

    scene = atlas_scene("liver")
    set_gamma(scene, 3.5)
    w = SlineWidget(scene)
    cut = w._interactive_faces()[1]
    if cut is not None:
        detail.prepare(scene, cut, wait=True)
    t = time.perf_counter()
    if warm:
        assert w._warm()
    warm_ms = (time.perf_counter() - t) * 1e3
    wall, cpu = [], []
    for _ in range(FRAMES):
        cam = scene.camera
        scene.camera = type(cam)(
            target=cam.target,
            azimuth=cam.azimuth + 3,
            elevation=cam.elevation,
            distance=cam.distance,
            fov=cam.fov,
            orthographic=cam.orthographic,
            up=cam.up,
        )
        t, c = time.perf_counter(), time.process_time()
        w._render(lossless=False)
        wall.append((time.perf_counter() - t) * 1e3)
        cpu.append((time.process_time() - c) * 1e3)
    return {
        "warm": warm,
        "warm_up_ms": round(warm_ms, 1),
        "first_ms": round(wall[0], 1),
        "first_three_ms": round(sum(wall[:3]), 1),
        "rest_median_ms": round(statistics.median(wall[-10:]), 1),
        "first_cpu_ms": round(cpu[0], 1),
        "first_three_cpu_ms": round(sum(cpu[:3]), 1),
        "rest_median_cpu_ms": round(statistics.median(cpu[-10:]), 1),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--worker", choices=["cold", "warm"], help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        print(json.dumps(run(args.worker == "warm")))
        return 0
    rows = []
    for _ in range(args.runs):
        for mode in ("cold", "warm"):
            worker = [sys.executable, os.path.abspath(__file__), "--worker", mode]
            out = subprocess.run(worker, capture_output=True, text=True, check=True)
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(rows[-1], flush=True)
    summary = {}
    for mode in (False, True):
        mine = [r for r in rows if r["warm"] is mode]
        summary["warm" if mode else "cold"] = {
            k: round(statistics.median(r[k] for r in mine), 1) for k in mine[0] if k != "warm"
        }
    for mode, figures in summary.items():
        print(mode, figures)
    write_json("warm_up", {"meta": metadata(), "rows": rows, "median": summary})
    return 0


if __name__ == "__main__":
    sys.exit(main())
