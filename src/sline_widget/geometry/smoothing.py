"""Optional smoothing of the fields after rtsc/trimesh2 (diffuse_normals, diffuse_curv, diffuse_dcurv), as
repeated 1-ring averages whose weights are tilted to a local linear fit, so a sphere or a cylinder stays exact."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .arrays import cross, dot, normalized, pairwise, row_blocks, row_sums
from .curvature import Topology, tangent_frames


class Diffusion:
    """rtsc-style diffusion (trimesh2's diffuse_normals / diffuse_curv / diffuse_dcurv) as repeated sparse
    1-ring averages.

    One step replaces a value by the mean over the vertex and its 1-ring, weighted by the neighbour's point
    area, a Gaussian of the distance with the mean edge length h as width, and max(0, <n_i, n_j>) so that
    opposite sheets and sharp creases do not mix (rtsc's weights). T such steps, each blended with the
    identity by λ, are a Gaussian of variance T·λ·v₁ (v₁ the per-axis variance of one step) over the
    connected surface: T and λ are chosen to give σ = `sigma_edges`·h. Repeating a 1-ring step keeps the
    cost at ~7n per step whatever σ, and, unlike a Euclidean ball, never reaches across a sulcus.
    """

    def __init__(
        self, topo: Topology, normals: np.ndarray, point_areas: np.ndarray, mean_edge: float, sigma_edges: float
    ):
        n = topo.n
        ring = topo.ring()  # closed 1-rings: every vertex and its edge neighbours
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
        f1, f2 = tangent_frames(normals)
        h2 = mean_edge**2
        var_sum = []

        def rows_block(r0, r1):
            p0, p1 = self.indptr[r0], self.indptr[r1]
            r, c = self.rows[p0:p1], self.cols[p0:p1]
            e = np.take(topo.vt, c, axis=1) - np.take(topo.vt, r, axis=1)
            d2 = dot(e, e)
            du, dv = dot(e, np.take(f1, r, axis=1)), dot(e, np.take(f2, r, axis=1))
            nd = dot(np.take(normals, r, axis=1), np.take(normals, c, axis=1))
            w = np.take(point_areas, c) * np.maximum(nd, 0.0) * np.exp(-0.5 / h2 * d2)
            wu, wv = w * du, w * dv
            S = row_sums(
                np.stack([w, wu, wv, wu * du, wu * dv, wv * dv, w * d2, wu * d2, wv * d2]),
                self.indptr[r0 : r1 + 1] - p0,
            )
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
            self.w[p0:p1] = w * (
                np.take(scale, local) + np.take(scale * t * gu, local) * du + np.take(scale * t * gv, local) * dv
            )
            self.diag[r0:r1] = np.where(lonely, 1.0, area * scale)
            # per-axis variance of one (tilted) step in the tangent plane
            var = scale * (S[6] + t * (gu * S[7] + gv * S[8])) / 2
            var_sum.append((float(var[~lonely].sum()), int((~lonely).sum())))

        row_blocks(rows_block, self.indptr)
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
            x = normalized(self._apply(self.W, x).T, fallback=x.T).T
        return np.ascontiguousarray(x.T)

    def transport(self, normals: np.ndarray, e1: np.ndarray) -> None:
        """Fix the frames (e1, n × e1) the tensors are given in: per 1-ring pair, the unit complex number
        e^{iψ} of the angle at which neighbour j's e1, carried to i by the minimal rotation n_j → n_i, lies
        in i's frame (trimesh2's proj_curv / proj_dcurv)."""
        e2 = cross(normals, e1)
        spin = np.empty(len(self.rows), complex)

        def pair_spin(s):
            r, c = self.rows[s], self.cols[s]
            nr, nc = np.take(normals, r, axis=1), np.take(normals, c, axis=1)
            ec, er, fr = np.take(e1, c, axis=1), np.take(e1, r, axis=1), np.take(e2, r, axis=1)
            d = dot(nr, nc)
            scale = dot(ec, nr) / np.where(d > -1 + 1e-12, 1.0 + d, 1.0)
            cos = dot(ec, er) - scale * dot(nc, er)
            sin = dot(ec, fr) - scale * dot(nc, fr)
            rho = np.hypot(cos, sin)
            ok = rho > 0
            rho = np.where(ok, rho, 1.0)
            spin[s].real = np.where(ok, cos / rho, 1.0)
            spin[s].imag = sin / rho

        pairwise(pair_spin, len(spin))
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
