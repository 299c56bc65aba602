"""Level of detail for the frames streamed while the user drags: decimated copies of the meshes, so that a
CPU renderer draws a bounded number of faces (as VTK's LOD actors and ParaView's LOD threshold do).

The copies (`Mesh.decimated`) are made once per mesh and level. `prepare` makes them, and the curvature fields
the renderer draws them with, on a background thread, so a first drag over a large scene is never held up;
`reduced_meshes` is what a frame draws from.
"""

from __future__ import annotations

import math
import threading
import time
import weakref
from concurrent.futures import ThreadPoolExecutor

MIN_FACES = 2000  # a structure is never decimated below this, nor below MIN_SHARE of a smaller budget
# a twentieth of the budget: at the default 40,000 faces the floor is MIN_FACES; the widget's smaller streamed
# frames (`streaming.FrameBudget`) cut the budget with their pixels, and with it the floor, without which the
# small structures of an atlas keep most of its faces (the HuBMAP liver's 26 kept 27,700 of 60,400 at 10,000)
MIN_SHARE = 1 / 20

_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sline-widget-detail")
_jobs: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # mesh → {faces: the job making that copy}
_lock = threading.Lock()
_worker: list[int] = []  # the pool's thread, once it has run a job (its CPU clock: `busy_ms`)


def _level(faces: float) -> int:
    """Face counts rounded down to powers of √2, so a level is reused from frame to frame."""
    return int(2 ** (math.floor(2 * math.log2(max(faces, 1))) / 2))


def targets(scene, max_faces: int | None) -> dict:
    """{name: (mesh, faces)} of the shown structures to decimate so that they have about `max_faces` faces
    in all, each cut by the same fraction."""
    if max_faces is None:
        return {}
    shown = [s for s in scene if s.visible and s.opacity > 0]
    total = sum(len(s.mesh.faces) for s in shown)
    if total <= max_faces:
        return {}
    keep = max_faces / total
    floor = min(MIN_FACES, max(round(max_faces * MIN_SHARE), 4))
    out = {s.name: (s.mesh, max(_level(len(s.mesh.faces) * keep), floor)) for s in shown}
    # a copy is made where it is a level (√2) coarser at least: one that kept nearly all faces would cost its
    # decimation, fields and buffers for next to nothing drawn the less
    return {name: (mesh, n) for name, (mesh, n) in out.items() if n * math.sqrt(2) <= len(mesh.faces)}


def reduced_meshes(scene, max_faces: int | None) -> dict:
    """{name: decimated mesh} for a frame drawn with at most about `max_faces` faces (made now if need be)."""
    return {name: mesh.decimated(n) for name, (mesh, n) in targets(scene, max_faces).items()}


def busy_ms() -> float:
    """The CPU time the background thread has taken so far, in ms (0 before its first job): frame timings
    in the process's CPU time leave it out."""
    if not _worker:
        return 0.0
    try:
        return time.clock_gettime(time.pthread_getcpuclockid(_worker[0])) * 1e3
    except (AttributeError, OSError):  # no per-thread clocks here
        return 0.0


def _make(mesh, faces: int):
    """The decimated copy, with the curvature fields the renderer draws it with (kept on the copy)."""
    if not _worker:
        _worker.append(threading.get_ident())
    reduced = mesh.decimated(faces)
    if reduced is not mesh:
        reduced.render_fields(show_progress=False)
    return reduced


def prepare(scene, max_faces: int | None, wait: bool = False) -> bool:
    """Whether the decimated copies for `max_faces` are ready; if not, make them on a background thread
    (or now, with `wait`). A copy that failed is not tried again: frames keep that structure's full mesh."""
    jobs = []
    with _lock:
        for mesh, n in targets(scene, max_faces).values():
            of_mesh = _jobs.setdefault(mesh, {})
            if n not in of_mesh:
                of_mesh[n] = _pool.submit(_make, mesh, n)
            jobs.append(of_mesh[n])
    if wait:
        for job in jobs:
            job.result()
        return True
    return all(job.done() and job.exception() is None for job in jobs)


def ready(scene, max_faces: int | None) -> bool:
    """Whether the decimated copies for `max_faces` are made, without starting any."""
    with _lock:
        for mesh, n in targets(scene, max_faces).values():
            job = _jobs.get(mesh, {}).get(n)
            if job is None or not job.done() or job.exception() is not None:
                return False
    return True
