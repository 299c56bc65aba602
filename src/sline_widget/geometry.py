"""Surface fields of a triangle mesh: normals, Voronoi areas, curvature and its derivative, feature size.

Implements, in the notation of ALGORITHMS §0–3:

* Max, "Weights for computing vertex normals from facet normals", JGT 4(2), 1999 (vertex normals);
* Meyer, Desbrun, Schröder & Barr, "Discrete differential-geometry operators for triangulated
  2-manifolds", VisMath 2002, with the Voronoi cell clipped to the triangle as in trimesh2 (point areas);
* Rusinkiewicz, "Estimating curvatures and their derivatives on triangle meshes", 3DPVT 2004: a per-face
  least-squares fit of the shape operator and of the curvature-derivative tensor, carried to the corners by
  the minimal frame rotation and averaged with the weights A_{T,i}/a_i;
* DeCarlo, Finkelstein, Rusinkiewicz & Santella, "Suggestive contours for conveying shape", SIGGRAPH 2003,
  and DeCarlo, Finkelstein & Rusinkiewicz, "Interactive rendering of suggestive contours with temporal
  coherence", NPAR 2004 (the view-dependent kr_s and Dwκ of `view_fields`);
* the light gradient k = S·w of Lawonn et al. (LKEP14) as derived in ALGORITHMS §3;
* optional smoothing after rtsc/trimesh2 (diffuse_normals, diffuse_curv, diffuse_dcurv), here as repeated
  1-ring averages whose weights are tilted to a local linear fit, so a sphere or a cylinder stays exact.

Conventions (trimesh2): outward normals, II(x, y) = <D_x n, y> without a minus sign, so an outward sphere of
radius r has k1 = k2 = +1/r; |k1| >= |k2|; e2 = n × e1; dcurv = (C111, C112, C122, C222) in the (e1, e2)
frame, so flipping e1 negates it. F is the bounding-sphere radius (Ritter 1990, grown until it holds every
vertex; within a few per cent of the minimal sphere).

Everything is float64 numpy without a Python loop over faces or vertices: faces go through in blocks that fit
the CPU cache, as (3, k) component arrays, on all cores (numpy releases the GIL); frame rotations of the
tensors are products of unit complex numbers (a symmetric 2-tensor is a spin-0 plus a spin-2 part, the
derivative tensor a spin-1 plus a spin-3 part); face → vertex sums are products with one prebuilt sparse
matrix. Results are cached in memory by content and, optionally, on disk as ``<digest>.npz``.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import threading
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from dataclasses import fields as dc_fields
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .mesh import Mesh
from .progress import progress

__all__ = ["SurfaceFields", "ViewFields", "bounding_sphere", "clear_cache", "corner_areas", "feature_size", "line_faces",
           "vertex_normals", "view_fields"]

#: bump when the numbers `compute` returns change, so stale disk caches are never read
CACHE_VERSION = 1
#: environment variable naming a folder for the on-disk cache (used when `cache_dir` is not given)
CACHE_ENV = "SLINE_WIDGET_CACHE"
#: σ of the diffusion for real (marching-cubes, segmented) meshes, in mean edge lengths — what the renderer
#: uses (see `SurfaceFields.compute` for how it was chosen)
RENDER_SMOOTHING = 1.0
#: smoothing is optional (as in rtsc): by default `compute` gives the plain, exact estimator
DEFAULT_SMOOTHING = 0.0
_MEMORY_CACHE: OrderedDict[str, SurfaceFields] = OrderedDict()
_MEMORY_CACHE_SIZE = 8
_MEMORY_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class SurfaceFields:
    """Per-vertex differential geometry of a mesh, all float64 and read-only.

    normals : (n, 3) unit outward normals (Max 1999 weights)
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
    def compute(cls, vertices, faces=None, smoothing: float = DEFAULT_SMOOTHING, cache_dir=None,
                show_progress: bool = True) -> SurfaceFields:
        """The fields of a mesh, from the memory cache, the disk cache, or computed.

        vertices : (n, 3) float, or a `Mesh` (then `faces` is left out)
        faces : (m, 3) int, counter-clockwise seen from outside. Raw arrays are used as given (no welding
            or reorientation: an inward-wound mesh gives negative curvature); `Mesh.from_arrays` cleans.
        smoothing : σ of the Gaussian diffusion of the normals, the curvature tensor and the derivative
            tensor (rtsc's diffuse_normals / diffuse_curv / diffuse_dcurv), in mean edge lengths; 0 gives the
            plain estimates of Rusinkiewicz 2004 (exact on a sphere, O(h²) on a torus).
        cache_dir : folder for ``<digest>.npz`` files; default ``$SLINE_WIDGET_CACHE``; no disk cache when
            neither is set
        show_progress : draw a progress bar when the computation takes over a second

        Why the renderer passes σ = 1 edge (`RENDER_SMOOTHING`): dcurv is a third derivative, and on every mesh in the shared data it is
        dominated by mesh-scale roughness (median h·|C|/|k1| is 0.25–0.9 there, against 0.02 on a smooth
        torus grid). On a marching-cubes torus (flying edges on its exact distance field, a/h = 4, 8, 16, the
        setting of the molecular surfaces and label-map models) σ = 1 lowers the RMS error of k1 and k2 2–7×
        and that of dcurv 12–19×; σ = 1.5–2 does better on the two finer grids but worse on the coarsest, and
        the shared meshes are coarse next to their features. Larger σ erases real detail:
        the median |k1|·F of the fsaverage5 pial surface falls by a third at σ = 1 and by two thirds at σ = 2,
        and on a clean 240×96 torus grid the largest error grows from 4e-4 to 3e-3 in k1 and from 1.7e-3 to
        1e-2 in k2. The default, 0, is the unsmoothed estimator, right for clean analytic meshes.
        """
        if isinstance(vertices, Mesh):
            if faces is not None:
                raise TypeError("give either a Mesh or (vertices, faces), not both")
            v, f = vertices.vertices, vertices.faces
            # a cleaned Mesh stores int32 faces, the same bytes the arrays path hashes: reuse its digest
            mesh_digest = vertices.digest if f.dtype == np.int32 and v.dtype == np.float64 else None
            if mesh_digest is None:
                v, f = _checked(v, f)
        else:
            if faces is None:
                raise TypeError("faces are required when vertices is not a Mesh")
            v, f = _checked(vertices, faces)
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
            while len(_MEMORY_CACHE) > _MEMORY_CACHE_SIZE:
                _MEMORY_CACHE.popitem(last=False)
        return result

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


# -- the pipeline ---------------------------------------------------------------------------------------------
# Faces are processed in blocks small enough that every temporary of a block stays in the CPU cache; each
# step of a block is still one numpy pass over all its faces.
_BLOCK = 1 << 14
_THREADS = min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


class _Topology:
    """Corner indices, the face → vertex scatter matrix and the stored face frames of a mesh.

    Corner j of face T (vertex faces[T, j]) is column j·m + T of `G`, an (n, 3m) 0/1 matrix, so `G @ x`
    sums per-corner values into their vertices (a sparse product is several times faster than np.add.at).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.n, self.m = len(vertices), len(faces)
        self.vt = np.ascontiguousarray(vertices.T)
        self.rows = np.ascontiguousarray(faces.T, dtype=np.intp).ravel()  # the vertex of every corner
        self.corner = [self.rows[j * self.m:(j + 1) * self.m] for j in range(3)]
        self.G = sp.csr_matrix((np.ones(3 * self.m), (self.rows, np.arange(3 * self.m))),
                               shape=(self.n, 3 * self.m))
        diag = float(np.linalg.norm(np.ptp(vertices, axis=0))) if self.n else 1.0
        # edges below 1e-12 of the box diagonal count as zero length (Mesh.from_arrays welds at 1e-9)
        self.tiny_l2 = (1e-12 * diag) ** 2
        # face frames (n_T, t, b), edges (u, v) in them and the sums Σu², Σuv, Σv², written by the first
        # pass and read by the fits, so positions are gathered once
        self.frames = np.empty((_Frame.ROWS, self.m))
        self.fit_ok = np.empty(self.m, bool)

    def each_block(self, work, geometry: bool = False) -> None:
        """Call work(slice of faces, their frame) for consecutive blocks of faces, on all cores; the frame
        is a `_Block` computed from the positions when `geometry`, else the stored `_Frame`.

        numpy drops the GIL inside each array operation, and blocks write disjoint columns of the
        per-corner buffers, so threads need no locking.
        """
        def run(s):
            corner = [c[s] for c in self.corner]
            work(s, _Block(self.vt, corner) if geometry else _Frame(self.frames[:, s], self.fit_ok[s], corner))

        _pairwise(run, self.m, _BLOCK)

    def cols(self, j: int, s: slice) -> slice:
        """The columns of corner j of the faces in `s`, in a (3m,) per-corner buffer."""
        return slice(j * self.m + s.start, j * self.m + s.stop)

    def weighted(self, w: np.ndarray) -> sp.csr_matrix:
        """G with the corner weights `w` folded in, so the fits' scatters need no product."""
        return sp.csr_matrix((np.take(w, self.G.indices), self.G.indices, self.G.indptr), shape=self.G.shape)


class _Frame:
    """Stored per-face frame of a block (see `_Block`)."""

    ROWS = 18

    def __init__(self, buf: np.ndarray, fit_ok: np.ndarray, corner: list):
        self.corner, self.fit_ok = corner, fit_ok
        self.nT, self.t, self.b = buf[0:3], buf[3:6], buf[6:9]
        self.u, self.v = list(buf[9:12]), list(buf[12:15])
        self.suu, self.suv, self.svv = buf[15], buf[16], buf[17]


class _Block:
    """The geometry of a block of faces as (3, k) component arrays.

    Corner j sits at p_j; E_j = p_{j+2} − p_{j+1} is the edge opposite it. The face frame is t = E_0/|E_0|,
    n_T = normalize(E_0 × E_1), b = n_T × t; u_j, v_j are E_j in that frame (ALGORITHMS §1.3).
    """

    def __init__(self, vt: np.ndarray, corner: list):
        self.corner = corner
        p = [np.take(vt, c, axis=1) for c in corner]
        E = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]
        self.E = E
        self.l2 = [_dot(e, e) for e in E]
        self.cross = _cross(E[0], E[1])  # = (p1 − p0) × (p2 − p0) = 2 A_T n_T
        twice = np.sqrt(_dot(self.cross, self.cross))
        self.area = 0.5 * twice
        len0 = np.sqrt(self.l2[0])
        self.nT = self.cross / np.where(twice > 0, twice, 1.0)
        self.t = E[0] / np.where(len0 > 0, len0, 1.0)
        self.b = _cross(self.nT, self.t)
        self.u = [_dot(e, self.t) for e in E]
        self.v = [_dot(e, self.b) for e in E]
        u, v = self.u, self.v
        self.suu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
        self.svv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        self.suv = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
        # suu·svv − suv² = 12 A² (Lagrange's identity over the three edges); relative to (Σ l²)² it measures
        # the conditioning of both least-squares fits: 1/4 for an equilateral face, 0 for a degenerate one
        quality = 3.0 * twice * twice / np.maximum((self.suu + self.svv) ** 2, 1e-300)
        self.fit_ok = (quality > 1e-12) & (twice > 0)

    def store(self, buf: np.ndarray) -> None:
        buf[0:3], buf[3:6], buf[6:9] = self.nT, self.t, self.b
        buf[9:12], buf[12:15] = self.u, self.v
        buf[15], buf[16], buf[17] = self.suu, self.suv, self.svv


def _compute(vertices: np.ndarray, faces: np.ndarray, smoothing: float, show: bool) -> dict:
    if len(faces) == 0:
        n = len(vertices)
        normals = np.tile([0.0, 0.0, 1.0], (n, 1))
        e1, e2 = (np.ascontiguousarray(x.T) for x in _frames(normals.T))
        return dict(normals=normals, k1=np.zeros(n), k2=np.zeros(n), e1=e1, e2=e2, dcurv=np.zeros((n, 4)),
                    point_areas=np.zeros(n), feature_size=feature_size(vertices))
    # work at unit size, scaled by a power of two (exact), so squared lengths and the 1/l⁴ of Max's
    # weights neither overflow nor underflow whatever the units
    s = _unit_scale(vertices)
    raw, vertices = vertices, vertices * s
    st: dict = {}

    def prepare():
        st["topo"] = _Topology(vertices, faces)

    def normals_and_areas():
        st.update(_normals_and_areas(st["topo"]))

    def smooth_normals():
        if smoothing > 0:
            st["W"] = _Diffusion(st["topo"], st["normals"], st["point_areas"], st["mean_edge"], smoothing)
            st["normals"] = st["W"].normals(st["normals"])

    def curvature():
        st.update(_curvature(st["topo"], st["normals"], st["corner_areas"]))

    def smooth_curvature():
        if smoothing > 0:
            # smoothed normals give new frames: the pair rotations are taken in the frames of the tensor
            st["W"].transport(st["normals"], st["frame0"][0])
            st["LMN"] = st["W"].tensor(st["LMN"])
        k1, k2, c, s = _diagonalize(*st["LMN"])
        e1, e2 = st["frame0"]
        st.update(k1=k1, k2=k2, phi=(c, s), e1=c * e1 + s * e2, e2=c * e2 - s * e1)

    def dcurv():
        st["dcurv"] = _dcurv(st["topo"], st)
        for done in ("topo", "rot", "Gw"):  # lower the peak before the last diffusion
            del st[done]
        if smoothing > 0:
            st["dcurv"] = st["W"].dcurv(st["dcurv"], st["phi"])

    steps = [prepare, normals_and_areas, smooth_normals, curvature, smooth_curvature, dcurv]
    for step in progress(steps, desc="surface fields", total=len(steps), show=show):
        step()
    return dict(normals=np.ascontiguousarray(st["normals"].T), k1=st["k1"] * s, k2=st["k2"] * s,
                e1=np.ascontiguousarray(st["e1"].T), e2=np.ascontiguousarray(st["e2"].T),
                dcurv=np.ascontiguousarray(st["dcurv"].T) * (s * s), point_areas=st["point_areas"] / (s * s),
                feature_size=feature_size(raw, faces))


def _unit_scale(p: np.ndarray) -> float:
    """The power of two closest to 1/(box diagonal) of the points (1 for an empty or point-like set)."""
    if len(p) == 0:
        return 1.0
    ext = np.abs(np.ptp(p, axis=0)).max()
    if not (np.isfinite(ext) and ext > 0):
        return 1.0
    return float(2.0 ** -np.round(np.log2(ext)))


def _max_weights(g: _Block, tiny: float) -> list:
    """Max's 1/(|A|²|B|²) per corner, the two edges at corner j being E_{j+1} and E_{j+2}; 0 for a corner
    with a (near) zero-length edge, whose weight would swamp the sum."""
    out = []
    for j in range(3):
        a, b = g.l2[(j + 1) % 3], g.l2[(j + 2) % 3]
        ok = (a > tiny) & (b > tiny)
        out.append(np.where(ok, 1.0, 0.0) / np.where(ok, a * b, 1.0))
    return out


def _block_corner_areas(g: _Block) -> list:
    """Voronoi corner areas of a block, the cell clipped to the triangle at an obtuse corner (ALGORITHMS §1.2).

    Acute: A_j = ½A_T(β_{j+1} + β_{j+2})/Σβ. With corner m obtuse (β_m ≤ 0), corner k ≠ m gets
    |p_k − p_m|²·tan∠_k/8 = |p_k − p_m|²·A_T/(4·dot_k), dot_k the product of the two edges at k, and m the rest.
    """
    l2, A = g.l2, g.area
    beta = [l2[j] * (l2[(j + 1) % 3] + l2[(j + 2) % 3] - l2[j]) for j in range(3)]
    bsum = beta[0] + beta[1] + beta[2]
    half = 0.5 * A / np.where(bsum > 0, bsum, 1.0)
    obtuse = [b <= 0 for b in beta]
    out = []
    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        dot = -_dot(g.E[k1], g.E[k2])
        q = np.where(dot > 0, 0.25 * A, 0.0) / np.where(dot > 0, dot, 1.0)
        ak = np.where(obtuse[k1], l2[k2] * q, np.where(obtuse[k2], l2[k1] * q, half * (beta[k1] + beta[k2])))
        out.append(np.clip(ak, 0.0, A))
    for k in range(3):
        rest = A - out[(k + 1) % 3] - out[(k + 2) % 3]
        out[k] = np.where(obtuse[k], np.maximum(rest, 0.0), out[k])
    return out


def _normals_and_areas(topo: _Topology) -> dict:
    """Max normals, corner and point areas, the mean edge length; stores the face frames."""
    m = topo.m
    nbuf = np.empty((3, 3 * m))
    abuf = np.empty(3 * m)
    tiny = topo.tiny_l2
    edge_sums = []

    def work(s, g):
        g.store(topo.frames[:, s])
        topo.fit_ok[s] = g.fit_ok
        edge_sums.append(sum(float(np.sqrt(x).sum()) for x in g.l2))
        w = _max_weights(g, tiny)
        ca = _block_corner_areas(g)
        for j in range(3):
            cols = topo.cols(j, s)
            nbuf[:, cols] = w[j] * g.cross
            abuf[cols] = ca[j]

    topo.each_block(work, geometry=True)
    normals = _normalized(np.stack([topo.G @ x for x in nbuf]), fallback=None)
    # every interior edge is counted by both its faces, so this is the mean over edges weighted alike
    mean_edge = sum(edge_sums) / (3 * m) if m else 1.0
    return dict(normals=normals, corner_areas=abuf, point_areas=topo.G @ abuf,
                mean_edge=mean_edge if mean_edge > 0 else 1.0)


def _rotation(g, ni, ei):
    """e^{iψ} of the rotation taking the face axes (t, b) to a vertex's (e1, e2) carried into the face
    plane by the minimal rotation n_i → n_T (ALGORITHMS §1.3 step 3): ẽ1 = cos ψ·t + sin ψ·b, ẽ2 = n_T × ẽ1.

    Because e1 ⊥ n_i and t, b ⊥ n_T, <ẽ1, t> = <e1, t> − <e1, n_T><n_i, t>/(1 + d) with d = <n_i, n_T>, so
    only dot products are needed, and the inverse rotation (face axes into the vertex plane) gives the same
    angle. Also returns <n_i, t>, <n_i, b>, the normal in the face frame, which the fit needs.
    """
    d = _dot(ni, g.nT)
    nt, nb = _dot(ni, g.t), _dot(ni, g.b)
    et, eb = _dot(ei, g.t), _dot(ei, g.b)
    # a vertex normal opposite the face normal: trimesh2 negates both axes instead of rotating
    opposite = d <= -1.0 + 1e-12
    scale = _dot(ei, g.nT) / np.where(opposite, 1.0, 1.0 + d)
    r = np.empty(len(d), complex)
    r.real = np.where(opposite, -et, et - scale * nt)
    r.imag = np.where(opposite, -eb, eb - scale * nb)
    size = np.abs(r)  # 1 up to rounding
    r = np.where(size > 0, r, 1.0) / np.where(size > 0, size, 1.0)
    return r, nt, nb


def _curvature(topo: _Topology, normals, corner_areas) -> dict:
    """The shape operator per vertex in its initial frame (Rusinkiewicz 2004 §3).

    A symmetric 2-tensor is its trace (L + N)/2 and the spin-2 part z = (L − N)/2 + iM; turning the frame by
    ψ multiplies z by e^{−2iψ}, so the corner transfer P S_T Pᵀ is one complex product.
    """
    m = topo.m
    e1, e2 = _frames(normals)
    # corner weights A_{T,i}/a_i over the faces whose fit is valid, so each vertex's weights sum to one
    ca = corner_areas * np.tile(topo.fit_ok, 3)
    a = topo.G @ ca
    inv_a = np.where(a > 0, 1.0, 0.0) / np.where(a > 0, a, 1.0)
    w = ca * np.take(inv_a, topo.rows)
    Gw = topo.weighted(w)
    rot = np.empty(3 * m, complex)
    buf = np.empty((3, 3 * m))  # trace and spin-2 part of each corner's tensor

    def work(s, g):
        r = [_rotation(g, np.take(normals, c, axis=1), np.take(e1, c, axis=1)) for c in g.corner]
        # S_T (u_j, v_j) ≈ (du_j, dv_j), ΔN_j = n_{j+2} − n_{j+1} in the face frame
        u, v = g.u, g.v
        du = [r[(j + 2) % 3][1] - r[(j + 1) % 3][1] for j in range(3)]
        dv = [r[(j + 2) % 3][2] - r[(j + 1) % 3][2] for j in range(3)]
        rhs = [u[0] * du[0] + u[1] * du[1] + u[2] * du[2],
               v[0] * du[0] + v[1] * du[1] + v[2] * du[2] + u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2],
               v[0] * dv[0] + v[1] * dv[1] + v[2] * dv[2]]
        L, M, N = _tridiagonal([g.suu, g.suu + g.svv, g.svv], [g.suv, g.suv], rhs, g.fit_ok)
        tr = 0.5 * (L + N)
        z = np.empty(len(L), complex)
        z.real, z.imag = 0.5 * (L - N), M
        for j in range(3):
            cols = topo.cols(j, s)
            rot[cols] = r[j][0]
            zc = z * (r[j][0] * r[j][0]).conj()
            buf[0, cols], buf[1, cols], buf[2, cols] = tr, zc.real, zc.imag

    topo.each_block(work)
    tr, zr, zi = (Gw @ x for x in buf)
    return dict(LMN=(tr + zr, zi, tr - zr), frame0=(e1, e2), rot=rot, Gw=Gw)


def _diagonalize(L, M, N):
    """Eigen-decomposition of [[L, M], [M, N]], ordered by |k|: k1, k2 and (cos φ, sin φ) of e1 in the
    input frame, e1' = cos φ·e1 + sin φ·e2 (then e2' = n × e1' = cos φ·e2 − sin φ·e1)."""
    mean = 0.5 * (L + N)
    half = 0.5 * (L - N)
    rad = np.hypot(half, M)
    big, small = mean + rad, mean - rad
    phi = 0.5 * np.arctan2(M, half)  # the direction of `big`
    c, s = np.cos(phi), np.sin(phi)
    swap = np.abs(small) > np.abs(big)
    return np.where(swap, small, big), np.where(swap, big, small), np.where(swap, -s, c), np.where(swap, c, s)


def _dcurv(topo: _Topology, st: dict) -> np.ndarray:
    """(4, n) curvature derivative (C111, C112, C122, C222) in the principal frame (Rusinkiewicz 2004 §4).

    The symmetric 3-tensor is carried to the corners as its spin-1 and spin-3 parts (C(X,X,X) at
    X = (cos θ, sin θ) is Re(ᾱ e^{iθ}) + Re(β̄ e^{3iθ}) with α ∝ (a + c) + i(b + d), β ∝ (a − 3c) + i(3b − d)),
    which a frame turned by ψ multiplies by e^{−iψ} and e^{−3iψ}.
    """
    k1, k2 = st["k1"], st["k2"]
    mean, half = 0.5 * (k1 + k2), 0.5 * (k1 - k2)
    rphi = st["phi"][0] + 1j * st["phi"][1]
    rot, Gw = st["rot"], st["Gw"]
    buf = np.empty((4, 3 * topo.m))  # the spin-1 and spin-3 parts of each corner's tensor

    def work(s, g):
        R, Lf, Mf, Nf = [], [], [], []
        for j in range(3):
            idx = g.corner[j]
            # the principal axes in the face frame: the frame rotation φ composed with ψ
            r = rot[topo.cols(j, s)] * np.take(rphi, idx)
            R.append(r)
            mj = np.take(mean, idx)
            z = np.take(half, idx) * (r * r)  # diag(k1, k2) seen from the face frame
            Lf.append(mj + z.real)
            Mf.append(z.imag)
            Nf.append(mj - z.real)
        u, v = g.u, g.v
        dL = [Lf[(j + 2) % 3] - Lf[(j + 1) % 3] for j in range(3)]
        dM = [Mf[(j + 2) % 3] - Mf[(j + 1) % 3] for j in range(3)]
        dN = [Nf[(j + 2) % 3] - Nf[(j + 1) % 3] for j in range(3)]
        rhs = [u[0] * dL[0] + u[1] * dL[1] + u[2] * dL[2],
               v[0] * dL[0] + v[1] * dL[1] + v[2] * dL[2] + 2 * (u[0] * dM[0] + u[1] * dM[1] + u[2] * dM[2]),
               2 * (v[0] * dM[0] + v[1] * dM[1] + v[2] * dM[2]) + u[0] * dN[0] + u[1] * dN[1] + u[2] * dN[2],
               v[0] * dN[0] + v[1] * dN[1] + v[2] * dN[2]]
        suu, suv, svv = g.suu, g.suv, g.svv
        a, b, c, d = _tridiagonal([suu, 2 * suu + svv, suu + 2 * svv, svv], [suv, 2 * suv, suv], rhs, g.fit_ok)
        alpha = np.empty(len(a), complex)
        alpha.real, alpha.imag = a + c, b + d
        beta = np.empty(len(a), complex)
        beta.real, beta.imag = a - 3 * c, 3 * b - d
        for j in range(3):
            cols = topo.cols(j, s)
            rc = R[j].conj()
            ac, bc = alpha * rc, beta * (rc * rc * rc)
            buf[0, cols], buf[1, cols], buf[2, cols], buf[3, cols] = ac.real, ac.imag, bc.real, bc.imag

    topo.each_block(work)
    ar, ai, br, bi = (Gw @ x for x in buf)
    c = 0.25 * (ar - br)
    b = 0.25 * (ai + bi)
    return np.stack([ar - c, b, c, ai - b])


def _tridiagonal(diag, off, rhs, ok):
    """Solve every face's symmetric positive definite tridiagonal normal equations at once (LDLᵀ without
    pivoting, stable for SPD matrices); faces not `ok` get zeros."""
    dg = [np.where(ok, x, 1.0) for x in diag]
    k = len(dg)
    cp, rp = [None] * k, [None] * k
    cp[0] = off[0] / dg[0]
    rp[0] = rhs[0] / dg[0]
    for i in range(1, k):
        piv = dg[i] - off[i - 1] * cp[i - 1]
        piv = np.where(piv > 0, piv, 1.0)  # reached only by rounding on an almost singular face
        if i < k - 1:
            cp[i] = off[i] / piv
        rp[i] = (rhs[i] - off[i - 1] * rp[i - 1]) / piv
    x = [None] * k
    x[-1] = rp[-1]
    for i in range(k - 2, -1, -1):
        x[i] = rp[i] - cp[i] * x[i + 1]
    return [np.where(ok, xi, 0.0) for xi in x]


def _frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal (e1, e2) with e1 × e2 = n from n alone (Duff et al., JCGT 6(1), 2017): unlike a frame
    from "any incident edge", it does not depend on the order of the faces."""
    x, y, z = normals
    s = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (s + z)
    b = x * y * a
    return np.stack([1.0 + s * x * x * a, s * b, -s * x]), np.stack([b, s + y * y * a, -y])


# -- smoothing ------------------------------------------------------------------------------------------------
class _Diffusion:
    """rtsc-style diffusion (trimesh2's diffuse_normals / diffuse_curv / diffuse_dcurv) as repeated sparse
    1-ring averages.

    One step replaces a value by the mean over the vertex and its 1-ring, weighted by the neighbour's point
    area, a Gaussian of the distance with the mean edge length h as width, and max(0, <n_i, n_j>) so that
    opposite sheets and sharp creases do not mix (rtsc's weights). T such steps, each blended with the
    identity by λ, are a Gaussian of variance T·λ·v₁ (v₁ the per-axis variance of one step) over the
    connected surface: T and λ are chosen to give σ = `sigma_edges`·h. Repeating a 1-ring step keeps the
    cost at ~7n per step whatever σ, and, unlike a Euclidean ball, never reaches across a sulcus.
    """

    def __init__(self, topo: _Topology, normals: np.ndarray, point_areas: np.ndarray, mean_edge: float,
                 sigma_edges: float):
        n, m = topo.n, topo.m
        # vertex × face incidence, from the corner matrix (corner j·m + T belongs to face T)
        vertex_face = sp.csr_matrix((topo.G.data, topo.G.indices % m, topo.G.indptr), shape=(n, m))
        ring = vertex_face @ vertex_face.T.tocsr()  # closed 1-rings: every vertex and its edge neighbours
        counts = np.diff(ring.indptr)
        rows = np.repeat(np.arange(n), counts)
        off = ring.indices != rows
        # the off-diagonal pairs (i, j), i's row contiguous; the vertex itself is kept apart as a diagonal
        # int32 like scipy's own indices, so the matrices below share them instead of copying
        index = np.int32 if 7 * n < 2**31 else np.int64
        self.rows, self.cols = rows[off].astype(index), ring.indices[off].astype(index)
        # a used vertex shares its faces with itself, an unused one has an empty row
        self.indptr = np.concatenate([[0], np.cumsum(counts - (counts > 0))]).astype(index)
        k = len(self.rows)
        self.w = np.empty(k)
        self.diag = np.empty(n)
        f1, f2 = _frames(normals)
        h2 = mean_edge**2
        var_sum = []

        def rows_block(r0, r1):
            p0, p1 = self.indptr[r0], self.indptr[r1]
            r, c = self.rows[p0:p1], self.cols[p0:p1]
            e = np.take(topo.vt, c, axis=1) - np.take(topo.vt, r, axis=1)
            d2 = _dot(e, e)
            du, dv = _dot(e, np.take(f1, r, axis=1)), _dot(e, np.take(f2, r, axis=1))
            nd = _dot(np.take(normals, r, axis=1), np.take(normals, c, axis=1))
            w = np.take(point_areas, c) * np.maximum(nd, 0.0) * np.exp(-0.5 / h2 * d2)
            wu, wv = w * du, w * dv
            S = _row_sums(np.stack([w, wu, wv, wu * du, wu * dv, wv * dv, w * d2, wu * d2, wv * d2]),
                          self.indptr[r0:r1 + 1] - p0)
            area = point_areas[r0:r1]
            total = S[0] + area
            lonely = total <= 0  # no area around it: the vertex keeps its value
            inv = np.where(lonely, 0.0, 1.0) / np.where(lonely, 1.0, total)
            mu, mv, muu, muv, mvv = (S[i] * inv for i in range(1, 6))
            # An uneven ring (a valence-5 vertex, a rim, graded faces) puts the weighted centroid off the
            # vertex, and a plain average then returns the field at the centroid: a first-order bias that
            # turns a sphere's normals. Tilting the weights by 1 + g·d with g = −M⁻¹m (m, M the first and
            # second moments of the tangent offsets d) zeroes the first moment: the average becomes a local
            # linear fit, exact for linear fields such as a sphere's normals or a constant tensor.
            det = muu * mvv - muv * muv
            ok = det > 1e-12 * (muu + mvv) ** 2
            det = np.where(ok, det, 1.0)
            gu = np.where(ok, -(mvv * mu - muv * mv) / det, 0.0)
            gv = np.where(ok, -(muu * mv - muv * mu) / det, 0.0)
            q = -(gu * mu + gv * mv)  # the weight the tilt removes, in [0, 1)
            t = np.where(q > 0.75, 0.75 / np.where(q > 0.75, q, 1.0), 1.0)  # keep at least a quarter
            scale = inv / (1.0 - t * q)
            local = r - r0
            self.w[p0:p1] = w * (np.take(scale, local) + np.take(scale * t * gu, local) * du
                                 + np.take(scale * t * gv, local) * dv)
            self.diag[r0:r1] = np.where(lonely, 1.0, area * scale)
            # per-axis variance of one (tilted) step in the tangent plane
            var = scale * (S[6] + t * (gu * S[7] + gv * S[8])) / 2
            var_sum.append((float(var[~lonely].sum()), int((~lonely).sum())))

        _row_blocks(rows_block, self.indptr)
        total_var = sum(x[0] for x in var_sum)
        count = sum(x[1] for x in var_sum)
        var1 = total_var / count if count else 0.0
        # ≈ 0.4 h² on any fair mesh; a floor keeps a few lone faces from asking for endless steps
        var1 = max(var1, 0.05 * h2) if count else 0.0
        sigma2 = sigma_edges**2 * h2
        self.steps = int(np.ceil(sigma2 / var1)) if var1 > 0 else 0
        lam = sigma2 / (self.steps * var1) if self.steps else 0.0
        self.w *= lam
        self.diag = lam * self.diag + (1.0 - lam)
        self.W = self._matrix(self.w)

    def _matrix(self, data):
        n = len(self.diag)
        return sp.csr_matrix((data, self.cols, self.indptr), shape=(n, n))

    def _apply(self, O, x):
        return (self.diag[:, None] if x.ndim == 2 else self.diag) * x + O @ x

    def normals(self, normals: np.ndarray) -> np.ndarray:
        """(3, n) normals averaged and renormalised at every step."""
        x = normals.T
        for _ in range(self.steps):
            x = _normalized(self._apply(self.W, x).T, fallback=x.T).T
        return np.ascontiguousarray(x.T)

    def transport(self, normals: np.ndarray, e1: np.ndarray) -> None:
        """Fix the frames (e1, n × e1) the tensors are given in: per 1-ring pair, the unit complex number
        e^{iψ} of the angle at which neighbour j's e1, carried to i by the minimal rotation n_j → n_i, lies
        in i's frame (trimesh2's proj_curv / proj_dcurv)."""
        e2 = _cross(normals, e1)
        spin = np.empty(len(self.rows), complex)

        def pair_spin(s):
            r, c = self.rows[s], self.cols[s]
            nr, nc = np.take(normals, r, axis=1), np.take(normals, c, axis=1)
            ec, er, fr = np.take(e1, c, axis=1), np.take(e1, r, axis=1), np.take(e2, r, axis=1)
            d = _dot(nr, nc)
            scale = _dot(ec, nr) / np.where(d > -1 + 1e-12, 1.0 + d, 1.0)
            cos = _dot(ec, er) - scale * _dot(nc, er)
            sin = _dot(ec, fr) - scale * _dot(nc, fr)
            rho = np.hypot(cos, sin)
            ok = rho > 0
            rho = np.where(ok, rho, 1.0)
            spin[s].real = np.where(ok, cos / rho, 1.0)
            spin[s].imag = sin / rho

        _pairwise(pair_spin, len(spin))
        self.spin = spin

    def tensor(self, LMN):
        """The curvature tensor (L, M, N) in the `transport` frames, diffused.

        As trace (L + N)/2 plus the spin-2 part z = (L − N)/2 + iM, a frame turned by ψ multiplies z by
        e^{2iψ}, so carrying every neighbour into the vertex's frame is one complex sparse matrix.
        """
        L, M, N = LMN
        tr, z = 0.5 * (L + N), 0.5 * (L - N) + 1j * M
        s1 = self.spin
        W2 = self._matrix(self.w * (s1 * s1))
        for _ in range(self.steps):
            tr, z = self._apply(self.W, tr), self._apply(W2, z)
        return tr + z.real, z.imag, tr - z.real

    def dcurv(self, dcurv, phi):
        """The derivative tensor (C111, C112, C122, C222), given in the principal frames at angle φ to the
        `transport` frames, diffused.

        C(X, X, X) at X = (cos θ, sin θ) is Re(ᾱ e^{iθ}) + Re(β̄ e^{3iθ}) with α ∝ (a + c) + i(b + d) and
        β ∝ (a − 3c) + i(3b − d): spin 1 and spin 3, turned by e^{iψ} and e^{3iψ}.
        """
        a, b, c, d = dcurv
        rot = phi[0] + 1j * phi[1]
        rot3 = rot * rot * rot
        alpha = ((a + c) + 1j * (b + d)) * rot
        beta = ((a - 3 * c) + 1j * (3 * b - d)) * rot3
        s1 = self.spin
        W1, W3 = self._matrix(self.w * s1), self._matrix(self.w * (s1 * s1 * s1))
        for _ in range(self.steps):
            alpha, beta = self._apply(W1, alpha), self._apply(W3, beta)
        alpha, beta = alpha * rot.conjugate(), beta * rot3.conjugate()
        c = 0.25 * (alpha.real - beta.real)
        b = 0.25 * (alpha.imag + beta.imag)
        return np.stack([alpha.real - c, b, c, alpha.imag - b])


def _row_sums(x: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(k, p) → (k, r): sums of x[:, bounds[i]:bounds[i + 1]] (0 for an empty range)."""
    starts = bounds[:-1]
    full = bounds[1:] > starts
    out = np.zeros((len(x), len(starts)))
    if full.any():
        # between consecutive non-empty ranges there are only empty ones, so each sum stops where it should
        out[:, full] = np.add.reduceat(x, starts[full], axis=1)
    return out


def _row_blocks(work, indptr: np.ndarray, block: int = 1 << 15) -> None:
    """work(r0, r1) over ranges of whole rows holding about `block` pairs each, on all cores."""
    n = len(indptr) - 1
    cuts = np.unique(np.concatenate([[0], np.searchsorted(indptr, np.arange(block, indptr[-1], block)), [n]]))
    spans = [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
    if _THREADS > 1 and len(spans) > 1:
        with ThreadPoolExecutor(_THREADS) as pool:
            list(pool.map(lambda ab: work(*ab), spans))
    else:
        for a, b in spans:
            work(a, b)


def _pairwise(work, k: int, block: int = 1 << 16) -> None:
    """work(slice) over consecutive blocks of k items (faces, vertex pairs), on all cores."""
    starts = range(0, k, block)
    slices = [slice(a, min(a + block, k)) for a in starts]
    if _THREADS > 1 and len(slices) > 1:
        with ThreadPoolExecutor(_THREADS) as pool:
            list(pool.map(work, slices))
    else:
        for s in slices:
            work(s)


# -- public helpers -------------------------------------------------------------------------------------------
def vertex_normals(vertices, faces) -> np.ndarray:
    """(n, 3) unit vertex normals with Max's weights; vertices without a usable face get (0, 0, 1)."""
    v, f = _checked(vertices, faces)
    return np.ascontiguousarray(_normals_and_areas(_Topology(v, f))["normals"].T)


def corner_areas(vertices, faces) -> np.ndarray:
    """(m, 3) Voronoi corner areas, clipped to the triangle at obtuse corners; rows sum to the face area."""
    v, f = _checked(vertices, faces)
    topo = _Topology(v, f)
    return np.ascontiguousarray(_normals_and_areas(topo)["corner_areas"].reshape(3, topo.m).T)


def feature_size(vertices, faces=None) -> float:
    """F, the radius of `bounding_sphere` of the vertices (of those used by `faces`, when given); 1 if none."""
    p = np.asarray(vertices, np.float64)
    if faces is not None and len(faces):
        used = np.zeros(len(p), bool)
        used[np.asarray(faces).ravel()] = True
        if not used.all():
            p = p[used]
    radius = bounding_sphere(p)[1]
    return radius if radius > 0 else 1.0


def bounding_sphere(points) -> tuple[np.ndarray, float]:
    """(centre, radius) of a sphere holding every point.

    Ritter's sphere (on the diameter between two far-apart points found by farthest-point passes), then
    grown towards the farthest outlier until every point is inside; within a few per cent above the minimal
    sphere (exact for points on a sphere or a torus), and independent of the order of the points.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros(3), 0.0
    s = _unit_scale(p)
    p = p * s
    pt = np.ascontiguousarray(p.T)

    def dist2(q):
        d = pt - q[:, None]
        return _dot(d, d)

    # start from the point farthest from the box centre, not p[0], so the result does not depend on order
    y = p[np.argmax(dist2(0.5 * (p.min(axis=0) + p.max(axis=0))))]
    y = p[np.argmax(dist2(y))]
    z = p[np.argmax(dist2(y))]
    centre, radius = 0.5 * (y + z), 0.5 * float(np.linalg.norm(z - y))
    # each grown sphere holds the previous one, so only points outside the first can ever stick out
    out = p[dist2(centre) > radius * radius]
    while len(out):
        d = np.sqrt(((out - centre) ** 2).sum(axis=1))
        outside = d > radius * (1 + 1e-12)
        if not outside.any():
            break
        out, d = out[outside], d[outside]
        i = int(np.argmax(d))
        # the smallest sphere holding the old one and the outlier
        new = 0.5 * (radius + d[i])
        centre = centre + (new - radius) / d[i] * (out[i] - centre)
        radius = new
    return centre / s, radius / s


# -- view-dependent fields (ALGORITHMS §2–3) ------------------------------------------------------------------
class ViewFields(NamedTuple):
    """Per-vertex view-dependent quantities, DeCarlo's convention (l and w point toward the camera).

    ndotl : cos θ = <n, l>, > 0 on front faces
    kr_s : κ_r·sin²θ = k1 x² + k2 y² with x = <l, e1>, y = <l, e2>
    dwkr : Dwκ, the derivative of κ_r along w = l − cos θ·n (|w| = sin θ)
    dwkr_unit : D_ŵκ = Dwκ / sin θ (sin θ floored at `eps`), the quantity Sline's condition 2 thresholds
    k : (n, 3) light gradient S·w = k1 x e1 + k2 y e2 in model space (tangent; <k, w> = kr_s)
    """

    ndotl: np.ndarray
    kr_s: np.ndarray
    dwkr: np.ndarray
    dwkr_unit: np.ndarray
    k: np.ndarray


def view_fields(fields: SurfaceFields, vertices, camera_position=None, view_direction=None,
                eps: float = 1e-6) -> ViewFields:
    """The view-dependent fields for a perspective camera at `camera_position` or an orthographic view.

    vertices : (n, 3) the positions the fields belong to (a `Mesh` works too)
    camera_position : (3,) model-space camera centre c, so l_i = (c − p_i)/|c − p_i| (perspective)
    view_direction : (3,) the constant l of an orthographic view, pointing from the surface **toward** the
        camera (ALGORITHMS §0; Sline's v is its negative); normalised here
    eps : floor of sin θ in dwkr_unit, where the head-on direction of w is undefined

    Dwκ = [x²(a x + 3b y) + y²(3c x + d y)]/(x² + y²) − 2 cos θ·τ², τ = (k2 − k1) x y/(x² + y²), exact for
    both projections (ALGORITHMS §2); at sin θ = 0 exactly it is set to 0.
    """
    if isinstance(vertices, Mesh):
        vertices = vertices.vertices
    p = np.asarray(vertices, np.float64)
    if p.shape != fields.normals.shape:
        raise ValueError(f"vertices have shape {p.shape} but the fields belong to {fields.normals.shape[0]} "
                         "vertices")
    if (camera_position is None) == (view_direction is None):
        raise ValueError("give exactly one of camera_position (perspective) or view_direction (orthographic)")
    if camera_position is not None:
        l = np.asarray(camera_position, np.float64).reshape(1, 3) - p
    else:
        l = np.broadcast_to(np.asarray(view_direction, np.float64).reshape(1, 3), p.shape)
    norm = np.linalg.norm(l, axis=1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("the camera sits on a vertex, or view_direction is zero: l is undefined there")
    l = l / norm
    cos = np.einsum("ij,ij->i", fields.normals, l)
    x = np.einsum("ij,ij->i", fields.e1, l)
    y = np.einsum("ij,ij->i", fields.e2, l)
    k1, k2 = fields.k1, fields.k2
    kr_s = k1 * x * x + k2 * y * y
    dwkr = radial_derivative(fields, cos, x, y)
    dwkr_unit = dwkr / np.maximum(np.sqrt(x * x + y * y), eps)
    k = (k1 * x)[:, None] * fields.e1 + (k2 * y)[:, None] * fields.e2
    return ViewFields(cos, kr_s, dwkr, dwkr_unit, k)


def radial_derivative(fields: SurfaceFields, cos, x, y, head_on: float = 0.0) -> np.ndarray:
    """D_wκ per vertex from cos θ and l's coordinates (x, y) in the (e1, e2) frame (`view_fields`); 0 where
    sin²θ = x² + y² ≤ `head_on` (fields.glsl uses 1e-12), where the radial direction is undefined."""
    a, b, c, d = fields.dcurv.T
    xx, yy = x * x, y * y
    s2 = xx + yy
    inv = np.where(s2 > head_on, 1.0 / np.where(s2 > head_on, s2, 1.0), 0.0)
    tau = (fields.k2 - fields.k1) * x * y * inv
    dwkr = (xx * (a * x + 3 * b * y) + yy * (3 * c * x + d * y)) * inv - 2 * cos * tau * tau
    return np.where(s2 > head_on, dwkr, 0.0)



def line_faces(fields: SurfaceFields, vertices, faces, eye, toward_eye, orthographic: bool,
               suggestive: tuple[float, float] | None = None, corners: list | None = None) -> np.ndarray:
    """The faces a line pass must look at (a boolean mask over `faces`): those where <n,l> changes sign (the
    contours), and with `suggestive` = (cos θ_c, t_d / F²) also those where κ_r·sin²θ does and conditions 2–3 of
    Eq. 9 can hold. A generous pre-selection (each test with a margin for float32): the geometry shader
    decides exactly, but on llvmpipe it costs ~1 µs a face even when it emits nothing, and a frame's lines touch
    a few per cent of the faces. `corners`: the faces' three columns, contiguous (kept between frames)."""
    p = np.asarray(vertices)
    if orthographic:
        l = np.broadcast_to(np.asarray(toward_eye, np.float64), p.shape)
    else:
        l = np.asarray(eye, np.float64) - p
        l /= np.sqrt(np.einsum("ij,ij->i", l, l))[:, None]
    # per vertex, one bit per test: at or above / at or below each threshold (with the margin); a face crosses
    # a threshold when its corners, OR-ed together, have both bits of that test
    ndotl = np.einsum("ij,ij->i", fields.normals, l)
    code = (ndotl >= -1e-5).view(np.uint8) | (ndotl <= 1e-5).view(np.uint8) << 1
    if suggestive is not None:
        cos_theta_c, t_d_F2 = suggestive
        x, y = np.einsum("ij,ij->i", fields.e1, l), np.einsum("ij,ij->i", fields.e2, l)
        kr_s = fields.k1 * x * x + fields.k2 * y * y
        eps = 1e-5 * max(float(np.abs(kr_s).max()), 1e-300)
        code |= (kr_s >= -eps).view(np.uint8) << 2 | (kr_s <= eps).view(np.uint8) << 3
        # condition 3 of Eq. 9 needs 0 < <n,l> < cos θ_c somewhere on the face
        code |= (ndotl <= cos_theta_c + 1e-5).view(np.uint8) << 4
        # condition 2, D_wκ > t_d·sin θ at a crossing, interpolated from the corners: some corner exceeds
        # t_d·sin θ_c (θ > θ_c there). Two thirds of the faces the sign tests keep on a cortex fail it.
        dwkr = radial_derivative(fields, ndotl, x, y, head_on=1e-12)  # as fields.glsl computes it
        # the least t_d·sin θ over θ in [θ_c, 90°]
        bound = t_d_F2 * (math.sqrt(max(1.0 - cos_theta_c ** 2, 0.0)) if t_d_F2 > 0 else 1.0)
        code |= (dwkr >= bound - 1e-4 * max(float(np.abs(dwkr).max()), 1e-300)).view(np.uint8) << 5
    a, b, c = corners if corners is not None else [np.ascontiguousarray(faces[:, k]) for k in range(3)]
    faces_code = code[a] | code[b] | code[c]
    keep = (faces_code & 0b11) == 0b11
    if suggestive is not None:
        keep |= (faces_code & 0b111101) == 0b111101
    return keep

# -- small vector helpers on (3, m) arrays ---------------------------------------------------------------------
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _normalized(x, fallback):
    """Unit columns of a (3, n) array; zero columns take `fallback` (or (0, 0, 1))."""
    r = np.sqrt(_dot(x, x))
    ok = r > 0
    out = x / np.where(ok, r, 1.0)
    if not ok.all():
        fb = np.array([[0.0], [0.0], [1.0]]) if fallback is None else fallback
        out = np.where(ok, out, np.broadcast_to(fb, out.shape))
    return out


# -- input and caches ----------------------------------------------------------------------------------------
def _checked(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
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
