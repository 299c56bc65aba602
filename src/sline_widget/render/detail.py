"""Level of detail for the frames streamed while the user drags: decimated copies of the meshes, so that a
CPU renderer draws a bounded number of faces (as VTK's LOD actors and ParaView's LOD threshold do).

The copies (`Mesh.decimated`) are made once per mesh and level. `prepare` makes them on a background thread,
so a first drag over a large scene is never held up; `reduced_meshes` is what a frame draws from.
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import ThreadPoolExecutor

MIN_FACES = 2000  # a structure is never decimated below this

_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sline-widget-detail")
_pending: dict = {}
_lock = threading.Lock()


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
    out = {s.name: (s.mesh, max(_level(len(s.mesh.faces) * keep), MIN_FACES)) for s in shown}
    return {name: (mesh, n) for name, (mesh, n) in out.items() if n < len(mesh.faces)}


def reduced_meshes(scene, max_faces: int | None) -> dict:
    """{name: decimated mesh} for a frame drawn with at most about `max_faces` faces (made now if need be)."""
    return {name: mesh.decimated(n) for name, (mesh, n) in targets(scene, max_faces).items()}


def prepare(scene, max_faces: int | None, wait: bool = False) -> bool:
    """Whether the decimated copies for `max_faces` are ready; if not, make them on a background thread
    (or now, with `wait`)."""
    missing = [(mesh, n) for mesh, n in targets(scene, max_faces).values() if not mesh.has_decimated(n)]
    if not missing:
        return True
    key = tuple((mesh.digest, n) for mesh, n in missing)
    with _lock:
        job = _pending.get(key)
        if job is None or job.done():
            job = _pending[key] = _pool.submit(lambda: [mesh.decimated(n) for mesh, n in missing])
    if wait:
        job.result()
        return True
    return False
