"""Time `sline_widget.io.load(path)` (read + clean; for molecules also the surface) on every shared data file.

    python benchmarks/load.py            # median of 3 runs per file
    python benchmarks/load.py --quick    # 1 run per file

Prints a table and writes benchmarks/results/load.json. Data: /work/shared/data (or $SLINE_DATA).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("TQDM_DISABLE", "1")  # molecules draw progress bars; keep the table readable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import contextlib

from _common import DATA, median, metadata, table, write_json

SUFFIXES = (".glb", ".vtk", ".gii.gz", ".pdb", ".pdb.gz", ".cif.gz")
NOT_SURFACES = {"sulc_left.gii.gz": "not a surface"}  # per-vertex data (sulcal depth), no mesh


def files():
    return sorted(
        (p for p in DATA.rglob("*") if p.is_file() and p.name.lower().endswith(SUFFIXES)),
        key=lambda p: (p.parent.name, p.name),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 run per file instead of 3")
    ap.add_argument("--repeat", type=int, default=None)
    args = ap.parse_args(argv)
    repeat = args.repeat or (1 if args.quick else 3)

    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent (set SLINE_DATA to the shared data folder)")
        return 0

    from sline_widget import LoadError
    from sline_widget.io import load

    paths = files()
    # import every reader once (trimesh/nibabel/gemmi/... imports are not the files' cost)
    for p in paths:
        if p.name not in NOT_SURFACES and p.stat().st_size < 50_000:
            with contextlib.suppress(Exception):
                load(p)
            if p.suffix == ".vtk":
                break

    rows = []
    t_all = time.perf_counter()
    for p in paths:
        row = {
            "file": f"{p.parent.name}/{p.name}",
            "bytes": p.stat().st_size,
            "runs": [],
            "parts": None,
            "vertices": None,
            "faces": None,
            "status": "ok",
        }
        if p.name in NOT_SURFACES:
            row["status"] = NOT_SURFACES[p.name]
            rows.append(row)
            print(f"  {row['file']}: {row['status']}", flush=True)
            continue
        for _ in range(repeat):
            t = time.perf_counter()
            try:
                parts = load(p)
            except LoadError as e:
                row["runs"].append(time.perf_counter() - t)
                row["status"] = f"LoadError: {e}"
                break
            except Exception as e:  # a benchmark records, it does not crash
                row["runs"].append(time.perf_counter() - t)
                row["status"] = f"{type(e).__name__}: {e}"
                break
            row["runs"].append(time.perf_counter() - t)
            row["parts"] = len(parts)
            row["vertices"] = int(sum(len(x.mesh.vertices) for x in parts))
            row["faces"] = int(sum(len(x.mesh.faces) for x in parts))
        row["median_s"] = median(row["runs"])
        rows.append(row)
        print(f"  {row['file']}: {row['median_s'] * 1e3:.0f} ms", flush=True)
    wall = time.perf_counter() - t_all

    meta = metadata()
    print(
        f"\nsline_widget.io.load — median of {repeat} run(s); {meta['gl_renderer']}; "
        f"{meta['cpu_count']} CPUs ({meta['processor']}); {meta['date']}"
    )
    fmt = [
        dict(
            r,
            ms=(f"{r['median_s'] * 1e3:.1f}" if r.get("median_s") is not None and r["status"] == "ok" else ""),
            status=(r["status"] if len(r["status"]) < 70 else r["status"][:67] + "..."),
        )
        for r in rows
    ]
    print(
        table(
            fmt,
            [
                ("file", "file"),
                ("ms", "load ms"),
                ("parts", "parts"),
                ("vertices", "vertices"),
                ("faces", "faces"),
                ("status", "status"),
            ],
        )
    )
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"total of medians: {sum(r['median_s'] for r in ok):.2f} s over {len(ok)} files; wall {wall:.1f} s")
    out = write_json(
        "load",
        {
            "benchmark": "load",
            "repeat": repeat,
            "quick": args.quick,
            "data": str(DATA),
            **meta,
            "results": rows,
            "wall_s": wall,
        },
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
