"""Triangle meshes as the renderer and the geometry stages see them, cleaned at the boundary.

Every source (a file, a trimesh, a pyvista mesh, arrays) becomes a `Mesh` through `Mesh.from_arrays`, which
validates, welds duplicate vertices, drops degenerate and duplicate faces and orients each connected component
outward (docs/algorithms.md §9, items 1–3). Units are kept as they come.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from .errors import LoadError
from .geometry import RENDER_SMOOTHING, SurfaceFields, feature_size, vertex_normals
from .validation import MAX_COORDINATE, MIN_EXTENT


@dataclass(frozen=True, eq=False)
class Mesh:
    """A cleaned, outward-oriented triangle mesh.

    vertices : (n, 3) float64
    faces : (m, 3) int32, counter-clockwise seen from outside
    """

    vertices: np.ndarray
    faces: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_arrays(cls, vertices, faces, where: str = "arrays", clean: bool = True) -> Mesh:
        """Validate and clean; `where` names the source in error messages."""
        vertices, faces = _validated(vertices, faces, where)
        if clean:
            vertices, faces = weld(vertices, faces)
            faces = drop_bad_faces(vertices, faces)
            if len(faces) == 0:
                raise LoadError(f"{where}: every face is degenerate (zero area); nothing to draw")
            vertices, faces = _compact(vertices, faces)
            faces = orient_outward(vertices, faces)
        for a in (vertices, faces):
            a.setflags(write=False)
        return cls(vertices, faces)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: the axis-aligned box, min row then max row (cached: every frame asks)."""
        if "bounds" not in self._cache:
            self._cache["bounds"] = np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])
        return self._cache["bounds"]

    @property
    def digest(self) -> str:
        """A content hash, the key of every per-mesh cache."""
        if "digest" not in self._cache:
            h = hashlib.blake2b(digest_size=16)
            h.update(self.vertices.tobytes())
            h.update(self.faces.tobytes())
            self._cache["digest"] = h.hexdigest()
        return self._cache["digest"]

    @property
    def feature_size(self) -> float:
        """F, the bounding-sphere radius (`geometry.feature_size`), cached: the length Sline's widths and
        thresholds are measured in."""
        if "feature_size" not in self._cache:
            self._cache["feature_size"] = feature_size(self.vertices)
        return self._cache["feature_size"]

    @property
    def mean_edge(self) -> float:
        """The mean length of the faces' edges (as `SurfaceFields` measures its smoothing in), cached."""
        if "mean_edge" not in self._cache:
            p = self.vertices[self.faces]
            self._cache["mean_edge"] = float(np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2).mean())
        return self._cache["mean_edge"]

    def render_fields(self, show_progress: bool = True):
        """The curvature fields the renderer draws this mesh with: `surface_fields` at σ = RENDER_SMOOTHING
        edges, or for a decimated copy at the σ that spans as much of the surface as its original's does.
        The copy's edges are longer, so its own σ would smooth it more, and the hatching and suggestive
        contours of a streamed frame would thin out against the still frame that follows (on the protease's
        chain decimated to 23k faces, ink 4.2 at σ = 1 and 6.5 at σ = 0.52 against 7.5 at full detail)."""
        return self.surface_fields(self._render_smoothing(), show_progress)

    def surface_fields(self, smoothing: float, show_progress: bool = True):
        """`SurfaceFields.compute` of this mesh, kept for as long as the mesh lives: the decimated copies of
        the level of detail get theirs on a background thread before their first frame, and must not fall out
        of the small shared cache meanwhile."""
        key = ("surface_fields", float(smoothing))
        if key not in self._cache:
            self._cache[key] = SurfaceFields.compute(self, smoothing=smoothing, show_progress=show_progress)
        return self._cache[key]

    @property
    def face_normals(self) -> np.ndarray:
        """(m, 3) float64 unit normals of the faces."""
        p = self.vertices[self.faces]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    @property
    def vertex_normals(self) -> np.ndarray:
        """(n, 3) float64 unit vertex normals with Max's weights (`geometry.vertex_normals`), cached."""
        if "vertex_normals" not in self._cache:
            self._cache["vertex_normals"] = vertex_normals(self.vertices, self.faces)
        return self._cache["vertex_normals"]

    @property
    def is_closed(self) -> bool:
        """Every edge is shared by exactly two faces (then back faces are never seen and can be culled)."""
        if "is_closed" not in self._cache:
            f = self.faces.astype(np.int64)
            a = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
            b = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
            keys = np.minimum(a, b) * len(self.vertices) + np.maximum(a, b)
            _, counts = np.unique(keys, return_counts=True)
            self._cache["is_closed"] = bool(np.all(counts == 2))
        return self._cache["is_closed"]

    def has_decimated(self, faces: int) -> bool:
        """Whether `decimated(faces)` is ready without work."""
        return max(int(faces), 4) >= len(self.faces) or ("decimated", max(int(faces), 4)) in self._cache

    def decimated(self, faces: int) -> Mesh:
        """A copy with about `faces` faces (quadric decimation, vtkQuadricDecimation through PyVista, which
        keeps the shape's curvature where it matters most), cleaned like any other mesh; cached per count.
        Itself when it has no more faces than that."""
        faces = max(int(faces), 4)
        if faces >= len(self.faces):
            return self
        key = ("decimated", faces)
        if key not in self._cache:
            import pyvista as pv

            cells = np.hstack([np.full((len(self.faces), 1), 3, np.int64), self.faces]).ravel()
            reduced = pv.PolyData(np.asarray(self.vertices), cells).decimate(1.0 - faces / len(self.faces))
            tri = reduced.faces.reshape(-1, 4)[:, 1:]
            copy = Mesh.from_arrays(reduced.points, tri, f"{self!r} decimated to {faces} faces")
            copy._cache["render_smoothing"] = self._render_smoothing() * self.mean_edge / copy.mean_edge
            self._cache[key] = copy
        return self._cache[key]

    def _render_smoothing(self) -> float:
        return self._cache.get("render_smoothing", RENDER_SMOOTHING)

    def __repr__(self) -> str:
        return f"Mesh({len(self.vertices)} vertices, {len(self.faces)} faces)"


def _scatter(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum rows of `values` into `n` bins; bincount per column is ~10x faster than np.add.at."""
    return np.stack([np.bincount(index, values[:, j], minlength=n) for j in range(values.shape[1])], axis=1)


def _validated(vertices, faces, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as e:
        raise LoadError(f"{where}: vertices and faces must be numeric arrays ({e})") from None
    if v.ndim != 2 or v.shape[1] != 3:
        raise LoadError(f"{where}: vertices must have shape (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise LoadError(f"{where}: faces must have shape (m, 3) triangles, got {f.shape}")
    if len(v) == 0 or len(f) == 0:
        raise LoadError(f"{where}: the mesh is empty ({len(v)} vertices, {len(f)} faces)")
    if not np.issubdtype(f.dtype, np.integer) and (not np.all(np.isfinite(f)) or np.any(f != np.round(f))):
        raise LoadError(f"{where}: face indices must be whole numbers")
    f = f.astype(np.int64)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise LoadError(
            f"{where}: {int(bad.sum())} vertices have NaN or infinite coordinates "
            f"(first at index {int(np.flatnonzero(bad)[0])})"
        )
    far = float(np.abs(v).max())
    if far > MAX_COORDINATE:
        raise LoadError(
            f"{where}: coordinates reach {far:.3g}; sline-widget draws coordinates within "
            f"±{MAX_COORDINATE:g} (rescale the mesh, e.g. metres to kilometres)"
        )
    if f.min() < 0 or f.max() >= len(v):
        raise LoadError(
            f"{where}: face indices out of range: they span [{f.min()}, {f.max()}] but there are {len(v)} vertices"
        )
    extent = float(np.linalg.norm(np.ptp(v, axis=0)))
    if extent < MIN_EXTENT:
        raise LoadError(
            f"{where}: the mesh is {extent:.3g} across; sline-widget draws meshes at least "
            f"{MIN_EXTENT:g} across (rescale it, e.g. metres to micrometres)"
        )
    return v, f


def weld(vertices: np.ndarray, faces: np.ndarray, rel_tol: float = 1e-9):
    """Merge vertices closer than `rel_tol` times the box diagonal (STL soups, glTF normal seams)."""
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0))) or 1.0
    keys = np.round((vertices - vertices.min(axis=0)) / (diag * rel_tol)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(vertices):
        return vertices, faces
    # keep the file's vertex order (per-vertex data such as sulcal depth refers to it)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return vertices[first[order]], rank[inverse.reshape(-1)][faces]


def drop_bad_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Drop faces with a repeated index, zero area, or the same vertex set as an earlier face."""
    f = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    p = vertices[f]
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    scale = float(np.linalg.norm(np.ptp(vertices, axis=0))) ** 2 or 1.0
    f = f[area2 > 1e-14 * scale]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return f[np.sort(first)]


def _compact(vertices: np.ndarray, faces: np.ndarray):
    used = np.zeros(len(vertices), bool)
    used[faces] = True
    remap = np.cumsum(used) - 1
    return vertices[used], remap[faces].astype(np.int32)


def orient_outward(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Make winding consistent across manifold edges, then each component's signed volume positive.

    Consistency: a breadth-first tree over the face-adjacency graph, with the flip parity of every face
    accumulated along its tree path by pointer jumping (vectorised; no Python loop over faces).
    Outward: the signed volume sum <p0, p1 x p2>/6 about the component's centroid, exact for closed
    components and the natural choice for open patches.
    """
    m = len(faces)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(m), 3)
    key = np.sort(e, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    manifold = counts[inv] == 2
    order = np.argsort(inv[manifold], kind="stable")
    idx = np.flatnonzero(manifold)[order].reshape(-1, 2)
    fa, fb = owner[idx[:, 0]], owner[idx[:, 1]]
    # same direction on a shared edge = inconsistent winding between the two faces
    same = (e[idx[:, 0], 0] == e[idx[:, 1], 0]).astype(np.int8)
    keep = fa != fb
    fa, fb, same = fa[keep], fb[keep], same[keep]

    n_comp, comp = csgraph.connected_components(
        sp.coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(m, m)), directed=False
    )
    flip = np.zeros(m, bool)
    if same.any():
        # super-root m links to one face per component, so one BFS covers everything
        roots = np.unique(comp, return_index=True)[1]
        rows = np.concatenate([fa, fb, np.full(n_comp, m), roots])
        cols = np.concatenate([fb, fa, roots, np.full(n_comp, m)])
        lab = np.concatenate([same, same, np.zeros(2 * n_comp, np.int8)]) + 1
        g = sp.csr_matrix((lab, (rows, cols)), shape=(m + 1, m + 1))
        _, pred = csgraph.breadth_first_order(g, m, directed=False, return_predecessors=True)
        pred = pred[:m]
        parity = (np.asarray(g[np.arange(m), pred]).ravel() - 1).astype(np.int8)
        anc = pred.copy()
        anc = np.append(anc, m)
        parity = np.append(parity, 0)
        while np.any(anc[:m] != m):
            parity = parity ^ parity[anc]
            anc = anc[anc]
        flip = parity[:m].astype(bool)

    f = faces.copy()
    f[flip] = f[flip][:, ::-1]
    p = vertices[f]
    centroid = _scatter(comp, p.mean(axis=1), n_comp) / np.bincount(comp, minlength=n_comp)[:, None]
    c = centroid[comp]
    vol = np.einsum("ij,ij->i", p[:, 0] - c, np.cross(p[:, 1] - c, p[:, 2] - c))
    inward = np.bincount(comp, vol, minlength=n_comp) < 0
    f[inward[comp]] = f[inward[comp]][:, ::-1]
    return f.astype(np.int32)
