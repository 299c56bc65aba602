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
* the light gradient k = S·w of Lawonn et al. (LKEP14) as derived in ALGORITHMS §3.

Conventions (trimesh2): outward normals, II(x, y) = <D_x n, y> without a minus sign, so an outward sphere of
radius r has k1 = k2 = +1/r; |k1| >= |k2|; e2 = n × e1; dcurv = (C111, C112, C122, C222) in the (e1, e2)
frame, so flipping e1 negates it. F is the bounding-sphere radius (Ritter 1990, grown until it holds every
vertex; within a few per cent of the minimal sphere).

Everything is float64 numpy over all faces at once (per-face quantities are (3, m) component arrays, so each
arithmetic step is one pass over contiguous memory); face → vertex sums go through one prebuilt sparse
matrix. Results are cached in memory by content and, optionally, on disk as ``<digest>.npz``.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .mesh import Mesh
from .progress import progress

__all__ = ["SurfaceFields", "ViewFields", "corner_areas", "feature_size", "vertex_normals", "view_fields"]

#: bump when the numbers `compute` returns change, so stale disk caches are never read
CACHE_VERSION = 1
#: environment variable naming a folder for the on-disk cache (used when `cache_dir` is not given)
CACHE_ENV = "SLINE_WIDGET_CACHE"
DEFAULT_SMOOTHING = 0.0
_MEMORY_CACHE: OrderedDict[str, "SurfaceFields"] = OrderedDict()
_MEMORY_CACHE_SIZE = 8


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

    def __post_init__(self):
        for f in fields(self):
            a = getattr(self, f.name)
            if isinstance(a, np.ndarray):
                a.setflags(write=False)

    @classmethod
    def compute(cls, vertices, faces=None, smoothing: float = DEFAULT_SMOOTHING, cache_dir=None,
                show_progress: bool = True) -> "SurfaceFields":
        """The fields of a mesh, from the memory cache, the disk cache, or computed.

        vertices : (n, 3) float, or a `Mesh` (then `faces` is left out)
        faces : (m, 3) int, counter-clockwise seen from outside. Raw arrays are used as given (no welding
            or reorientation: an inward-wound mesh gives negative curvature); `Mesh.from_arrays` cleans.
        smoothing : width σ of the Gaussian diffusion of normals and of the curvature tensor, in mean edge
            lengths (rtsc's filters); 0 turns it off.
        cache_dir : folder for ``<digest>.npz`` files; default ``$SLINE_WIDGET_CACHE``, and no disk cache when
            neither is set
        show_progress : draw a progress bar for steps that take over a second
        """
        if isinstance(vertices, Mesh):
            if faces is not None:
                raise TypeError("give either a Mesh or (vertices, faces), not both")
            mesh_digest = vertices.digest
            v, f = vertices.vertices, vertices.faces
        else:
            if faces is None:
                raise TypeError("faces are required when vertices is not a Mesh")
            v, f = _checked(vertices, faces)
            mesh_digest = None
        smoothing = float(smoothing)
        if not (np.isfinite(smoothing) and smoothing >= 0):
            raise ValueError(f"smoothing must be a finite number >= 0, got {smoothing!r}")
        key = _key(v, f, mesh_digest, smoothing)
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
class _Faces:
    """Per-face quantities shared by every step, as (3, m) component arrays.

    Corner j of face T sits at p_j; E_j = p_{j+2} - p_{j+1} is the edge opposite it. The face frame is
    t = E_0/|E_0|, n_T = normalize(E_0 × E_1), b = n_T × t (ALGORITHMS §1.3).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        n, m = len(vertices), len(faces)
        self.n, self.m = n, m
        self.corner = [np.ascontiguousarray(faces[:, j], dtype=np.intp) for j in range(3)]
        vt = np.ascontiguousarray(vertices.T)
        p = [np.take(vt, c, axis=1) for c in self.corner]
        self.E = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]
        self.l2 = [_dot(e, e) for e in self.E]
        cross = _cross(self.E[0], self.E[1])
        twice_area = np.sqrt(_dot(cross, cross))
        self.area = 0.5 * twice_area
        # corner c of face T is column c*m + T; summing rows of this matrix scatters corners to vertices
        rows = np.concatenate(self.corner)
        self.G = sp.csr_matrix((np.ones(3 * m), (rows, np.arange(3 * m))), shape=(n, 3 * m))
        self.cross = cross
        with np.errstate(invalid="ignore", divide="ignore"):
            self.nT = cross / np.where(twice_area > 0, twice_area, 1.0)
            len0 = np.sqrt(self.l2[0])
            self.t = self.E[0] / np.where(len0 > 0, len0, 1.0)
        self.b = _cross(self.nT, self.t)
        # edges in the face frame
        self.u = [_dot(e, self.t) for e in self.E]
        self.v = [_dot(e, self.b) for e in self.E]
        suu = sum(u * u for u in self.u)
        svv = sum(v * v for v in self.v)
        suv = sum(u * v for u, v in zip(self.u, self.v))
        self.suu, self.svv, self.suv = suu, svv, suv
        # suu·svv − suv² = 12 A² (Lagrange's identity over the three edges); relative to (Σ l²)² it is the
        # conditioning of both least-squares fits, 1/4 for an equilateral face and 0 for a degenerate one
        quality = 12.0 * self.area**2 / np.maximum((suu + svv) ** 2, 1e-300)
        self.fit_ok = (quality > 1e-12) & (twice_area > 0)

    def scatter(self, corner_values) -> np.ndarray:
        """Sum three (m,) per-corner arrays (or (k, m) stacks) into (n,) (or (k, n)) vertex sums."""
        x = np.concatenate(corner_values, axis=-1)
        if x.ndim == 1:
            return self.G @ x
        return np.stack([self.G @ row for row in x])


def _compute(vertices: np.ndarray, faces: np.ndarray, smoothing: float, show: bool) -> dict:
    n = len(vertices)
    state: dict = {}

    def prepare():
        state["F"] = _Faces(vertices, faces)

    def normals():
        F = state["F"]
        state["normals"] = _max_normals(F)
        state["corner_areas"] = _corner_areas(F)
        state["point_areas"] = F.scatter(list(state["corner_areas"]))

    def smooth_normals():
        if smoothing > 0:
            F = state["F"]
            state["W"] = _diffusion(vertices, faces, F, state["normals"], state["point_areas"], smoothing)
            state["normals"] = _normalized(state["W"] @ state["normals"].T, fallback=state["normals"].T).T
            # the smoothed normals replace the Max normals everywhere below

    def curvature():
        state.update(_curvature(state["F"], state["normals"], state["corner_areas"]))

    def smooth_curvature():
        if smoothing > 0:
            state.update(_diffuse_curvature(state, vertices))

    def dcurv():
        state["dcurv"] = _dcurv(state["F"], state)

    steps = [prepare, normals, smooth_normals, curvature, smooth_curvature, dcurv]
    for step in progress(steps, desc="surface fields", total=len(steps), show=show and len(faces) > 200_000):
        step()
    nrm = state["normals"]
    e1, e2 = state["e1"], state["e2"]
    return dict(normals=np.ascontiguousarray(nrm.T), k1=state["k1"], k2=state["k2"],
                e1=np.ascontiguousarray(e1.T), e2=np.ascontiguousarray(e2.T),
                dcurv=np.ascontiguousarray(state["dcurv"].T), point_areas=state["point_areas"],
                feature_size=feature_size(vertices, faces))


def _max_normals(F: _Faces) -> np.ndarray:
    """(3, n) unit normals, Σ (A×B)/(|A|²|B|²) over the corners (Max 1999; exact on a sphere).

    A×B is the same face cross product at every corner; the two edges at corner j are E_{j+1} and E_{j+2}.
    Faces with a (near) zero-length edge are skipped: their 1/|A|²|B|² weight would swamp the sum.
    """
    mean_l2 = float(np.mean(F.l2[0])) if F.m else 1.0
    tiny = 1e-18 * mean_l2
    weights = []
    for j in range(3):
        a, b = F.l2[(j + 1) % 3], F.l2[(j + 2) % 3]
        ok = (a > tiny) & (b > tiny)
        weights.append(np.where(ok, 1.0 / np.where(ok, a * b, 1.0), 0.0))
    # the weights span many decades on graded meshes; scale before summing so nothing overflows
    sums = np.stack([F.G @ np.concatenate([w * F.cross[c] for w in weights]) for c in range(3)])
    return _normalized(sums, fallback=None)


def _corner_areas(F: _Faces) -> np.ndarray:
    """(3, m) Voronoi corner areas, the cell clipped to the triangle at an obtuse corner (ALGORITHMS §1.2)."""
    l2, area = F.l2, F.area
    beta = [l2[j] * (l2[(j + 1) % 3] + l2[(j + 2) % 3] - l2[j]) for j in range(3)]
    bsum = beta[0] + beta[1] + beta[2]
    with np.errstate(invalid="ignore", divide="ignore"):
        acute = [0.5 * area * (beta[(j + 1) % 3] + beta[(j + 2) % 3]) / np.where(bsum > 0, bsum, 1.0)
                 for j in range(3)]
    out = np.stack(acute)
    # obtuse (or right) corner m: the others get |p_k − p_m|² tan∠_k / 8 = −l² A/(4 <E_m, E_k'>)
    for mo in range(3):
        k1, k2 = (mo + 1) % 3, (mo + 2) % 3
        sel = (beta[mo] <= 0) & (area > 0)
        if not sel.any():
            continue
        Em = [c[sel] for c in F.E[mo]]
        d_k2 = _dot(Em, [c[sel] for c in F.E[k2]])  # angle at corner k1 is between E_m and E_k2
        d_k1 = _dot(Em, [c[sel] for c in F.E[k1]])
        a = area[sel]
        with np.errstate(invalid="ignore", divide="ignore"):
            a_k1 = np.where(d_k2 < 0, -0.25 * l2[k2][sel] * a / np.where(d_k2 < 0, d_k2, -1.0), 0.0)
            a_k2 = np.where(d_k1 < 0, -0.25 * l2[k1][sel] * a / np.where(d_k1 < 0, d_k1, -1.0), 0.0)
        a_k1 = np.minimum(a_k1, 0.5 * a)
        a_k2 = np.minimum(a_k2, 0.5 * a)
        out[k1, sel], out[k2, sel] = a_k1, a_k2
        out[mo, sel] = a - a_k1 - a_k2
    out[:, ~(area > 0)] = 0.0
    return out


def _frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal (e1, e2) with e1 × e2 = n from n alone (Duff et al., JCGT 6(1), 2017), so the frame,
    unlike one built from "any incident edge", does not depend on the order of the faces."""
    x, y, z = normals
    s = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (s + z)
    b = x * y * a
    e1 = np.stack([1.0 + s * x * x * a, s * b, -s * x])
    e2 = np.stack([b, s + y * y * a, -y])
    return e1, e2


def _rotation(F: _Faces, j: int, e1: np.ndarray, normals: np.ndarray):
    """cos ψ, sin ψ of the 2×2 rotation P taking face axes (t, b) to the vertex axes of corner j rotated into
    the face plane by the minimal rotation n_i → n_T (ALGORITHMS §1.3 step 3): ẽ1 = cos ψ·t + sin ψ·b.

    Because e1 ⊥ n_i and t, b ⊥ n_T, <ẽ1, t> = <e1, t> − <e1, n_T><n_i, t>/(1 + d), d = <n_i, n_T>, so only
    dot products are needed; the inverse rotation (face frame into the vertex plane) gives the same P.
    Also returns <n_i, t> and <n_i, b>, which the normal-difference fit reuses.
    """
    c = F.corner[j]
    ni = np.take(normals, c, axis=1)
    ei = np.take(e1, c, axis=1)
    d = _dot(ni, F.nT)
    nt, nb = _dot(ni, F.t), _dot(ni, F.b)
    en = _dot(ei, F.nT)
    opposite = d <= -1.0 + 1e-12
    scale = en / np.where(opposite, 1.0, 1.0 + d)
    cos = _dot(ei, F.t) - scale * nt
    sin = _dot(ei, F.b) - scale * nb
    # a vertex normal opposite the face normal: trimesh2 negates both axes instead of rotating
    cos = np.where(opposite, -_dot(ei, F.t), cos)
    sin = np.where(opposite, -_dot(ei, F.b), sin)
    r = np.hypot(cos, sin)  # 1 up to rounding; renormalised so repeated use stays orthogonal
    ok = r > 0
    return np.where(ok, cos / np.where(ok, r, 1.0), 1.0), np.where(ok, sin / np.where(ok, r, 1.0), 0.0), nt, nb


def _weights(F: _Faces, corner_areas: np.ndarray) -> list[np.ndarray]:
    """A_{T,i}/a_i over the faces whose fit is valid, so each vertex's weights sum to one."""
    ca = np.where(F.fit_ok, corner_areas, 0.0)
    a = F.scatter(list(ca))
    inv = np.where(a > 0, 1.0 / np.where(a > 0, a, 1.0), 0.0)
    return [ca[j] * np.take(inv, F.corner[j]) for j in range(3)]


def _curvature(F: _Faces, normals: np.ndarray, corner_areas: np.ndarray) -> dict:
    """Principal curvatures and directions (Rusinkiewicz 2004 §3)."""
    e1, e2 = _frames(normals)
    rot = [_rotation(F, j, e1, normals) for j in range(3)]
    # normal differences in the face frame: ΔN_j = n_{j+2} − n_{j+1}
    du = [rot[(j + 2) % 3][2] - rot[(j + 1) % 3][2] for j in range(3)]
    dv = [rot[(j + 2) % 3][3] - rot[(j + 1) % 3][3] for j in range(3)]
    u, v = F.u, F.v
    r0 = sum(u[j] * du[j] for j in range(3))
    r1 = sum(v[j] * du[j] + u[j] * dv[j] for j in range(3))
    r2 = sum(v[j] * dv[j] for j in range(3))
    ok = F.fit_ok
    L, M, N = _tridiagonal([F.suu, F.suu + F.svv, F.svv], [F.suv, F.suv], [r0, r1, r2], ok)
    w = _weights(F, corner_areas)
    parts = [[], [], []]
    for j in range(3):
        c, s = rot[j][0], rot[j][1]
        # S_i = P S_T Pᵀ with P = [[c, s], [−s, c]]
        cc, ss, cs = c * c, s * s, c * s
        parts[0].append(w[j] * (L * cc + 2 * M * cs + N * ss))
        parts[1].append(w[j] * ((N - L) * cs + M * (cc - ss)))
        parts[2].append(w[j] * (L * ss - 2 * M * cs + N * cc))
    T = [F.scatter(p) for p in parts]
    k1, k2, cphi, sphi = _diagonalize(*T)
    return dict(L=T[0], M=T[1], N=T[2], k1=k1, k2=k2, frame0=(e1, e2), phi=(cphi, sphi),
                e1=cphi * e1 + sphi * e2, e2=cphi * e2 - sphi * e1, rot=rot, w=w)


def _diagonalize(L, M, N):
    """Eigen-decomposition of [[L, M], [M, N]], ordered by |k|: k1, k2 and (cos φ, sin φ) of e1 in the
    input frame, e1' = cos φ·e1 + sin φ·e2 (then e2' = n × e1' = cos φ·e2 − sin φ·e1)."""
    mean = 0.5 * (L + N)
    half = 0.5 * (L - N)
    rad = np.hypot(half, M)
    big, small = mean + rad, mean - rad
    phi = 0.5 * np.arctan2(M, half)  # the eigenvector of `big`
    c, s = np.cos(phi), np.sin(phi)
    swap = np.abs(small) > np.abs(big)
    k1 = np.where(swap, small, big)
    k2 = np.where(swap, big, small)
    return k1, k2, np.where(swap, -s, c), np.where(swap, c, s)


def _dcurv(F: _Faces, st: dict) -> np.ndarray:
    """(4, n) curvature derivative (C111, C112, C122, C222) in the principal frame (Rusinkiewicz 2004 §4)."""
    k1, k2 = st["k1"], st["k2"]
    cphi, sphi = st["phi"]
    Lf, Mf, Nf, P = [], [], [], []
    for j in range(3):
        cidx = F.corner[j]
        c0, s0 = st["rot"][j][0], st["rot"][j][1]
        cp, sp_ = np.take(cphi, cidx), np.take(sphi, cidx)
        # principal axes of the vertex in the face frame: compose the frame rotation φ with ψ
        c = cp * c0 - sp_ * s0
        s = cp * s0 + sp_ * c0
        P.append((c, s))
        a, b = np.take(k1, cidx), np.take(k2, cidx)
        # Pᵀ diag(k1, k2) P
        Lf.append(c * c * a + s * s * b)
        Mf.append(c * s * (a - b))
        Nf.append(s * s * a + c * c * b)
    u, v = F.u, F.v
    dL = [Lf[(j + 2) % 3] - Lf[(j + 1) % 3] for j in range(3)]
    dM = [Mf[(j + 2) % 3] - Mf[(j + 1) % 3] for j in range(3)]
    dN = [Nf[(j + 2) % 3] - Nf[(j + 1) % 3] for j in range(3)]
    r = [sum(u[j] * dL[j] for j in range(3)),
         sum(v[j] * dL[j] + 2 * u[j] * dM[j] for j in range(3)),
         sum(2 * v[j] * dM[j] + u[j] * dN[j] for j in range(3)),
         sum(v[j] * dN[j] for j in range(3))]
    suu, suv, svv = F.suu, F.suv, F.svv
    a, b, cc, d = _tridiagonal([suu, 2 * suu + svv, suu + 2 * svv, svv], [suv, 2 * suv, suv], r, F.fit_ok)
    w = st["w"]
    parts = [[], [], [], []]
    for j in range(3):
        x1, x2 = P[j]          # X = ẽ1 in (t, b)
        y1, y2 = -x2, x1       # Y = ẽ2 = n_T × ẽ1
        x11, x12, x22 = x1 * x1, x1 * x2, x2 * x2
        parts[0].append(w[j] * (a * x1 * x11 + 3 * b * x11 * x2 + 3 * cc * x1 * x22 + d * x2 * x22))
        parts[1].append(w[j] * (a * x11 * y1 + b * (x11 * y2 + 2 * x12 * y1)
                                + cc * (2 * x12 * y2 + x22 * y1) + d * x22 * y2))
        parts[2].append(w[j] * (a * x1 * y1 * y1 + b * (2 * x1 * y1 * y2 + x2 * y1 * y1)
                                + cc * (x1 * y2 * y2 + 2 * x2 * y1 * y2) + d * x2 * y2 * y2))
        parts[3].append(w[j] * (a * y1**3 + 3 * b * y1 * y1 * y2 + 3 * cc * y1 * y2 * y2 + d * y2**3))
    return np.stack([F.scatter(p) for p in parts])


def _tridiagonal(diag, off, rhs, ok):
    """Solve the symmetric positive definite tridiagonal normal equations of every face at once (LDLᵀ
    without pivoting, stable for SPD); faces not `ok` get zeros."""
    dg = [np.where(ok, x, 1.0) for x in diag]
    of = [np.where(ok, x, 0.0) for x in off]
    rs = [np.where(ok, x, 0.0) for x in rhs]
    k = len(dg)
    cp, rp = [None] * k, [None] * k
    piv = dg[0]
    cp[0] = of[0] / piv if k > 1 else None
    rp[0] = rs[0] / piv
    for i in range(1, k):
        piv = dg[i] - of[i - 1] * cp[i - 1]
        piv = np.where(piv > 0, piv, 1.0)  # only rounding on an almost singular face can get here
        if i < k - 1:
            cp[i] = of[i] / piv
        rp[i] = (rs[i] - of[i - 1] * rp[i - 1]) / piv
    x = [None] * k
    x[-1] = rp[-1]
    for i in range(k - 2, -1, -1):
        x[i] = rp[i] - cp[i] * x[i + 1]
    return [np.where(ok, xi, 0.0) for xi in x]


# -- smoothing ------------------------------------------------------------------------------------------------
def _diffusion(vertices, faces, F: _Faces, normals, point_areas, sigma_edges: float):
    raise NotImplementedError


def _diffuse_curvature(st: dict, vertices) -> dict:
    raise NotImplementedError


# -- public helpers -------------------------------------------------------------------------------------------
def vertex_normals(vertices, faces) -> np.ndarray:
    """(n, 3) unit vertex normals with Max's weights; vertices without a usable face get (0, 0, 1)."""
    v, f = _checked(vertices, faces)
    return np.ascontiguousarray(_max_normals(_Faces(v, f)).T)


def corner_areas(vertices, faces) -> np.ndarray:
    """(m, 3) Voronoi corner areas, clipped to the triangle at obtuse corners; rows sum to the face area."""
    v, f = _checked(vertices, faces)
    return np.ascontiguousarray(_corner_areas(_Faces(v, f)).T)


def feature_size(vertices, faces=None) -> float:
    """F, the radius of a bounding sphere of the vertices (of those used by `faces`, when given).

    Ritter's sphere (the two extreme points along the spread of one farthest-point pass), then grown
    towards the farthest outlier until every point is inside, a handful of vectorised passes.
    """
    p = np.asarray(vertices, np.float64)
    if faces is not None and len(faces):
        used = np.zeros(len(p), bool)
        used[np.asarray(faces).ravel()] = True
        p = p[used]
    if len(p) == 0:
        return 1.0
    x = p[0]
    y = p[np.argmax(((p - x) ** 2).sum(1))]
    z = p[np.argmax(((p - y) ** 2).sum(1))]
    centre, radius = 0.5 * (y + z), 0.5 * float(np.linalg.norm(z - y))
    for _ in range(64):
        d2 = ((p - centre) ** 2).sum(1)
        i = int(np.argmax(d2))
        dist = float(np.sqrt(d2[i]))
        if dist <= radius * (1 + 1e-12):
            break
        # the smallest sphere holding the old one and the outlier
        new = 0.5 * (radius + dist)
        centre = centre + (new - radius) / dist * (p[i] - centre)
        radius = new
    return radius if radius > 0 else 1.0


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
    a, b, c, d = fields.dcurv.T
    xx, yy = x * x, y * y
    s2 = xx + yy
    inv = np.where(s2 > 0, 1.0 / np.where(s2 > 0, s2, 1.0), 0.0)
    kr_s = k1 * xx + k2 * yy
    tau = (k2 - k1) * x * y * inv
    dwkr = (xx * (a * x + 3 * b * y) + yy * (3 * c * x + d * y)) * inv - 2 * cos * tau * tau
    dwkr = np.where(s2 > 0, dwkr, 0.0)
    dwkr_unit = dwkr / np.maximum(np.sqrt(s2), eps)
    k = (k1 * x)[:, None] * fields.e1 + (k2 * y)[:, None] * fields.e2
    return ViewFields(cos, kr_s, dwkr, dwkr_unit, k)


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
            np.savez(fh, **{f.name: getattr(result, f.name) for f in fields(result)})
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only or full cache folder only costs the recomputation next time


def _load(path: Path, n: int) -> SurfaceFields | None:
    try:
        with np.load(path) as z:
            data = {f.name: z[f.name] for f in fields(SurfaceFields)}
    except (OSError, KeyError, ValueError, EOFError):
        return None
    data["feature_size"] = float(data["feature_size"])
    if data["normals"].shape != (n, 3):
        return None
    return SurfaceFields(**data)
