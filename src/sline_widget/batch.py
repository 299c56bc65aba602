"""Many frames at once: `render_many` runs `render` jobs in worker processes through any `concurrent.futures`
executor — a process pool by default, a dask.distributed client's executor or Ray's for a cluster.

Each worker process makes its own EGL context on its first job (rendering/context.py) and keeps it for the next,
so a worker pays for its context and shader compilation once. The pool's processes are spawned, not forked: a
child forked from a process that holds a GL context inherits driver state it cannot use. Rendering is
deterministic, so the images are the same as those of `render` in this process, byte for byte.
"""

from __future__ import annotations

import inspect
import multiprocessing
import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sized
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

import numpy as np

from .progress import progress as progress_bar
from .rendering import render
from .scene import Scene

JOB_KEYS = tuple(inspect.signature(render).parameters)
_render_lock = threading.Lock()  # one GL context per process: a worker with several threads renders in turn


def render_many(
    jobs: Iterable[dict], executor: Executor | None = None, *, workers: int | None = None, progress: bool = True
) -> Iterator[np.ndarray]:
    """Render every job in worker processes; yields the images in the jobs' order.

    jobs : dicts of `render`'s keyword arguments (``scene=``, ``width=``, ``height=``, ``transparent=``, …). The
        scene is a `Scene` (sent to the worker, with the curvature it has computed) or a function of no arguments
        that returns one, called in the worker, so loading and surfacing run in parallel too; it must pickle (a
        module-level function or a ``functools.partial`` of one for a process pool). On a cluster a function
        that loads the files travels lighter than a scene with its meshes.
    executor : any `concurrent.futures.Executor`: ``client.get_executor()`` of a dask.distributed `Client`, Ray's
        executor, a pool of your own. None makes a process pool of `workers` processes (default: the CPU count)
        and shuts it down at the end.
    progress : show a progress bar once the jobs run for more than a second.

    The jobs are read as the images are taken, with at most two per worker waiting, so a generator of a
    thousand scenes is not held in memory at once. A job that fails raises its error when its image is due,
    naming the job.

    >>> scenes = (brain(path) for path in sorted(Path("cohort").glob("*.vtk")))
    >>> for path, img in zip(paths, sw.render_many({"scene": s, "width": 800, "height": 600} for s in scenes)):
    ...     Image.fromarray(img).save(path.with_suffix(".png"))
    """
    total = len(jobs) if isinstance(jobs, Sized) else None
    images = map_ordered(_render_job, (_checked(i, job) for i, job in enumerate(jobs)), executor, workers=workers)
    return progress_bar(images, desc="rendering", total=total, show=progress)


def map_ordered(
    fn: Callable, items: Iterable, executor: Executor | None = None, *, workers: int | None = None
) -> Iterator[Any]:
    """`fn(item)` for every item on `executor` (None: a spawned process pool of `workers`), in the items' order,
    with at most two items per worker submitted ahead."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
    if executor is not None and not isinstance(executor, Executor) and not callable(getattr(executor, "submit", None)):
        raise ValueError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    return _ordered(fn, items, executor, workers)


def _ordered(fn: Callable, items: Iterable, given: Executor | None, workers: int | None) -> Iterator[Any]:
    if given is None:
        workers = workers or os.cpu_count() or 1
        executor: Executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    else:
        executor = given
    ahead = 2 * (workers or getattr(executor, "_max_workers", None) or os.cpu_count() or 1)
    pending: deque[tuple[int, Future]] = deque()
    try:
        for index, item in enumerate(items):
            pending.append((index, executor.submit(fn, item)))
            if len(pending) >= ahead:
                yield _result(*pending.popleft())
        while pending:
            yield _result(*pending.popleft())
    finally:
        for _, future in pending:  # stopped early, or a job failed: the rest is not wanted
            future.cancel()
        if given is None:
            executor.shutdown(wait=True, cancel_futures=True)


def _result(index: int, future: Future):
    try:
        return future.result()
    except ValueError as e:  # LoadError, a bad size: say which job
        raise ValueError(f"job {index}: {e}") from e


def _checked(index: int, job) -> dict:
    if not isinstance(job, dict):
        raise ValueError(f"job {index}: a job is a dict of render's keyword arguments, got {type(job).__name__}")
    unknown = sorted(set(job) - set(JOB_KEYS))
    if unknown:
        raise ValueError(f"job {index}: unknown argument(s) {unknown}; render takes {', '.join(JOB_KEYS)}")
    scene = job.get("scene")
    if not isinstance(scene, Scene) and not callable(scene):
        raise ValueError(
            f"job {index}: scene must be a sline_widget.Scene or a function that returns one, "
            f"got {type(scene).__name__}"
        )
    return job


def _render_job(job: dict) -> np.ndarray:
    scene = job["scene"]
    if not isinstance(scene, Scene):
        scene = scene()
        if not isinstance(scene, Scene):
            raise ValueError(f"the job's scene function returned a {type(scene).__name__}, not a Scene")
    with _render_lock:
        return render(**{**job, "scene": scene})
