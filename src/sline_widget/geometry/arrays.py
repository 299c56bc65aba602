"""Helpers the geometry modules share: products of (3, m) component arrays, the checked input arrays, the
exact power-of-two scale to unit size, and running numpy work over blocks on all cores (numpy releases the
GIL inside each array operation, so threads need no locking when blocks write disjoint columns)."""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

THREADS = min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def normalized(x, fallback):
    """Unit columns of a (3, n) array; zero columns take `fallback` (or (0, 0, 1))."""
    r = np.sqrt(dot(x, x))
    ok = r > 0
    out = x / np.where(ok, r, 1.0)
    if not ok.all():
        fb = np.array([[0.0], [0.0], [1.0]]) if fallback is None else fallback
        out = np.where(ok, out, np.broadcast_to(fb, out.shape))
    return out


def checked_arrays(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be integer indices, got dtype {f.dtype}")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"face indices span [{f.min()}, {f.max()}] but there are {len(v)} vertices")
    if not np.isfinite(v).all():
        raise ValueError("vertices contain NaN or infinite coordinates")
    return v, np.ascontiguousarray(f, dtype=np.int32 if len(v) < 2**31 else np.int64)


def unit_scale(p: np.ndarray) -> float:
    """The power of two closest to 1/(box diagonal) of the points (1 for an empty or point-like set)."""
    if len(p) == 0:
        return 1.0
    ext = np.abs(np.ptp(p, axis=0)).max()
    if not (np.isfinite(ext) and ext > 0):
        return 1.0
    return float(2.0 ** -np.round(np.log2(ext)))


def row_sums(x: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(k, p) → (k, r): sums of x[:, bounds[i]:bounds[i + 1]] (0 for an empty range)."""
    starts = bounds[:-1]
    full = bounds[1:] > starts
    out = np.zeros((len(x), len(starts)))
    if full.any():
        # between consecutive non-empty ranges there are only empty ones, so each sum stops where it should
        out[:, full] = np.add.reduceat(x, starts[full], axis=1)
    return out


def row_blocks(work, indptr: np.ndarray, block: int = 1 << 15) -> None:
    """work(r0, r1) over ranges of whole rows holding about `block` pairs each, on all cores."""
    n = len(indptr) - 1
    cuts = np.unique(np.concatenate([[0], np.searchsorted(indptr, np.arange(block, indptr[-1], block)), [n]]))
    spans = [(int(a), int(b)) for a, b in itertools.pairwise(cuts) if b > a]
    if THREADS > 1 and len(spans) > 1:
        with ThreadPoolExecutor(THREADS) as pool:
            list(pool.map(lambda ab: work(*ab), spans))
    else:
        for a, b in spans:
            work(a, b)


def pairwise(work, k: int, block: int = 1 << 16) -> None:
    """work(slice) over consecutive blocks of k items (faces, vertex pairs), on all cores."""
    starts = range(0, k, block)
    slices = [slice(a, min(a + block, k)) for a in starts]
    if THREADS > 1 and len(slices) > 1:
        with ThreadPoolExecutor(THREADS) as pool:
            list(pool.map(work, slices))
    else:
        for s in slices:
            work(s)
