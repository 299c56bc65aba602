"""Shared bits of the benchmark scripts: machine metadata, plain tables, JSON output."""

from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
# $SLINE_DATA, else ../shared/data beside the project (as tests/test_notebooks.py looks), else this machine's
_BESIDE = Path(__file__).resolve().parents[2] / "shared" / "data"
DATA = Path(os.environ.get("SLINE_DATA") or (_BESIDE if _BESIDE.exists() else "/work/shared/data"))


def metadata() -> dict:
    import sline_widget as sw

    try:
        gl = sw.gl_info()
    except Exception as e:  # no GL: still record the rest
        gl = {"renderer": f"unavailable ({type(e).__name__}: {e})"}
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "gl_renderer": gl.get("renderer"),
        "gl_version": gl.get("version"),
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "machine": platform.machine(),
        "processor": _cpu_model(),
        "python": platform.python_version(),
        "sline_widget": getattr(sw, "__version__", "?"),
    }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _count(n: int) -> float:
    t = time.perf_counter()
    i = 0
    while i < n:
        i += 1
    return (time.perf_counter() - t) * 1e3


def yardstick_ms() -> float:
    """How fast the machine is at the moment: the slower of two pure-Python loops of 2 million increments, run
    at once (one per core of this 2-core machine), in ms. The shared host runs the same code up to twice as
    slowly at times without reporting steal time; a figure is comparable only to one taken at a similar
    yardstick."""
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(2) as pool:
        return round(max(pool.map(_count, [2_000_000] * 2)), 1)


def timed(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def median(xs):
    return statistics.median(xs) if xs else None


def table(rows: list[dict], columns: list[tuple[str, str]]) -> str:
    """columns: (key, header). Values are printed as given (format them before)."""
    cells = [[h for _, h in columns]] + [["" if r.get(k) is None else str(r.get(k)) for k, _ in columns] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(columns))]
    lines = [
        "  ".join(c[i].ljust(widths[i]) if i == 0 else c[i].rjust(widths[i]) for i in range(len(columns)))
        for c in cells
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def mesh_summary(meshes: dict) -> dict:
    """{label: n, faces, vertices, closed, build_s} of the benchmark meshes ({label: {"n", "mesh", "build_s"}})."""
    return {
        k: {
            "n": v["n"],
            "faces": len(v["mesh"].faces),
            "vertices": len(v["mesh"].vertices),
            "closed": v["mesh"].is_closed,
            "build_s": v["build_s"],
        }
        for k, v in meshes.items()
    }


def write_json(name: str, payload: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(payload, indent=2, default=_jsonable))
    return path


def _jsonable(o):
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:
        pass
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
