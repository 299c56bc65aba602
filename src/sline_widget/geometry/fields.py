"""`SurfaceFields`: the per-vertex differential geometry of a mesh, computed once and cached in memory by
content and, optionally, on disk as ``<digest>.npz``."""

from __future__ import annotations

import hashlib
import os
import tempfile
import threading
from collections import OrderedDict
from dataclasses import dataclass
from dataclasses import fields as dc_fields
from pathlib import Path

import numpy as np

from ..progress import progress
from .arrays import checked_arrays, unit_scale
from .bounds import feature_size
from .curvature import (
    Topology,
    curvature_derivative,
    diagonalize,
    fitted_normals,
    normals_and_areas,
    shape_operator,
    tangent_frames,
)
from .smoothing import Diffusion

#: bump when the numbers `compute` returns change, so stale disk caches are never read
CACHE_VERSION = 2
#: environment variable naming a folder for the on-disk cache (used when `cache_dir` is not given)
CACHE_ENV = "SLINE_WIDGET_CACHE"
#: σ of the diffusion for real (marching-cubes, segmented) meshes, in mean edge lengths — what the renderer
#: uses (see `SurfaceFields.compute` for how it was chosen)
RENDER_SMOOTHING = 1.0
#: smoothing is optional (as in rtsc): by default `compute` gives the plain, exact estimator
DEFAULT_SMOOTHING = 0.0
_MEMORY_CACHE: OrderedDict[str, SurfaceFields] = OrderedDict()
# by bytes, not entries: eight fields of a small mesh are a few MB, eight of a 1M-vertex cortex a gigabyte; the
# newest is kept whatever its size (a `Mesh` keeps its own fields as long as it lives, `Mesh.surface_fields`)
MEMORY_CACHE_BYTES = 128 << 20
_MEMORY_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class SurfaceFields:
    """Per-vertex differential geometry of a mesh, all float64 and read-only.

    normals : (n, 3) unit outward normals: Max's (1999), turned onto a cubic fitted to the two-ring
        (docs/algorithms.md §1.1)
    k1, k2 : (n,) principal curvatures, |k1| >= |k2|; outward sphere of radius r gives +1/r
    e1, e2 : (n, 3) unit principal directions, e2 = n × e1 (the sign of e1 is arbitrary)
    dcurv : (n, 4) curvature derivative (C111, C112, C122, C222) in the (e1, e2) frame
    point_areas : (n,) Voronoi areas (cells clipped to their triangles); they sum to the surface area
    feature_size : F, the bounding-sphere radius, the length that makes thresholds dimensionless

    Vertices without a usable face (isolated, or only in degenerate faces) get k1 = k2 = 0, dcurv = 0 and an
    arbitrary orthonormal frame, so every field is finite.
    """

    normals: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    dcurv: np.ndarray
    point_areas: np.ndarray
    feature_size: float

    def __repr__(self) -> str:
        return f"SurfaceFields({len(self.k1)} vertices, feature_size={self.feature_size:.6g})"

    def __post_init__(self):
        for f in dc_fields(self):
            a = getattr(self, f.name)
            if isinstance(a, np.ndarray):
                a.setflags(write=False)

    @classmethod
    def compute(
        cls, vertices, faces=None, smoothing: float = DEFAULT_SMOOTHING, cache_dir=None, show_progress: bool = True
    ) -> SurfaceFields:
        """The fields of a mesh, from the memory cache, the disk cache, or computed.

        vertices : (n, 3) float, or a mesh with `vertices` and `faces` (a `Mesh`, a trimesh) and no `faces`
        faces : (m, 3) int, counter-clockwise seen from outside. Raw arrays are used as given (no welding
            or reorientation: an inward-wound mesh gives negative curvature); `Mesh.from_arrays` cleans.
        smoothing : σ of the Gaussian diffusion of the normals, the curvature tensor and the derivative
            tensor (rtsc's diffuse_normals / diffuse_curv / diffuse_dcurv), in mean edge lengths; 0 gives the
            plain estimates of Rusinkiewicz 2004 from the fitted normals (exact on a sphere, O(h²) on a torus, and
            converging at irregular vertices too).
        cache_dir : folder for ``<digest>.npz`` files; default ``$SLINE_WIDGET_CACHE``; no disk cache when
            neither is set
        show_progress : draw a progress bar when the computation takes over a second

        Why the renderer passes σ = 1 edge (`RENDER_SMOOTHING`): dcurv is a third derivative, and on every mesh in the
        shared data it is dominated by mesh-scale roughness (median h·|C|/|k1| is 0.25–0.9 there, against 0.02 on a
        smooth torus grid). On a marching-cubes torus (flying edges on its exact distance field, a/h = 4, 8, 16, the
        setting of the molecular surfaces and label-map models) σ = 1 lowers the RMS error of k1 and k2 1–12× and
        that of dcurv 4–29× (from Max's normals, before the fit of docs/algorithms.md §1.1, it was 2–7× and 12–19×, to
        smoothed errors 1–12× larger than now); σ = 1.5–2 did better on the two finer grids but worse on the
        coarsest, and the shared meshes are coarse next to their features. Larger σ erases real detail: the median
        |k1|·F of the fsaverage5 pial surface falls by a third at σ = 1 and by two thirds at σ = 2, and on a clean
        240×96 torus grid the largest error grows from 4e-4 to 3e-3 in k1 and from 1.7e-3 to 1e-2 in k2. The
        default, 0, is the unsmoothed estimator, right for clean analytic meshes.
        """
        if hasattr(vertices, "vertices") and hasattr(vertices, "faces"):  # a Mesh, or a trimesh.Trimesh
            if faces is not None:
                raise TypeError("give either a mesh or (vertices, faces), not both")
            v, f = np.asarray(vertices.vertices), np.asarray(vertices.faces)
            # a cleaned Mesh stores int32 faces, the same bytes the arrays path hashes: reuse its digest
            digest = getattr(vertices, "digest", None)
            mesh_digest = digest if isinstance(digest, str) and f.dtype == np.int32 and v.dtype == np.float64 else None
            if mesh_digest is None:
                v, f = checked_arrays(v, f)
        else:
            if faces is None:
                raise TypeError("faces are required when vertices is not a mesh")
            v, f = checked_arrays(vertices, faces)
            mesh_digest = None
        smoothing = float(smoothing)
        if not (np.isfinite(smoothing) and smoothing >= 0):
            raise ValueError(f"smoothing must be a finite number >= 0, got {smoothing!r}")
        key = _key(v, f, mesh_digest, smoothing)
        with _MEMORY_LOCK:  # the level-of-detail thread computes fields too
            hit = _MEMORY_CACHE.get(key)
            if hit is not None:
                _MEMORY_CACHE.move_to_end(key)
                return hit
        folder = cache_dir if cache_dir is not None else os.environ.get(CACHE_ENV) or None
        path = Path(folder).expanduser() / f"{key}.npz" if folder else None
        result = _load(path, len(v)) if path is not None else None
        if result is None:
            result = cls(**_compute(v, f, smoothing, show_progress))
            if path is not None:
                _save(path, result)
        with _MEMORY_LOCK:
            _MEMORY_CACHE[key] = result
            while len(_MEMORY_CACHE) > 1 and sum(x.nbytes for x in _MEMORY_CACHE.values()) > MEMORY_CACHE_BYTES:
                _MEMORY_CACHE.popitem(last=False)
        return result

    @property
    def nbytes(self) -> int:
        """The memory of its arrays."""
        return sum(a.nbytes for a in (self.normals, self.k1, self.k2, self.e1, self.e2, self.dcurv, self.point_areas))

    @property
    def gaussian_curvature(self) -> np.ndarray:
        """K = k1·k2, (n,)."""
        return self.k1 * self.k2

    @property
    def mean_curvature(self) -> np.ndarray:
        """H = (k1 + k2)/2, (n,)."""
        return 0.5 * (self.k1 + self.k2)


def clear_cache() -> None:
    """Forget the in-memory cache (the disk cache stays)."""
    _MEMORY_CACHE.clear()


def _compute(vertices: np.ndarray, faces: np.ndarray, smoothing: float, show: bool) -> dict:
    if len(faces) == 0:
        n = len(vertices)
        normals = np.tile([0.0, 0.0, 1.0], (n, 1))
        e1, e2 = (np.ascontiguousarray(x.T) for x in tangent_frames(normals.T))
        return dict(
            normals=normals,
            k1=np.zeros(n),
            k2=np.zeros(n),
            e1=e1,
            e2=e2,
            dcurv=np.zeros((n, 4)),
            point_areas=np.zeros(n),
            feature_size=feature_size(vertices),
        )
    # work at unit size, scaled by a power of two (exact), so squared lengths and the 1/l⁴ of Max's
    # weights neither overflow nor underflow whatever the units
    s = unit_scale(vertices)
    raw, vertices = vertices, vertices * s
    st: dict = {}

    def prepare():
        st["topo"] = Topology(vertices, faces)

    def find_normals():
        st.update(normals_and_areas(st["topo"]))
        st["normals"] = fitted_normals(st["topo"], st["normals"])[0]

    def smooth_normals():
        if smoothing > 0:
            st["W"] = Diffusion(st["topo"], st["normals"], st["point_areas"], st["mean_edge"], smoothing)
            st["normals"] = st["W"].normals(st["normals"])

    def find_curvature():
        st.update(shape_operator(st["topo"], st["normals"], st["corner_areas"]))

    def smooth_curvature():
        if smoothing > 0:
            # smoothed normals give new frames: the pair rotations are taken in the frames of the tensor
            st["W"].transport(st["normals"], st["frame0"][0])
            st["LMN"] = st["W"].tensor(st["LMN"])
        k1, k2, c, s = diagonalize(*st["LMN"])
        e1, e2 = st["frame0"]
        st.update(k1=k1, k2=k2, phi=(c, s), e1=c * e1 + s * e2, e2=c * e2 - s * e1)

    def find_derivative():
        st["dcurv"] = curvature_derivative(st["topo"], st)
        for done in ("topo", "rot", "Gw"):  # lower the peak before the last diffusion
            del st[done]
        if smoothing > 0:
            st["dcurv"] = st["W"].dcurv(st["dcurv"], st["phi"])

    steps = [prepare, find_normals, smooth_normals, find_curvature, smooth_curvature, find_derivative]
    for step in progress(steps, desc="surface fields", total=len(steps), show=show):
        step()
    return dict(
        normals=np.ascontiguousarray(st["normals"].T),
        k1=st["k1"] * s,
        k2=st["k2"] * s,
        e1=np.ascontiguousarray(st["e1"].T),
        e2=np.ascontiguousarray(st["e2"].T),
        dcurv=np.ascontiguousarray(st["dcurv"].T) * (s * s),
        point_areas=st["point_areas"] / (s * s),
        feature_size=feature_size(raw, faces),
    )


def _key(v, f, mesh_digest, smoothing) -> str:
    if mesh_digest is None:
        h = hashlib.blake2b(digest_size=16)
        h.update(v.tobytes())
        h.update(f.tobytes())
        mesh_digest = h.hexdigest()
    h = hashlib.blake2b(digest_size=16)
    h.update(f"{mesh_digest}|{smoothing!r}|v{CACHE_VERSION}".encode())
    return h.hexdigest()


def _save(path: Path, result: SurfaceFields) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # write then rename, so a reader never sees half a file
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **{f.name: getattr(result, f.name) for f in dc_fields(result)})
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only or full cache folder only costs the recomputation next time


def _load(path: Path, n: int) -> SurfaceFields | None:
    try:
        with np.load(path) as z:
            data = {f.name: z[f.name] for f in dc_fields(SurfaceFields)}
    except (OSError, KeyError, ValueError, EOFError):
        return None
    data["feature_size"] = float(data["feature_size"])
    if data["normals"].shape != (n, 3):
        return None
    return SurfaceFields(**data)
