"""View-dependent fields (docs/algorithms.md §2–3): <n, l>, κ_r·sin²θ, D_wκ and the light gradient for one camera,
after DeCarlo, Finkelstein, Rusinkiewicz & Santella, "Suggestive contours for conveying shape", SIGGRAPH 2003,
and DeCarlo, Finkelstein & Rusinkiewicz, "Interactive rendering of suggestive contours with temporal
coherence", NPAR 2004; the light gradient k = S·w of Lawonn et al. (LKEP14); and the CPU pre-selection of the
faces a line pass must look at, which tests the same quantities."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from .fields import SurfaceFields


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


def view_fields(
    fields: SurfaceFields, vertices, camera_position=None, view_direction=None, eps: float = 1e-6
) -> ViewFields:
    """The view-dependent fields for a perspective camera at `camera_position` or an orthographic view.

    vertices : (n, 3) the positions the fields belong to (a `Mesh` works too)
    camera_position : (3,) model-space camera centre c, so l_i = (c − p_i)/|c − p_i| (perspective)
    view_direction : (3,) the constant l of an orthographic view, pointing from the surface **toward** the
        camera (docs/algorithms.md §0; Sline's v is its negative); normalised here
    eps : floor of sin θ in dwkr_unit, where the head-on direction of w is undefined

    Dwκ = [x²(a x + 3b y) + y²(3c x + d y)]/(x² + y²) − 2 cos θ·τ², τ = (k2 − k1) x y/(x² + y²), exact for
    both projections (docs/algorithms.md §2); at sin θ = 0 exactly it is set to 0.
    """
    vertices = getattr(vertices, "vertices", vertices)
    p = np.asarray(vertices, np.float64)
    if p.shape != fields.normals.shape:
        raise ValueError(f"vertices have shape {p.shape} but the fields belong to {fields.normals.shape[0]} vertices")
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


def face_neighbours(faces) -> np.ndarray:
    """(m, 3) the face across each edge (k, k+1) of each face, consistently oriented (it holds the edge the
    other way round), or -1 where there is none: a boundary edge, or one whose neighbour is flipped. On a
    non-manifold edge one of the faces."""
    f = np.asarray(faces, np.int64)
    m, n = len(f), int(f.max()) + 1 if len(f) else 0
    a, b = f.T.ravel(), np.roll(f, -1, axis=1).T.ravel()  # edge k of face i at k·m + i
    keys = a * n + b
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    at = np.minimum(np.searchsorted(sorted_keys, b * n + a), max(len(keys) - 1, 0))
    found = sorted_keys[at] == b * n + a if len(keys) else np.zeros(0, bool)
    return np.where(found, order[at] % max(m, 1), -1).reshape(3, m).T


def adjacency_indices(faces, neighbours) -> np.ndarray:
    """(m, 6) the indices of GL's triangles with adjacency: v0, a01, v1, a12, v2, a20, where a_ij is the far
    vertex of the face across edge (i, j); where there is none, the face's own third vertex, which the line
    shader reads as a boundary edge."""
    f = np.asarray(faces, np.int64)
    out = np.empty((len(f), 6), np.int64)
    out[:, 0::2] = f
    for k in range(3):
        own = f[:, (k + 2) % 3]
        nb = neighbours[:, k]
        other = f[np.maximum(nb, 0)]
        # the neighbour's vertex that is neither end of the shared edge
        far = np.where(
            (other[:, 0] != f[:, k]) & (other[:, 0] != f[:, (k + 1) % 3]),
            other[:, 0],
            np.where((other[:, 1] != f[:, k]) & (other[:, 1] != f[:, (k + 1) % 3]), other[:, 1], other[:, 2]),
        )
        out[:, 2 * k + 1] = np.where(nb >= 0, far, own)
    return out


def toward(points: np.ndarray, eye, toward_eye, orthographic: bool) -> np.ndarray:
    """(n, 3) unit l at each point, toward the eye: `toward_eye` everywhere in an orthographic view."""
    if orthographic:
        return np.broadcast_to(np.asarray(toward_eye, np.float64), points.shape)
    l = np.asarray(eye, np.float64) - points
    return l / np.sqrt(np.einsum("ij,ij->i", l, l))[:, None]


def line_faces(
    fields: SurfaceFields,
    vertices,
    faces,
    eye,
    toward_eye,
    orthographic: bool,
    suggestive: tuple | None = None,
    corners: list | None = None,
    neighbours: np.ndarray | None = None,
    starts: np.ndarray | None = None,
) -> np.ndarray:
    """The faces a line pass must look at (a boolean mask over `faces`): those where <n,l> changes sign (the
    contours), and with `suggestive` = (cos θ_c, t_d / F²) also those where κ_r·sin²θ does and conditions 2–3 of
    Eq. 9 can hold. A generous pre-selection (each test with a margin for float32): the geometry shader
    decides exactly, but on llvmpipe it costs ~1 µs a face even when it emits nothing, and a frame's lines touch
    a few per cent of the faces. `corners`: the faces' three columns, contiguous (kept between frames).
    With `neighbours` (`face_neighbours`) also the faces of the mesh's own outline: a boundary edge, or an edge
    between a front- and a back-facing face by the faces' own normals.

    Several meshes at once (`concatenate`): `starts`, the first vertex of each, gives each its own float margins;
    `suggestive` may then hold one value per vertex (cos θ_c = −2 where a mesh has none: no face passes it)."""
    p = np.asarray(vertices)
    l = toward(p, eye, toward_eye, orthographic)
    # per vertex, one bit per test: at or above / at or below each threshold (with the margin); a face crosses
    # a threshold when its corners, OR-ed together, have both bits of that test
    ndotl = np.einsum("ij,ij->i", fields.normals, l)
    code = (ndotl >= -1e-5).view(np.uint8) | (ndotl <= 1e-5).view(np.uint8) << 1
    if suggestive is not None:
        cos_theta_c, t_d_F2 = suggestive
        x, y = np.einsum("ij,ij->i", fields.e1, l), np.einsum("ij,ij->i", fields.e2, l)
        kr_s = fields.k1 * x * x + fields.k2 * y * y
        eps = 1e-5 * largest(np.abs(kr_s), starts)
        code |= (kr_s >= -eps).view(np.uint8) << 2 | (kr_s <= eps).view(np.uint8) << 3
        # condition 3 of Eq. 9 needs 0 < <n,l> < cos θ_c somewhere on the face
        code |= (ndotl <= cos_theta_c + 1e-5).view(np.uint8) << 4
        # condition 2, D_wκ > t_d·sin θ at a crossing, interpolated from the corners: some corner exceeds
        # t_d·sin θ_c (θ > θ_c there). Two thirds of the faces the sign tests keep on a cortex fail it.
        dwkr = radial_derivative(fields, ndotl, x, y, head_on=1e-12)  # as fields.glsl computes it
        # the least t_d·sin θ over θ in [θ_c, 90°]
        bound = np.where(np.greater(t_d_F2, 0), t_d_F2 * np.sqrt(np.maximum(1.0 - np.square(cos_theta_c), 0.0)), t_d_F2)
        code |= (dwkr >= bound - 1e-4 * largest(np.abs(dwkr), starts)).view(np.uint8) << 5
    a, b, c = corners if corners is not None else [np.ascontiguousarray(faces[:, k]) for k in range(3)]
    faces_code = code[a] | code[b] | code[c]
    keep = (faces_code & 0b11) == 0b11
    if suggestive is not None:
        keep |= (faces_code & 0b111101) == 0b111101
    if neighbours is not None:
        q = p[a]
        normal = np.cross(p[b] - q, p[c] - q)
        facing = np.einsum("ij,ij->i", normal, l[a])
        margin = 1e-5 * np.sqrt(np.einsum("ij,ij->i", normal, normal))
        front, back = facing >= -margin, facing <= margin
        across = np.maximum(neighbours, 0)
        keep |= ((neighbours < 0) | (front[:, None] & back[across]) | (back[:, None] & front[across])).any(axis=1)
    return keep


def largest(values: np.ndarray, starts: np.ndarray | None) -> np.ndarray | float:
    """The largest of `values` (at least 1e-300); with `starts` (the first index of each part), per value the
    largest of its part's."""
    if starts is None:
        return max(float(values.max()) if len(values) else 0.0, 1e-300)
    if not len(values):
        return np.zeros(0)
    most = np.maximum(np.maximum.reduceat(values, starts), 1e-300)
    return np.repeat(most, np.diff(np.r_[starts, len(values)]))


class Parts(NamedTuple):
    """Several meshes as one for the per-view line selection (`line_faces` and `suggestive_fade` over them all at
    once, where one call per mesh costs an atlas of small structures its numpy overhead 26 times over): their
    fields, vertices and faces concatenated, the faces, corners and neighbours renumbered to the whole."""

    fields: _Fields
    vertices: np.ndarray
    faces: np.ndarray
    corners: list
    neighbours: np.ndarray
    vertex_starts: np.ndarray  # (k + 1,) where each mesh's vertices start, and their number
    face_starts: np.ndarray  # (k + 1,) the same for the faces

    def per_vertex(self, values) -> np.ndarray:
        """One value per mesh, repeated over its vertices."""
        return np.repeat(np.asarray(values, np.float64), np.diff(self.vertex_starts))


def concatenate(meshes) -> Parts:
    """`Parts` of meshes given as (fields, vertices, faces, neighbours) each (`face_neighbours`)."""
    vertex_starts = np.cumsum([0] + [len(v) for _, v, _, _ in meshes])
    face_starts = np.cumsum([0] + [len(f) for _, _, f, _ in meshes])
    faces = np.concatenate([np.asarray(f, np.int64) + o for (_, _, f, _), o in zip(meshes, vertex_starts)])
    neighbours = np.concatenate([np.where(n >= 0, n + o, -1) for (_, _, _, n), o in zip(meshes, face_starts)])
    fields = _Fields(*(np.concatenate([getattr(m[0], k) for m in meshes]) for k in _Fields._fields))
    vertices = np.concatenate([np.asarray(v, np.float64) for _, v, _, _ in meshes])
    corners = [np.ascontiguousarray(faces[:, k]) for k in range(3)]
    return Parts(fields, vertices, faces, corners, neighbours, vertex_starts, face_starts)


class Segments(NamedTuple):
    """Line segments on a mesh, one per face, as the line pass's geometry shader finds them (lines.glsl): the
    zero crossing of a per-vertex field interpolated along the two edges of the face's lone vertex.

    faces : (s,) the face of each segment
    edges : (s, 2, 2) the mesh edges (vertex pairs, lone vertex first) that its start and end lie on
    t : (s, 2) where along those edges
    start, end : (s, 3) the points, oriented so that the field is positive on the left seen from outside:
        a segment ends on the edge where the next one starts, so `chains` can join them
    """

    faces: np.ndarray
    edges: np.ndarray
    t: np.ndarray
    start: np.ndarray
    end: np.ndarray


def lone_vertex(values: np.ndarray) -> np.ndarray:
    """Per face of (m, 3) corner values, the corner whose sign differs from the other two (a zero counts with
    the pair), or −1; the first such corner, as lines.glsl's `lone`."""
    neg, pos = values < 0, values > 0
    lone = np.full(len(values), -1, np.int64)
    for i in (2, 1, 0):  # the first corner wins: written last
        j, k = (i + 1) % 3, (i + 2) % 3
        lone[(neg[:, i] & ~neg[:, j] & ~neg[:, k]) | (pos[:, i] & ~pos[:, j] & ~pos[:, k])] = i
    return lone


def zero_segments(field: np.ndarray, vertices, faces, keep: np.ndarray | None = None) -> Segments:
    """The segments of the zero set of a per-vertex `field` over the faces (docs/algorithms.md §4: t =
    g_i/(g_i − g_j) on the lone vertex's edges), where `keep` (a mask over the faces) allows."""
    p = np.asarray(getattr(vertices, "vertices", vertices), np.float64)
    faces = np.asarray(faces)
    values = field[faces]
    lone = lone_vertex(values)
    rows = np.nonzero((lone >= 0) if keep is None else (lone >= 0) & keep)[0]
    i = lone[rows]
    corner = np.stack([i, (i + 1) % 3, (i + 2) % 3], axis=1)
    v = np.take_along_axis(faces[rows], corner, axis=1)
    g = np.take_along_axis(values[rows], corner, axis=1)
    t = np.stack([g[:, 0] / (g[:, 0] - g[:, 1]), g[:, 0] / (g[:, 0] - g[:, 2])], axis=1)
    a = p[v[:, 0]] + t[:, :1] * (p[v[:, 1]] - p[v[:, 0]])
    b = p[v[:, 0]] + t[:, 1:] * (p[v[:, 2]] - p[v[:, 0]])
    edges = np.stack([v[:, [0, 1]], v[:, [0, 2]]], axis=1)
    # counter-clockwise (i, j, k) with i positive has i on the left of a → b; with i negative, of b → a
    flip = g[:, 0] < 0
    edges[flip] = edges[flip][:, ::-1]
    t[flip] = t[flip][:, ::-1]
    start, end = np.where(flip[:, None], b, a), np.where(flip[:, None], a, b)
    return Segments(rows, edges, t, start, end)


def suggestive_segments(ndotl, kr_s, dwkr, vertices, faces, cos_theta_c, t_d_F2, keep=None) -> Segments:
    """The suggestive-contour segments the line pass draws (lines.glsl): the zero crossings of κ_r·sin²θ
    (`kr_s`) in faces with a front-facing corner, where both ends pass conditions 2 (D_wκ > t_d·sin θ) and 3
    (0 < cos θ < cos θ_c) of Eq. 9, `ndotl` and `dwkr` interpolated there; per-vertex fields over `vertices`.
    cos θ_c and t_d / F² are numbers, or one per vertex (several meshes as one: a segment takes its face's)."""
    faces = np.asarray(faces)
    front = (ndotl[faces] > 0).any(axis=1)
    seg = zero_segments(kr_s, vertices, faces, keep=front if keep is None else front & keep)
    e0, e1 = seg.edges[..., 0], seg.edges[..., 1]
    c = ndotl[e0] + seg.t * (ndotl[e1] - ndotl[e0])
    dw = dwkr[e0] + seg.t * (dwkr[e1] - dwkr[e0])
    sin = np.sqrt(np.maximum(1.0 - c * c, 0.0))
    if np.ndim(cos_theta_c):  # per vertex: the values of each segment's face
        cos_theta_c, t_d_F2 = (np.asarray(v)[faces[seg.faces, 0], None] for v in (cos_theta_c, t_d_F2))
    ok = ((dw > t_d_F2 * sin) & (c > 0) & (c < cos_theta_c)).all(axis=1)
    return Segments(*(a[ok] for a in seg))


def pixels_per_unit(camera, full_height: int) -> float:
    """The pixels a model unit spans across the view ray in a frame `full_height` pixels high: in an
    orthographic view; in a perspective one at eye depth 1 (divide by the depth), as `screen_lengths` takes it."""
    per_unit = full_height / (2 * math.tan(math.radians(camera.fov) / 2))
    return per_unit / camera.distance if camera.orthographic else per_unit


def screen_lengths(start, end, eye, toward_eye, orthographic: bool, pixels_per_unit: float) -> np.ndarray:
    """(s,) the length in pixels of segments `start` → `end` on screen: their part across the view ray, times
    `pixels_per_unit` (of an orthographic view; of a perspective one at eye depth 1, divided by the depth)."""
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    d = end - start
    toward = np.asarray(toward_eye, np.float64)
    if orthographic:
        u = np.broadcast_to(toward, d.shape)
        scale = np.full(len(d), float(pixels_per_unit))
    else:
        r = np.asarray(eye, np.float64) - 0.5 * (start + end)
        u = r / np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-300)
        scale = pixels_per_unit / np.maximum(r @ toward, 1e-300)
    across = d - np.einsum("ij,ij->i", d, u)[:, None] * u
    return np.linalg.norm(across, axis=1) * scale


def chain_fade(segments: Segments, n_vertices: int, lengths, fade: tuple) -> np.ndarray:
    """(s,) per segment how much of it shows by the length of its chain (`chains`) on screen: 0 for a chain
    shorter than fade[0] pixels, rising smoothly to 1 at fade[1]; `lengths` the segments' own on screen. The
    fade's ends are numbers, or one per segment (several meshes as one: a chain takes its first segment's)."""
    n = len(segments.faces)
    if n == 0:
        return np.zeros(0)
    order, chain, _ = chains(segments, n_vertices)
    total = np.bincount(chain, np.asarray(lengths)[order])
    lo, hi = fade
    if np.ndim(lo):
        first = np.r_[0, np.flatnonzero(chain[1:] != chain[:-1]) + 1]
        lo, hi = np.asarray(lo)[order][first], np.asarray(hi)[order][first]
    span = np.asarray(hi - lo, np.float64)
    x = np.where(span > 0, np.clip((total - lo) / np.where(span > 0, span, 1.0), 0.0, 1.0), total >= lo)
    out = np.empty(n)
    out[order] = (x * x * (3 - 2 * x))[chain]
    return out


def suggestive_fade(
    fields: SurfaceFields,
    vertices,
    faces,
    eye,
    toward_eye,
    orthographic: bool,
    cos_theta_c,
    t_d_F2,
    pixels_per_unit: float,
    fade: tuple,
    keep: np.ndarray | None = None,
) -> np.ndarray:
    """(m,) float32 per face how much of its suggestive contour the line pass draws: 0 where it has none
    (`suggestive_segments`), else the fade of its chain by its length on screen (`chain_fade`, `screen_lengths`
    with `pixels_per_unit`). A marching-cubes mesh breaks its suggestive contours into many fragments a few
    pixels long, dust that Eq. 9's thresholds leave (issue 17, defect 6). Looks only at the faces in `keep`
    (`line_faces` keeps every face with a suggestive contour), on the vertices they use. Several meshes as one
    (`concatenate`): cos θ_c, t_d / F² and the fade's ends one per vertex."""
    p = np.asarray(getattr(vertices, "vertices", vertices), np.float64)
    faces = np.asarray(faces)
    out = np.zeros(len(faces), np.float32)
    rows = np.arange(len(faces)) if keep is None else np.nonzero(keep)[0]
    if not len(rows):
        return out
    used, local = np.unique(faces[rows], return_inverse=True)
    local = local.reshape(-1, 3)
    q = p[used]
    l = toward(q, eye, toward_eye, orthographic)
    n, e1, e2 = fields.normals[used], fields.e1[used], fields.e2[used]
    k1, k2 = fields.k1[used], fields.k2[used]
    ndotl = np.einsum("ij,ij->i", n, l)
    x, y = np.einsum("ij,ij->i", e1, l), np.einsum("ij,ij->i", e2, l)
    kr_s = k1 * x * x + k2 * y * y
    sub = _Curvature(k1, k2, fields.dcurv[used])
    dwkr = radial_derivative(sub, ndotl, x, y, head_on=1e-12)  # type: ignore[arg-type]  # as fields.glsl computes it
    if np.ndim(cos_theta_c):
        cos_theta_c, t_d_F2 = np.asarray(cos_theta_c)[used], np.asarray(t_d_F2)[used]
    seg = suggestive_segments(ndotl, kr_s, dwkr, q, local, cos_theta_c, t_d_F2)
    lengths = screen_lengths(seg.start, seg.end, eye, toward_eye, orthographic, pixels_per_unit)
    if np.ndim(fade[0]):  # per vertex: the values of each segment's face
        at = used[local[seg.faces, 0]]
        fade = (np.asarray(fade[0])[at], np.asarray(fade[1])[at])
    out[rows[seg.faces]] = chain_fade(seg, len(used), lengths, fade)
    return out


class _Curvature(NamedTuple):
    """The curvature fields `radial_derivative` reads, at some of the vertices."""

    k1: np.ndarray
    k2: np.ndarray
    dcurv: np.ndarray


class _Fields(NamedTuple):
    """The fields the line selection reads (`SurfaceFields`'), of several meshes concatenated."""

    normals: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    dcurv: np.ndarray


def chains(segments: Segments, n_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Join segments that meet on a mesh edge into chains, without a Python loop over segments (pointer
    jumping: each round doubles how far every segment sees along its chain).

    Returns (order, chain, closed): the segment indices in chain order, the chain of each of them (0, 1, …
    in `order`'s order), and per chain whether it closes on itself. A chain's points are the starts of its
    segments and the end of its last (the start again where it is closed).
    """
    n = len(segments.faces)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool)
    lo, hi = np.sort(segments.edges, axis=2).transpose(2, 0, 1)
    key = lo * np.int64(n_vertices) + hi  # (s, 2): the start and end edge of each segment
    by_start = np.argsort(key[:, 0], kind="stable")
    starts = key[by_start, 0]
    at = np.minimum(np.searchsorted(starts, key[:, 1]), n - 1)
    nxt = np.where(starts[at] == key[:, 1], by_start[at], -1)
    nxt[nxt == np.arange(n)] = -1
    # a segment is the next of one segment at most (a non-manifold edge or an exact zero can offer two)
    taken = np.zeros(n, bool)
    first = np.unique(nxt[nxt >= 0], return_index=True)[1]
    taken[np.nonzero(nxt >= 0)[0][first]] = True
    nxt[~taken] = -1
    rounds = max(int(np.ceil(np.log2(n + 1))) + 1, 1)

    def jump(ptr, value, combine):
        ptr, value = ptr.copy(), value.copy()
        for _ in range(rounds):
            ok = np.nonzero(ptr >= 0)[0]
            if not len(ok):
                break
            value[ok] = combine(value[ok], value[ptr[ok]])
            ptr[ok] = ptr[ptr[ok]]
        return ptr, value

    # segments still pointing somewhere after all rounds lie on cycles; each is cut before its least member
    ptr, least = jump(nxt, np.arange(n), np.minimum)
    cyclic = ptr >= 0
    cut = cyclic & (nxt == least)
    nxt[cut] = -1
    # the tail of each chain and the number of steps to it
    tail0 = np.where(nxt >= 0, nxt, np.arange(n))
    _, steps = jump(nxt, (nxt >= 0).astype(np.int64), np.add)
    _, tail = jump(nxt, tail0, lambda a, b: b)
    order = np.lexsort((-steps, tail))
    ends = tail[order]
    chain = np.concatenate([[0], np.cumsum(ends[1:] != ends[:-1])])
    closed = np.zeros(chain[-1] + 1, bool)
    closed[chain[cyclic[order]]] = True
    return order, chain, closed
