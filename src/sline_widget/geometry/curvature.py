"""Normals, Voronoi areas, the shape operator and its derivative per vertex, from the faces of a mesh.

* Max, "Weights for computing vertex normals from facet normals", JGT 4(2), 1999 (vertex normals), then turned
  onto the normal of a cubic fitted by least squares to the two-ring in the vertex's frame (as the jet fits of
  Cazals & Pouget 2003 or libigl's quadric fit, but exact on spheres and cylinders like Max's): Max's normal is
  O(h) wherever a ring is not centrally symmetric, which the shape operator's differences over h make O(1);
* Meyer, Desbrun, Schröder & Barr, "Discrete differential-geometry operators for triangulated
  2-manifolds", VisMath 2002, with the Voronoi cell clipped to the triangle as in trimesh2 (point areas);
* Rusinkiewicz, "Estimating curvatures and their derivatives on triangle meshes", 3DPVT 2004: a per-face
  least-squares fit of the shape operator and of the curvature-derivative tensor, carried to the corners by
  the minimal frame rotation and averaged with the weights A_{T,i}/a_i.

Faces go through in blocks small enough that every temporary of a block stays in the CPU cache, as (3, k)
component arrays, on all cores; each step of a block is still one numpy pass over all its faces. Frame
rotations of the tensors are products of unit complex numbers (a symmetric 2-tensor is a spin-0 plus a
spin-2 part, the derivative tensor a spin-1 plus a spin-3 part); face → vertex sums are products with one
prebuilt sparse matrix.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp

from .arrays import checked_arrays, cross, dot, normalized, pairwise, row_blocks, row_sums

_BLOCK = 1 << 14


class Topology:
    """Corner indices, the face → vertex scatter matrix and the stored face frames of a mesh.

    Corner j of face T (vertex faces[T, j]) is column j·m + T of `G`, an (n, 3m) 0/1 matrix, so `G @ x`
    sums per-corner values into their vertices (a sparse product is several times faster than np.add.at).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.n, self.m = len(vertices), len(faces)
        self.vt = np.ascontiguousarray(vertices.T)
        self.rows = np.ascontiguousarray(faces.T, dtype=np.intp).ravel()  # the vertex of every corner
        self.corner = [self.rows[j * self.m : (j + 1) * self.m] for j in range(3)]
        self.G = sp.csr_matrix((np.ones(3 * self.m), (self.rows, np.arange(3 * self.m))), shape=(self.n, 3 * self.m))
        diag = float(np.linalg.norm(np.ptp(vertices, axis=0))) if self.n else 1.0
        # edges below 1e-12 of the box diagonal count as zero length (Mesh.from_arrays welds at 1e-9)
        self.tiny_l2 = (1e-12 * diag) ** 2
        # face frames (n_T, t, b), edges (u, v) in them and the sums Σu², Σuv, Σv², written by the first
        # pass and read by the fits, so positions are gathered once
        self.frames = np.empty((_Frame.ROWS, self.m))
        self.fit_ok = np.empty(self.m, bool)
        self._ring: sp.csr_matrix | None = None

    def each_block(self, work, geometry: bool = False) -> None:
        """Call work(slice of faces, their frame) for consecutive blocks of faces, on all cores; the frame
        is a `_Block` computed from the positions when `geometry`, else the stored `_Frame`.

        numpy drops the GIL inside each array operation, and blocks write disjoint columns of the
        per-corner buffers, so threads need no locking.
        """

        def run(s):
            corner = [c[s] for c in self.corner]
            work(s, _Block(self.vt, corner) if geometry else _Frame(self.frames[:, s], self.fit_ok[s], corner))

        pairwise(run, self.m, _BLOCK)

    def ring(self) -> sp.csr_matrix:
        """The closed 1-rings as an (n, n) sparse pattern: row i holds i and every vertex sharing a face with it
        (its edge neighbours), columns sorted. Built once and shared by the normal fit and the diffusion."""
        if self._ring is None:
            # boolean, so the products hold the patterns only (1 byte an entry; a sum of booleans never cancels)
            vertex_face = sp.csr_matrix(
                (np.ones(len(self.G.indices), bool), self.G.indices % self.m, self.G.indptr), shape=(self.n, self.m)
            )
            ring = vertex_face @ vertex_face.T.tocsr()
            ring.sort_indices()
            self._ring = ring
        return self._ring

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
    n_T = normalize(E_0 × E_1), b = n_T × t; u_j, v_j are E_j in that frame (docs/algorithms.md §1.3).
    """

    def __init__(self, vt: np.ndarray, corner: list):
        self.corner = corner
        p = [np.take(vt, c, axis=1) for c in corner]
        E = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]
        self.E = E
        self.l2 = [dot(e, e) for e in E]
        self.cross = cross(E[0], E[1])  # = (p1 − p0) × (p2 − p0) = 2 A_T n_T
        twice = np.sqrt(dot(self.cross, self.cross))
        self.area = 0.5 * twice
        len0 = np.sqrt(self.l2[0])
        self.nT = self.cross / np.where(twice > 0, twice, 1.0)
        self.t = E[0] / np.where(len0 > 0, len0, 1.0)
        self.b = cross(self.nT, self.t)
        self.u = [dot(e, self.t) for e in E]
        self.v = [dot(e, self.b) for e in E]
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
    """Voronoi corner areas of a block, the cell clipped to the triangle at an obtuse corner (docs/algorithms.md §1.2).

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
        edges = -dot(g.E[k1], g.E[k2])
        q = np.where(edges > 0, 0.25 * A, 0.0) / np.where(edges > 0, edges, 1.0)
        ak = np.where(obtuse[k1], l2[k2] * q, np.where(obtuse[k2], l2[k1] * q, half * (beta[k1] + beta[k2])))
        out.append(np.clip(ak, 0.0, A))
    for k in range(3):
        rest = A - out[(k + 1) % 3] - out[(k + 2) % 3]
        out[k] = np.where(obtuse[k], np.maximum(rest, 0.0), out[k])
    return out


def normals_and_areas(topo: Topology) -> dict:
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
    normals = normalized(np.stack([topo.G @ x for x in nbuf]), fallback=None)
    # every interior edge is counted by both its faces, so this is the mean over edges weighted alike
    mean_edge = sum(edge_sums) / (3 * m) if m else 1.0
    return dict(
        normals=normals, corner_areas=abuf, point_areas=topo.G @ abuf, mean_edge=mean_edge if mean_edge > 0 else 1.0
    )


#: the fit's unknowns, as the powers (p, q) of the monomials X^p·Y^q they multiply: the tilt of the normal, the
#: tangential tensor and the four cubic terms; the first five alone are the quadric fit
_MONOMIALS = ((1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3))
_QUADRIC = 5
#: the weighted moments Σ w·X^p·Y^q the normal matrix needs (2 <= p + q <= 6), then Σ w·Z·X^p·Y^q and
#: Σ w·Z²·X^p·Y^q for the right-hand sides (1 <= p + q <= 3)
_MOMENTS = tuple((d - q, q) for d in range(2, 7) for q in range(d + 1))
_SUMS = len(_MOMENTS) + 2 * len(_MONOMIALS)
#: where the normal matrix's entries lie among the moments
_GRAM = np.array([[_MOMENTS.index((p1 + p2, q1 + q2)) for p2, q2 in _MONOMIALS] for p1, q1 in _MONOMIALS])
#: the share of its norm an unknown's column must keep once the previous ones are fitted (a Cholesky pivot of the
#: normal matrix scaled to a unit diagonal): for the quadric's five, else the vertex keeps its Max normal; for the
#: cubic's four, else the quadric fit is used. The second is high: on an uneven two-ring (a marching-cubes mesh) the
#: cubic terms mostly fit the noise of the positions, while 99% of the rings of the ellipsoid and torus meshes of the
#: tests keep more than 0.12
FIT_MIN_PIVOT = (1e-3, 0.1)
#: a correction of the Max normal by more than the first angle (degrees) is faded out by the second: on a smooth
#: surface Max's error is a small angle, so a larger turn means the two-ring is no smooth graph over the tangent
#: plane (a crease, a rim, a fold, a mesh far coarser than its curvature), where the fit is no better
FIT_TURN = (15.0, 30.0)
_PIECE = 8192  # pairs whose moments are formed at once


def fitted_normals(topo: Topology, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max's normals turned onto the normal of a cubic fitted to each vertex's two-ring (docs/algorithms.md §1.1);
    also returns which vertices got a fit (the others keep their Max normal).

    In the frame (t1, t2, n0) of the Max normal n0, with d = (x, y, z) = p_j − p_i, the surface through p_i is
    2<d, n0 + a·t1 + b·t2> + L·x² + 2M·xy + N·y² + K_zz·z² + C(x, y) = 0, C a cubic in (x, y): per neighbour the
    equation 2a·x + 2b·y + L·x² + 2M·xy + N·y² + C(x, y) = −2z − K_zz·z², fitted by least squares with the
    weight max(0, <n0_i, n0_j>)/max(1, |d|²/h_i²)², h_i the mean length of i's edges (each equation counts as if
    divided by |d|², but the short edges of a sliver fan do not dominate, nor the far side of a thin sheet).
    K_zz is gauge (its term is O(h⁴)); a fixed point sets it to k1 of [[L, M], [M, N]] on a sphere and a cylinder,
    which are then fitted exactly: since Max's normal is exact on them, they keep it. The right-hand side is
    linear in K_zz, so the normal equations are summed once, for −2z and −z², as moments of the offsets.
    """
    n = topo.n
    t1, t2 = tangent_frames(normals)
    ring = topo.ring()
    counts = np.diff(ring.indptr)
    rows = np.repeat(np.arange(n, dtype=ring.indices.dtype), counts)
    # h_i: the mean length of the edges at i (its closed ring holds i itself, at distance 0)
    e = np.take(topo.vt, ring.indices, axis=1) - np.take(topo.vt, rows, axis=1)
    h = np.bincount(rows, np.sqrt(dot(e, e)), minlength=n) / np.maximum(counts - 1, 1)
    del e, rows
    # the closed two-ring; the vertex itself is at distance 0, which gets no weight
    two = ring @ ring
    indptr, cols = two.indptr, two.indices
    del two
    inv_h = np.where(h > 0, 1.0, 0.0) / np.where(h > 0, h, 1.0)
    frames = np.concatenate([t1, t2, normals])
    tilt = np.zeros((2, n))
    ok = np.zeros(n, bool)

    def fit(r0, r1):
        sums = np.empty((_SUMS, r1 - r0))
        # the pairs in cache-sized pieces, the solve over the whole range
        cuts = np.unique(
            np.concatenate([[r0], np.searchsorted(indptr, np.arange(indptr[r0], indptr[r1], _PIECE)), [r1]])
        )
        for a, b in itertools.pairwise(cuts):
            if b > a:
                sums[:, a - r0 : b - r0] = _moments(topo, frames, inv_h, indptr[a : b + 1], cols, a)
        tilt[:, r0:r1], ok[r0:r1] = _solve_fits(sums)

    row_blocks(fit, indptr, block=1 << 16)
    # a turn past FIT_TURN[0] fades out by FIT_TURN[1] (tan of the turn = |tilt|)
    slope = np.hypot(tilt[0], tilt[1])
    lo, hi = np.tan(np.radians(FIT_TURN))
    keep = np.clip((hi - slope) / (hi - lo), 0.0, 1.0)
    turned = normalized(normals + keep * (tilt[0] * t1 + tilt[1] * t2), fallback=normals)
    return np.where(ok, turned, normals), ok


def _moments(topo: Topology, frames, inv_h, bounds, cols, first) -> np.ndarray:
    """(_SUMS, k) moments of the k vertices first … first + k − 1 over their two-ring pairs cols[bounds[0]:bounds[-1]],
    in the units of h_i: (X, Y, Z) = (x, y, z)/h_i; `frames` stacks (t1, t2, n0) as (9, n)."""
    p0, p1 = bounds[0], bounds[-1]
    c = cols[p0:p1]
    counts = np.diff(bounds)
    own = slice(first, first + len(counts))
    fr = np.repeat(frames[:, own], counts, axis=1)
    d = (np.take(topo.vt, c, axis=1) - np.repeat(topo.vt[:, own], counts, axis=1)) * np.repeat(inv_h[own], counts)
    X, Y, Z = dot(d, fr[0:3]), dot(d, fr[3:6]), dot(d, fr[6:9])
    l2 = dot(d, d)
    agree = np.maximum(dot(fr[6:9], np.take(frames[6:9], c, axis=1)), 0.0)
    w = np.where(l2 > 0, agree, 0.0) / np.maximum(l2, 1.0) ** 2
    buf = np.empty((_SUMS, p1 - p0))
    # w·X^p·Y^q degree by degree, each from the one below, written in place from degree 2 on
    level = [w * X, w * Y]
    k = 0
    for _ in range(2, 7):
        nxt = []
        for a in level:
            nxt.append(np.multiply(a, X, out=buf[k]))
            k += 1
        nxt.append(np.multiply(level[-1], Y, out=buf[k]))
        k += 1
        level = nxt
    X2, Y2 = X * X, Y * Y
    mono = {(1, 0): X, (0, 1): Y, (2, 0): X2, (1, 1): X * Y, (0, 2): Y2}
    mono.update({(3, 0): X2 * X, (2, 1): X2 * Y, (1, 2): X * Y2, (0, 3): Y * Y2})
    wz = w * Z
    for f in (wz, wz * Z):
        for pq in _MONOMIALS:
            np.multiply(f, mono[pq], out=buf[k])
            k += 1
    return row_sums(buf, bounds - p0)


def _solve_fits(S: np.ndarray):
    """Solve the fits of `_moments` per vertex (Cholesky, unrolled over the unknowns and vectorised over vertices,
    after scaling to a unit diagonal), the cubic one where all its pivots pass FIT_MIN_PIVOT, else the quadric
    one (the leading block of the same factor) where its five do, and find K_zz; returns the tilt (a, b) and
    whether a fit was made."""
    k, m = len(_MONOMIALS), len(_MOMENTS)
    A = [[S[_GRAM[i, j]] for j in range(k)] for i in range(k)]
    # both right-hand sides at once, (2, r): for −2Z and for −Z²
    rhs = [np.stack([-2.0 * S[m + i], -S[m + k + i]]) for i in range(k)]
    ok = np.all(S[np.diag(_GRAM)] > 0, axis=0)
    D = [np.sqrt(np.where(ok, A[i][i], 1.0)) for i in range(k)]
    C: list = [[None] * k for _ in range(k)]  # the lower factor
    passed = []
    for j in range(k):
        pj = A[j][j] / (D[j] * D[j])
        for q in range(j):
            pj = pj - C[j][q] * C[j][q]
        passed.append(pj > FIT_MIN_PIVOT[j >= _QUADRIC])
        C[j][j] = np.sqrt(np.where(passed[-1], pj, 1.0))
        for i in range(j + 1, k):
            cij = A[i][j] / (D[i] * D[j])
            for q in range(j):
                cij = cij - C[i][q] * C[j][q]
            C[i][j] = cij / C[j][j]
    quadric = ok & np.all(passed[:_QUADRIC], axis=0)
    cubic = quadric & np.all(passed[_QUADRIC:], axis=0)
    y = _forward(C, D, rhs)  # shared: the quadric's factor is the leading block of the cubic's
    cub, quad = _back(C, D, y, k), _back(C, D, y, _QUADRIC)
    # the cubic fit's unknowns where it holds, else the quadric's (the first five suffice)
    sol = [np.where(cubic, c, q) for c, q in zip(cub, quad)]
    s0, s1 = [x[0] for x in sol], [x[1] for x in sol]
    kzz = _gauge(s0, s1, quadric)
    # the unknowns of X and Y are 2a and 2b
    a, b = 0.5 * (s0[0] + kzz * s1[0]), 0.5 * (s0[1] + kzz * s1[1])
    ok = quadric & np.isfinite(a) & np.isfinite(b)
    return np.stack([np.where(ok, a, 0.0), np.where(ok, b, 0.0)]), ok


def _forward(C, D, b):
    """y of (C D) y = b, C the lower Cholesky factor (each b[i] may hold several right-hand sides)."""
    y: list = []
    for i in range(len(b)):
        yi = b[i] / D[i]
        for q in range(i):
            yi = yi - C[i][q] * y[q]
        y.append(yi / C[i][i])
    return y


def _back(C, D, y, k):
    """x of (D C Cᵀ D) x = b over the first k unknowns, from y = `_forward`(C, D, b)."""
    x: list = [None] * k
    for i in range(k - 1, -1, -1):
        xi = y[i]
        for q in range(i + 1, k):
            xi = xi - C[q][i] * x[q]
        x[i] = xi / C[i][i]
    return [x[i] / D[i] for i in range(k)]


def _gauge(s0, s1, ok):
    """K_zz (in units of 1/h, like the tensor) = g(S0 + K_zz·S1), with S0 + K_zz·S1 the fitted tensor as a
    function of K_zz and g(S) = H + clamp(H, −R, R), H the mean and R the half-difference of the principal
    curvatures: k1 on a sphere (R = 0) and a cylinder (|H| = R), continuous at saddles. g is 2-Lipschitz in the
    spectral norm, so the iteration at least halves the error where ‖S1‖ < 1/4 (‖S1‖ is O((h·k)²)); where the
    mesh is too coarse for that, the one step from 0 is kept."""
    L0, M0, N0 = s0[2], 0.5 * s0[3], s0[4]
    L1, M1, N1 = s1[2], 0.5 * s1[3], s1[4]

    def g(kzz, i=slice(None)):
        L, M, N = L0[i] + kzz * L1[i], M0[i] + kzz * M1[i], N0[i] + kzz * N1[i]
        mean, rad = 0.5 * (L + N), np.hypot(0.5 * (L - N), M)
        return mean + np.clip(mean, -rad, rad)

    kzz = np.where(ok, g(0.0), 0.0)
    active = np.flatnonzero(ok & (np.abs(0.5 * (L1 + N1)) + np.hypot(0.5 * (L1 - N1), M1) < 0.25))
    for _ in range(64):
        if not len(active):
            break
        nxt = g(kzz[active], active)
        moved = np.abs(nxt - kzz[active]) > 1e-14 * np.abs(nxt)
        kzz[active] = nxt
        active = active[moved]
    return kzz


def _rotation(g, ni, ei):
    """e^{iψ} of the rotation taking the face axes (t, b) to a vertex's (e1, e2) carried into the face
    plane by the minimal rotation n_i → n_T (docs/algorithms.md §1.3 step 3): ẽ1 = cos ψ·t + sin ψ·b, ẽ2 = n_T × ẽ1.

    Because e1 ⊥ n_i and t, b ⊥ n_T, <ẽ1, t> = <e1, t> − <e1, n_T><n_i, t>/(1 + d) with d = <n_i, n_T>, so
    only dot products are needed, and the inverse rotation (face axes into the vertex plane) gives the same
    angle. Also returns <n_i, t>, <n_i, b>, the normal in the face frame, which the fit needs.
    """
    d = dot(ni, g.nT)
    nt, nb = dot(ni, g.t), dot(ni, g.b)
    et, eb = dot(ei, g.t), dot(ei, g.b)
    # a vertex normal opposite the face normal: trimesh2 negates both axes instead of rotating
    opposite = d <= -1.0 + 1e-12
    scale = dot(ei, g.nT) / np.where(opposite, 1.0, 1.0 + d)
    r = np.empty(len(d), complex)
    r.real = np.where(opposite, -et, et - scale * nt)
    r.imag = np.where(opposite, -eb, eb - scale * nb)
    size = np.abs(r)  # 1 up to rounding
    r = np.where(size > 0, r, 1.0) / np.where(size > 0, size, 1.0)
    return r, nt, nb


def shape_operator(topo: Topology, normals, corner_areas) -> dict:
    """The shape operator per vertex in its initial frame (Rusinkiewicz 2004 §3).

    A symmetric 2-tensor is its trace (L + N)/2 and the spin-2 part z = (L − N)/2 + iM; turning the frame by
    ψ multiplies z by e^{−2iψ}, so the corner transfer P S_T Pᵀ is one complex product.
    """
    m = topo.m
    e1, e2 = tangent_frames(normals)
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
        rhs = [
            u[0] * du[0] + u[1] * du[1] + u[2] * du[2],
            v[0] * du[0] + v[1] * du[1] + v[2] * du[2] + u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2],
            v[0] * dv[0] + v[1] * dv[1] + v[2] * dv[2],
        ]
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


def diagonalize(L, M, N):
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


def curvature_derivative(topo: Topology, st: dict) -> np.ndarray:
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
        rhs = [
            u[0] * dL[0] + u[1] * dL[1] + u[2] * dL[2],
            v[0] * dL[0] + v[1] * dL[1] + v[2] * dL[2] + 2 * (u[0] * dM[0] + u[1] * dM[1] + u[2] * dM[2]),
            2 * (v[0] * dM[0] + v[1] * dM[1] + v[2] * dM[2]) + u[0] * dN[0] + u[1] * dN[1] + u[2] * dN[2],
            v[0] * dN[0] + v[1] * dN[1] + v[2] * dN[2],
        ]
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
    cp: list = [None] * k
    rp: list = [None] * k
    cp[0] = off[0] / dg[0]
    rp[0] = rhs[0] / dg[0]
    for i in range(1, k):
        piv = dg[i] - off[i - 1] * cp[i - 1]
        piv = np.where(piv > 0, piv, 1.0)  # reached only by rounding on an almost singular face
        if i < k - 1:
            cp[i] = off[i] / piv
        rp[i] = (rhs[i] - off[i - 1] * rp[i - 1]) / piv
    x: list = [None] * k
    x[-1] = rp[-1]
    for i in range(k - 2, -1, -1):
        x[i] = rp[i] - cp[i] * x[i + 1]
    return [np.where(ok, xi, 0.0) for xi in x]


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal (e1, e2) with e1 × e2 = n from n alone (Duff et al., JCGT 6(1), 2017): unlike a frame
    from "any incident edge", it does not depend on the order of the faces."""
    x, y, z = normals
    s = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (s + z)
    b = x * y * a
    return np.stack([1.0 + s * x * x * a, s * b, -s * x]), np.stack([b, s + y * y * a, -y])


def vertex_normals(vertices, faces) -> np.ndarray:
    """(n, 3) unit vertex normals with Max's weights; vertices without a usable face get (0, 0, 1)."""
    v, f = checked_arrays(vertices, faces)
    return np.ascontiguousarray(normals_and_areas(Topology(v, f))["normals"].T)


def corner_areas(vertices, faces) -> np.ndarray:
    """(m, 3) Voronoi corner areas, clipped to the triangle at obtuse corners; rows sum to the face area."""
    v, f = checked_arrays(vertices, faces)
    topo = Topology(v, f)
    return np.ascontiguousarray(normals_and_areas(topo)["corner_areas"].reshape(3, topo.m).T)
