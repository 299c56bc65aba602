"""sline_widget.geometry against analytic truth (docs/algorithms.md §1–3, §8), on broken meshes and the shared data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from sline_widget import geometry as geo
from sline_widget.geometry import SurfaceFields, view_fields
from sline_widget.geometry import fields as fields_module
from sline_widget.geometry.curvature import FIT_TURN, Topology, fitted_normals, normals_and_areas
from sline_widget.geometry.smoothing import Diffusion
from sline_widget.mesh import Mesh

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
R, A = 1.0, 0.4  # the §8 torus


# -- analytic meshes ----------------------------------------------------------------------------------------
def grid_faces(nu: int, nv: int, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Two triangles per cell of an nu × nv vertex grid (vertex i·nv + j), CCW for the parametrisations below."""
    iu = np.arange(nu if wrap_u else nu - 1)
    iv = np.arange(nv if wrap_v else nv - 1)
    i, j = np.meshgrid(iu, iv, indexing="ij")
    i1, j1 = (i + 1) % nu, (j + 1) % nv
    a, b, c, d = i * nv + j, i1 * nv + j, i1 * nv + j1, i * nv + j1
    return np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


def torus_point(u, phi):
    return np.stack([(R + A * np.cos(phi)) * np.cos(u), (R + A * np.cos(phi)) * np.sin(u), A * np.sin(phi)], -1)


def torus_mesh(nu: int, nphi: int):
    u, phi = np.meshgrid(np.arange(nu) * 2 * np.pi / nu, np.arange(nphi) * 2 * np.pi / nphi, indexing="ij")
    return torus_point(u, phi).reshape(-1, 3), grid_faces(nu, nphi, True, True), u.ravel(), phi.ravel()


def torus_fields(u, phi) -> SurfaceFields:
    """The exact fields of the §8 torus with e1 = e_φ (k1 = 1/a) and e2 = n × e_φ (= −e_u)."""
    u, phi = np.atleast_1d(u).astype(float), np.atleast_1d(phi).astype(float)
    n = np.stack([np.cos(phi) * np.cos(u), np.cos(phi) * np.sin(u), np.sin(phi)], -1)
    e_phi = np.stack([-np.sin(phi) * np.cos(u), -np.sin(phi) * np.sin(u), np.cos(phi)], -1)
    zero = np.zeros_like(u)
    c122 = -R * np.sin(phi) / (A * (R + A * np.cos(phi)) ** 2)
    return SurfaceFields(
        normals=n,
        k1=np.full_like(u, 1 / A),
        k2=np.cos(phi) / (R + A * np.cos(phi)),
        e1=e_phi,
        e2=np.cross(n, e_phi),
        dcurv=np.stack([zero, zero, c122, zero], -1),
        point_areas=np.ones_like(u),
        feature_size=R + A,
    )


def cylinder_mesh(nu=64, nz=20, r=0.5, height=2.0):
    u, z = np.meshgrid(np.arange(nu) * 2 * np.pi / nu, np.linspace(0, height, nz), indexing="ij")
    return np.stack([r * np.cos(u), r * np.sin(u), z], -1).reshape(-1, 3), grid_faces(nu, nz, True, False)


def saddle_mesh(n=41):
    x, y = np.meshgrid(np.linspace(-0.5, 0.5, n), np.linspace(-0.5, 0.5, n), indexing="ij")
    return np.stack([x, y, 0.5 * (x**2 - 0.5 * y**2)], -1).reshape(-1, 3), grid_faces(n, n, False, False)


def marching_cubes_torus(h: float):
    """Flying edges on the torus's exact signed distance: marching-cubes noise with a known answer."""
    pv = pytest.importorskip("pyvista")
    k = int(np.ceil(3.2 / h)) + 1
    grid = pv.ImageData(dimensions=(k, k, k), spacing=(3.2 / (k - 1),) * 3, origin=(-1.6,) * 3)
    p = grid.points
    grid["d"] = np.sqrt((np.hypot(p[:, 0], p[:, 1]) - R) ** 2 + p[:, 2] ** 2) - A
    s = grid.contour([0.0], scalars="d", method="flying_edges").triangulate()
    return Mesh.from_arrays(np.asarray(s.points), s.faces.reshape(-1, 4)[:, 1:])


ELLIPSOID = np.array([1.0, 0.7, 0.45])  # issue 17, defect 8; benchmarks/curvature.py


def ellipsoid_mesh(level: int):
    """trimesh's icosphere (twelve valence-5 vertices) scaled onto the ellipsoid: on the surface, unevenly stretched."""
    s = trimesh.creation.icosphere(subdivisions=level)
    u = np.asarray(s.vertices)
    return u / np.linalg.norm(u, axis=1)[:, None] * ELLIPSOID, np.asarray(s.faces)


def ellipsoid_truth(p):
    """k1 ≥ k2, e1 and n of the ellipsoid at the closest points to p, from its fundamental forms there: I = identity
    in an orthonormal tangent basis, II(X, Y) = Xᵀ∇²F Y/|∇F| for F = Σ x_i²/a_i²."""
    a2 = ELLIPSOID**2
    t = np.zeros(len(p))
    for _ in range(50):  # the closest point q = a²p/(a² + t): Newton for Σ (a p/(a² + t))² = 1
        d = a2 + t[:, None]
        t -= (np.sum(a2 * p * p / d**2, axis=1) - 1) / (-2 * np.sum(a2 * p * p / d**3, axis=1))
    q = a2 * p / (a2 + t[:, None])
    g = np.linalg.norm(q / a2, axis=1)
    n = q / a2 / g[:, None]
    t1 = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(n, t1)
    L, M, N = (np.sum(x * y / a2, axis=1) / g for x, y in ((t1, t1), (t1, t2), (t2, t2)))
    mean, rad = 0.5 * (L + N), np.hypot(0.5 * (L - N), M)
    phi = 0.5 * np.arctan2(2 * M, L - N)
    return q, mean + rad, mean - rad, np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2, n


def ellipsoid_errors(k1, k2, e1, level):
    """Largest |Δk|/max k1 over k1 and k2, and the largest angle of e1 (degrees) where k1 − k2 > 5% of max k1."""
    v, _ = ellipsoid_mesh(level)
    _, t1, t2, te1, _ = ellipsoid_truth(v)
    top = t1.max()
    dk = max(np.abs(k1 - t1).max(), np.abs(k2 - t2).max()) / top
    cos = np.abs(np.sum(e1 * te1, axis=1)) / np.linalg.norm(e1, axis=1)
    return dk, np.degrees(np.arccos(np.clip(cos, 0, 1)))[t1 - t2 > 0.05 * top].max()


def assert_valid(f: SurfaceFields, n: int):
    for name in ("normals", "k1", "k2", "e1", "e2", "dcurv", "point_areas"):
        a = getattr(f, name)
        assert a.dtype == np.float64 and len(a) == n, name
        assert np.isfinite(a).all(), f"{name} has {int((~np.isfinite(a)).sum())} non-finite values"
    assert np.isfinite(f.feature_size) and f.feature_size > 0
    for v in (f.normals, f.e1, f.e2):
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cross(f.normals, f.e1), f.e2, atol=1e-9)
    assert np.all(np.abs(np.einsum("ij,ij->i", f.normals, f.e1)) < 1e-9)
    assert np.all(np.abs(f.k1) >= np.abs(f.k2))
    assert np.all(f.point_areas >= 0)


# -- §8 analytic cases ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("level", [2, 3, 4])
def test_icosphere_is_exact(level):
    s = trimesh.creation.icosphere(subdivisions=level, radius=2.0)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    fl = SurfaceFields.compute(v, f, smoothing=0)
    assert_valid(fl, len(v))
    np.testing.assert_allclose(fl.k1, 0.5, atol=1e-10)
    np.testing.assert_allclose(fl.k2, 0.5, atol=1e-10)
    assert np.abs(fl.dcurv).max() < 1e-9
    np.testing.assert_allclose(fl.normals, v / 2.0, atol=1e-12)  # Max normals are exact on a sphere
    np.testing.assert_allclose(fl.point_areas.sum(), s.area, rtol=1e-12)
    assert fl.feature_size == pytest.approx(2.0, rel=1e-9)


def test_reversed_winding_is_negative_until_cleaned():
    s = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)[:, ::-1]
    raw = SurfaceFields.compute(v, f, smoothing=0)
    np.testing.assert_allclose(raw.k1, -0.5, atol=1e-10)
    np.testing.assert_allclose(raw.k2, -0.5, atol=1e-10)
    cleaned = SurfaceFields.compute(Mesh.from_arrays(v, f), smoothing=0)
    np.testing.assert_allclose(cleaned.k1, 0.5, atol=1e-10)
    np.testing.assert_allclose(cleaned.k2, 0.5, atol=1e-10)


def test_cylinder_is_exact_including_boundary_rows():
    v, f = cylinder_mesh()
    fl = SurfaceFields.compute(v, f, smoothing=0)
    assert_valid(fl, len(v))
    np.testing.assert_allclose(fl.k1, 2.0, atol=1e-10)
    np.testing.assert_allclose(fl.k2, 0.0, atol=1e-10)
    assert np.abs(fl.e1[:, 2]).max() < 1e-10  # k1 runs around the circumference
    assert np.abs(fl.dcurv).max() < 1e-9


@pytest.mark.parametrize(
    "nu, nphi, dk1, dk2, dc122, dcother",
    [
        (120, 48, 1.7e-3, 6.7e-3, 0.028, 0.011),
        (240, 96, 4e-4, 1.7e-3, 7e-3, 0.003),
    ],
)
def test_torus_errors_within_the_table(nu, nphi, dk1, dk2, dc122, dcother):
    v, f, u, phi = torus_mesh(nu, nphi)
    fl = SurfaceFields.compute(v, f, smoothing=0)
    assert_valid(fl, len(v))
    exact = torus_fields(u, phi)
    sign = np.sign(np.einsum("ij,ij->i", fl.e1, exact.e1))  # e1 = ±e_φ: C flips with it
    tol = 1.5  # the table's O(h²) errors, with room for rounding of its two digits
    assert np.abs(fl.k1 - exact.k1).max() < tol * dk1
    assert np.abs(fl.k2 - exact.k2).max() < tol * dk2
    assert np.abs(sign * fl.dcurv[:, 2] - exact.dcurv[:, 2]).max() < tol * dc122
    assert np.abs(fl.dcurv[:, [0, 1, 3]]).max() < tol * dcother
    assert np.all(np.abs(np.einsum("ij,ij->i", fl.e1, exact.e1)) > 0.999)


def test_saddle():
    v, f = saddle_mesh()
    fl = SurfaceFields.compute(v, f, smoothing=0)
    centre = 20 * 41 + 20
    assert fl.k1[centre] == pytest.approx(-0.99940, abs=1e-3)
    assert fl.k2[centre] == pytest.approx(0.49990, abs=1e-3)
    assert abs(fl.e1[centre, 0]) > 0.9999  # k1 = −1 along x
    i = (20 + 8) * 41 + (20 + 5)
    np.testing.assert_allclose(v[i, :2], [0.2, 0.125])
    # closed form K = −αβ/W⁴, H = −[(1 + β²y²)α − (1 + α²x²)β]/(2W³) with α = 1, β = 0.5
    al, be, x, y = 1.0, 0.5, 0.2, 0.125
    W = np.sqrt(1 + al**2 * x**2 + be**2 * y**2)
    K, H = -al * be / W**4, -((1 + be**2 * y**2) * al - (1 + al**2 * x**2) * be) / (2 * W**3)
    assert pytest.approx((-0.45882, -0.22685), abs=1e-5) == (K, H)
    assert fl.gaussian_curvature[i] == pytest.approx(K, abs=1e-3)
    assert fl.mean_curvature[i] == pytest.approx(H, abs=1e-3)


def test_ellipsoid_truth_matches_the_closed_forms():
    v, _ = ellipsoid_mesh(3)
    q, k1, k2, _, _ = ellipsoid_truth(v)
    np.testing.assert_allclose(q, v, atol=1e-14)  # the vertices lie on the surface
    (a, b, c), (x, y, z) = ELLIPSOID, q.T
    s = x * x / a**4 + y * y / b**4 + z * z / c**4
    np.testing.assert_allclose(k1 * k2, 1 / (a * a * b * b * c * c * s * s), rtol=1e-12)
    np.testing.assert_allclose(k1 + k2, (a * a + b * b + c * c - x * x - y * y - z * z) / (a * b * c) ** 2 / s**1.5)


def test_largest_error_converges_at_irregular_vertices():
    # issue 17, defect 8: with Max's normals the largest error stayed at 5.5e-2 → 5.0e-2 from 5k to 82k faces (its
    # O(h) error where a ring is not centrally symmetric is an O(1) error of normal differences over h); with the
    # fitted normals 1.25e-2 → 1.2e-3, e1 within 0.58° → 0.17° (benchmarks/curvature.py)
    errors = {}
    for level in (4, 6):
        v, f = ellipsoid_mesh(level)
        fl = SurfaceFields.compute(v, f, smoothing=0)
        errors[level] = ellipsoid_errors(fl.k1, fl.k2, fl.e1, level)
        n_err = np.degrees(np.arccos(np.clip(np.sum(fl.normals * ellipsoid_truth(v)[4], axis=1), -1, 1)))
        assert n_err.max() < {4: 0.05, 6: 2e-3}[level]  # 0.019°, 4.6e-4° (O(h³)); Max's: 0.54°, 0.13° (O(h))
    assert errors[4][0] < 2e-2 and errors[6][0] < 2.5e-3
    assert errors[4][0] / errors[6][0] > 5
    assert errors[4][1] < 1.0 and errors[6][1] < 0.35


def test_ellipsoid_errors_below_libigl():
    igl = pytest.importorskip("igl")  # a benchmark-only dependency (the `bench` extra)
    for level in (4, 6):
        v, f = ellipsoid_mesh(level)
        fl = SurfaceFields.compute(v, f, smoothing=0)
        pd1, pd2, pv1, pv2, _ = igl.principal_curvature(v, f.astype(np.int64))
        swap = np.abs(pv2) > np.abs(pv1)  # libigl orders max/min, same sign as ours on an outward sphere
        theirs = ellipsoid_errors(
            np.where(swap, pv2, pv1), np.where(swap, pv1, pv2), np.where(swap[:, None], pd2, pd1), level
        )
        ours = ellipsoid_errors(fl.k1, fl.k2, fl.e1, level)
        # 1.25e-2 against 3.95e-2 at 5k faces, 1.2e-3 against 6.8e-3 at 82k; e1 0.58° / 0.17° against 1.6° / 1.3°
        assert ours[0] < 0.5 * theirs[0]
        assert ours[1] < 0.5 * theirs[1]


def marching_cubes(sdf, k: int, half: float = 1.2) -> Mesh:
    pv = pytest.importorskip("pyvista")
    grid = pv.ImageData(dimensions=(k, k, k), spacing=(2 * half / (k - 1),) * 3, origin=(-half,) * 3)
    grid["d"] = sdf(np.asarray(grid.points))
    s = grid.contour([0.0], scalars="d", method="flying_edges").triangulate()
    return Mesh.from_arrays(np.asarray(s.points), s.faces.reshape(-1, 4)[:, 1:])


def test_fitted_normals_are_exact_on_planes():
    # a cube by marching cubes: flat faces with uneven triangles, 90° creases and corners
    k = 33
    mesh = marching_cubes(lambda p: np.abs(p).max(axis=1) - 0.813, k)  # 0.013 off the grid planes
    topo = Topology(mesh.vertices, mesh.faces)
    fitted, fit = fitted_normals(topo, normals_and_areas(topo)["normals"])
    assert fit.all()
    p = mesh.vertices
    flat = np.sort(np.abs(p), axis=1)[:, 1] < 0.8 - 3 * 2.4 / (k - 1)  # two rings and more from every edge
    axis = np.argmax(np.abs(p), axis=1)
    exact = np.zeros_like(p)
    exact[np.arange(len(p)), axis] = np.sign(p[np.arange(len(p)), axis])
    np.testing.assert_allclose(fitted.T[flat], exact[flat], atol=1e-9)


def test_fitted_normals_fade_out_at_a_sharp_rim(monkeypatch):
    # a lens (two spheres' intersection) has a 52° rim; a two-ring across it is no graph over any plane, and the
    # fit would turn Max's normals by up to 77° there (the HuBMAP liver capsule's rims: up to 90°)
    mesh = marching_cubes(lambda p: np.maximum(*(np.linalg.norm(p + [0, 0, s], axis=1) - 1 for s in (0.9, -0.9))), 41)
    topo = Topology(mesh.vertices, mesh.faces)
    max_normals = normals_and_areas(topo)["normals"]

    def turn():
        fitted = fitted_normals(topo, max_normals)[0]
        return np.degrees(np.arccos(np.clip(np.sum(fitted * max_normals, axis=0), -1, 1)))

    faded = turn()
    assert faded.max() < FIT_TURN[0] + 0.1  # the fade from FIT_TURN[0] to FIT_TURN[1] peaks just past the first
    monkeypatch.setattr("sline_widget.geometry.curvature.FIT_TURN", (89.0, 89.9))
    raw = turn()
    assert raw.max() > 60 and (raw > FIT_TURN[1]).sum() >= 10
    small, large = raw < FIT_TURN[0], raw > FIT_TURN[1]
    np.testing.assert_allclose(faded[small], raw[small], atol=1e-6)  # smaller turns are kept as they are
    assert faded[large].max() < 1e-6  # larger ones give Max's normal back


def test_voronoi_corner_areas():
    tri = [[0, 0, 0], [3, 0, 0], [0.8, 0.6, 0]]  # obtuse (127.87°) at corner 2: the clipped cell
    np.testing.assert_allclose(geo.corner_areas(tri, [[0, 1, 2]])[0], [0.09375, 0.177273, 0.628977], atol=1e-6)
    eq = [[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]]
    np.testing.assert_allclose(geo.corner_areas(eq, [[0, 1, 2]])[0], np.sqrt(3) / 12, rtol=1e-12)
    right = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]  # right angle at corner 0: the acute formula's limit
    np.testing.assert_allclose(geo.corner_areas(right, [[0, 1, 2]])[0], [0.25, 0.125, 0.125], rtol=1e-12)
    rng = np.random.default_rng(1)
    p = rng.normal(size=(200, 3))
    f = rng.integers(0, 200, size=(300, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    ca = geo.corner_areas(p, f)
    area = 0.5 * np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)
    assert np.all(ca >= 0)
    np.testing.assert_allclose(ca.sum(1), area, rtol=1e-10)


def test_enclosing_sphere_holds_every_point():
    rng = np.random.default_rng(5)
    for shape in ([1, 2, 0.5], [3, 3, 3], [1, 0.01, 0.01]):
        p = rng.normal(size=(20000, 3)) * shape + rng.normal(size=3) * 10
        centre, radius = geo.enclosing_sphere(p)
        assert np.linalg.norm(p - centre, axis=1).max() <= radius * (1 + 1e-9)
        sample = p[rng.choice(len(p), 500)]
        diameter = np.linalg.norm(sample[:, None] - sample[None], axis=2).max()
        assert radius >= 0.5 * diameter
        assert radius <= 1.05 * 0.5 * np.linalg.norm(np.ptp(p, axis=0))  # about the box sphere at worst
        _c2, r2 = geo.enclosing_sphere(p[rng.permutation(len(p))])
        assert r2 == pytest.approx(radius, rel=1e-12)
    v, f, _, _ = torus_mesh(120, 48)
    assert geo.feature_size(v, f) == pytest.approx(R + A, rel=1e-12)


# -- view-dependent fields (§2–3) -----------------------------------------------------------------------------
def kappa_r_along(u, phi, to_camera):
    """κ_r = II(ŵ, ŵ) of the analytic torus at (u, φ), with l from `to_camera(p)`."""
    f = torus_fields(u, phi)
    p = torus_point(u, phi)
    l = to_camera(p)
    l = l / np.linalg.norm(l, axis=-1, keepdims=True)
    w = l - np.einsum("ij,ij->i", l, f.normals)[:, None] * f.normals
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return f.k1 * np.einsum("ij,ij->i", w, f.e1) ** 2 + f.k2 * np.einsum("ij,ij->i", w, f.e2) ** 2


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_dwkr_matches_finite_differences_on_the_analytic_torus(projection):
    rng = np.random.default_rng(7)
    u, phi = rng.uniform(0, 2 * np.pi, 400), rng.uniform(0, 2 * np.pi, 400)
    camera = np.array([3.0, 1.0, 2.0])
    l_ortho = np.array([2.0, 0.0, 1.0]) / np.sqrt(5)
    to_camera = (lambda p: camera - p) if projection == "perspective" else (lambda p: np.broadcast_to(l_ortho, p.shape))
    f = torus_fields(u, phi)
    p = torus_point(u, phi)
    kw = dict(camera_position=camera) if projection == "perspective" else dict(view_direction=l_ortho)
    vf = view_fields(f, p, **kw)
    l = to_camera(p)
    l = l / np.linalg.norm(l, axis=1, keepdims=True)
    w = l - np.einsum("ij,ij->i", l, f.normals)[:, None] * f.normals
    keep = np.linalg.norm(w, axis=1) > 0.05  # away from head-on, where ŵ turns fast
    # w = α ∂p/∂u + β ∂p/∂φ, with |∂p/∂u| = R + a cos φ along e_u = −e2 and |∂p/∂φ| = a along e_φ = e1
    alpha = -np.einsum("ij,ij->i", w, f.e2) / (R + A * np.cos(phi))
    beta = np.einsum("ij,ij->i", w, f.e1) / A
    h = 1e-5
    fd = (
        kappa_r_along(u + h * alpha, phi + h * beta, to_camera)
        - kappa_r_along(u - h * alpha, phi - h * beta, to_camera)
    ) / (2 * h)
    np.testing.assert_allclose(vf.dwkr[keep], fd[keep], rtol=1e-6, atol=1e-7)
    # the other fields against their definitions
    np.testing.assert_allclose(vf.ndotl, np.einsum("ij,ij->i", f.normals, l), atol=1e-14)
    np.testing.assert_allclose(vf.kr_s, kappa_r_along(u, phi, to_camera) * np.einsum("ij,ij->i", w, w), atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", vf.k, w), vf.kr_s, atol=1e-12)  # <k, w> = κ_w sin²θ
    np.testing.assert_allclose(np.einsum("ij,ij->i", vf.k, f.normals), 0.0, atol=1e-12)
    np.testing.assert_allclose(vf.dwkr_unit[keep], vf.dwkr[keep] / np.linalg.norm(w[keep], axis=1), rtol=1e-12)


# (u, φ), cos θ, D_ŵκ of the §8 oblique orthographic view l = (2, 0, 1)/√5; the last one is not drawn
OBLIQUE = [
    ((1.30, 2.093863), 0.26790, 2.76158),
    ((1.40, 1.707275), 0.42237, 1.49790),
    ((1.50, 1.586147), 0.44619, 0.55275),
    ((1.841593, 1.683795), 0.47134, -1.97295),
]


def test_oblique_view_table_from_analytic_inputs():
    u = np.array([q[0][0] for q in OBLIQUE])
    phi = np.array([q[0][1] for q in OBLIQUE])
    f = torus_fields(u, phi)
    p = torus_point(u, phi)
    vf = view_fields(f, p, view_direction=[2.0, 0.0, 1.0])
    np.testing.assert_allclose(p[0], [0.21405, 0.77102, 0.34652], atol=1e-5)
    assert f.gaussian_curvature[0] == pytest.approx(-1.5607, abs=1e-4)
    np.testing.assert_allclose(vf.ndotl, [q[1] for q in OBLIQUE], atol=1e-5)
    np.testing.assert_allclose(vf.dwkr_unit, [q[2] for q in OBLIQUE], atol=1e-5)
    assert np.all(np.abs(vf.kr_s) < 1e-5)  # the points lie on κ_r = 0
    # there τ² = −K, so D_ŵκ = C(ŵ,ŵ,ŵ) + 2K cot θ (DeCarlo et al. 2004)
    l = np.array([2.0, 0.0, 1.0]) / np.sqrt(5)
    x, y = f.e1 @ l, f.e2 @ l
    s = np.hypot(x, y)
    x, y = x / s, y / s
    a, b, c, d = f.dcurv.T
    cubic = a * x**3 + 3 * b * x * x * y + 3 * c * x * y * y + d * y**3
    np.testing.assert_allclose(vf.dwkr_unit, cubic + 2 * f.gaussian_curvature * vf.ndotl / s, atol=1e-4)


def test_oblique_view_table_from_a_fine_mesh():
    nu, nphi = 480, 192
    v, f, _, _ = torus_mesh(nu, nphi)
    fl = SurfaceFields.compute(v, f, smoothing=0)
    vf = view_fields(fl, v, view_direction=[2.0, 0.0, 1.0])
    grid = vf.dwkr_unit.reshape(nu, nphi)
    for (u, phi), _cos, d in OBLIQUE:
        # bilinear in the (u, φ) parameter grid; D_ŵκ is even in the sign of e1, so it interpolates
        x, y = u / (2 * np.pi) * nu, phi / (2 * np.pi) * nphi
        i, j = int(x), int(y)
        s, t = x - i, y - j
        val = (
            (1 - s) * (1 - t) * grid[i, j]
            + s * (1 - t) * grid[i + 1, j]
            + (1 - s) * t * grid[i, j + 1]
            + s * t * grid[i + 1, j + 1]
        )
        assert val == pytest.approx(d, abs=5e-3), (u, phi)  # 2e-3 observed
        assert (val > 0) == (d > 0)


def test_view_fields_on_a_sphere():
    s = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    v = np.asarray(s.vertices)
    fl = SurfaceFields.compute(v, s.faces, smoothing=0)
    camera = np.array([0.0, 0.0, 10.0])
    vf = view_fields(fl, v, camera_position=camera)
    l = (camera - v) / np.linalg.norm(camera - v, axis=1, keepdims=True)
    w = l - np.einsum("ij,ij->i", l, fl.normals)[:, None] * fl.normals
    np.testing.assert_allclose(vf.k, w / 2.0, atol=1e-10)  # k = w/r
    np.testing.assert_allclose(vf.kr_s, np.einsum("ij,ij->i", w, w) / 2.0, atol=1e-10)
    np.testing.assert_allclose(vf.dwkr, 0.0, atol=1e-9)  # κ_r = 1/r for every w: no SC
    assert np.isfinite(vf.dwkr_unit).all()
    with pytest.raises(ValueError, match="exactly one"):
        view_fields(fl, v)
    with pytest.raises(ValueError, match="shape"):
        view_fields(fl, v[:10], view_direction=[0, 0, 1])
    head_on = view_fields(fl, v, view_direction=[0, 0, 1])  # w = 0 at the poles
    assert all(np.isfinite(a).all() for a in head_on)


# -- invariance and robustness --------------------------------------------------------------------------------
def bumpy_sphere():
    s = trimesh.creation.icosphere(subdivisions=4)
    v = np.asarray(s.vertices)
    v = v * (1 + 0.15 * np.sin(3 * v[:, [0]]) * np.cos(2 * v[:, [1]]))
    return v, np.asarray(s.faces)


@pytest.mark.parametrize("smoothing", [0.0, geo.RENDER_SMOOTHING])
def test_vertex_and_face_permutation_invariance(smoothing):
    v, f = bumpy_sphere()
    a = SurfaceFields.compute(v, f, smoothing=smoothing)
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(v))  # new vertex i is old vertex perm[i]
    inv = np.argsort(perm)
    f2 = inv[f][rng.permutation(len(f))]
    f2 = np.roll(f2, 1, axis=1)  # and rotate each face's corners
    b = SurfaceFields.compute(v[perm], f2, smoothing=smoothing)
    for name in ("normals", "k1", "k2", "point_areas"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name)[perm], atol=1e-9, err_msg=name)
    assert b.feature_size == pytest.approx(a.feature_size, rel=1e-12)
    distinct = np.abs(a.k1 - a.k2)[perm] > 1e-3 * np.abs(a.k1).max()  # e1 is defined
    sign = np.sign(np.einsum("ij,ij->i", b.e1, a.e1[perm]))
    assert np.all(np.abs(np.einsum("ij,ij->i", b.e1, a.e1[perm]))[distinct] > 1 - 1e-6)
    np.testing.assert_allclose((sign[:, None] * b.dcurv)[distinct], a.dcurv[perm][distinct], atol=1e-7)


@pytest.mark.parametrize("scale", [1e-3, 1e3, 1e-150, 1e150])
def test_units_only_rescale(scale):
    v, f = bumpy_sphere()
    a = SurfaceFields.compute(v, f)
    with np.errstate(divide="raise", over="raise", invalid="raise"):
        b = SurfaceFields.compute(v * scale, f)
    sign = np.sign(np.einsum("ij,ij->i", b.e1, a.e1))[:, None]  # e1's sign is arbitrary; C follows it
    for name, power, flip in (
        ("normals", 0, 1),
        ("e1", 0, sign),
        ("e2", 0, sign),
        ("k1", -1, 1),
        ("k2", -1, 1),
        ("dcurv", -2, sign),
        ("point_areas", 2, 1),
    ):
        want = getattr(a, name) * scale**power
        got = getattr(b, name) * (flip if np.ndim(flip) == 0 or getattr(b, name).ndim == 2 else flip[:, 0])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max(), err_msg=name)
    assert b.feature_size == pytest.approx(a.feature_size * scale, rel=1e-12)


def broken_mesh():
    """A patch with a boundary, a fin on a non-manifold edge, degenerate, sliver and duplicate faces, a tiny
    far-away component and an unused vertex."""
    x, y = np.meshgrid(np.linspace(0, 1, 8), np.linspace(0, 1, 8), indexing="ij")
    patch = np.stack([x, y, 0.2 * np.sin(3 * x) * y], -1).reshape(-1, 3)
    faces = [grid_faces(8, 8, False, False)]
    v = [patch]
    n = len(patch)
    fin = np.array([[0.0, 0.0, 0.5], [0.5, 0.5, 0.0], [2.0, 2.0, 2.0], [2.0, 2.0 + 1e-9, 2.0]])
    v.append(fin)
    faces.append(np.array([[0, 8, n], [0, 8, n + 1]]))  # two extra faces on grid edge (0, 8): non-manifold
    faces.append(np.array([[1, 1, 2], [n + 2, n + 3, n + 2]]))  # repeated index
    faces.append(np.array([[3, 4, 5]]))  # collinear (grid row y = 0 is straight): zero area
    faces.append(np.array([[n + 2, n + 3, 10]]))  # sliver with a 1e-9 edge
    faces.append(np.array([[9, 17, 18], [9, 17, 18]]))  # duplicates
    tiny = np.array([[5, 5, 5], [5 + 1e-7, 5, 5], [5, 5 + 1e-7, 5]])
    v.append(tiny)
    faces.append(np.array([[n + 4, n + 5, n + 6]]))
    v.append(np.array([[7.0, -3.0, 1.0]]))  # unused
    return np.concatenate(v), np.concatenate(faces)


@pytest.mark.parametrize("smoothing", [0.0, geo.RENDER_SMOOTHING])
def test_broken_mesh_gives_finite_fields(smoothing):
    v, f = broken_mesh()
    with np.errstate(divide="raise", over="raise", invalid="raise"):  # no silent 0/0 or overflow either
        fl = SurfaceFields.compute(v, f, smoothing=smoothing)
    assert_valid(fl, len(v))
    lonely = len(v) - 1
    assert fl.k1[lonely] == 0 and fl.k2[lonely] == 0 and not fl.dcurv[lonely].any()
    assert fl.point_areas[lonely] == 0
    cleaned = Mesh.from_arrays(v, f)
    assert_valid(SurfaceFields.compute(cleaned, smoothing=smoothing), len(cleaned.vertices))


def test_input_validation():
    with pytest.raises(ValueError, match="shape"):
        SurfaceFields.compute(np.zeros((4, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="span"):
        SurfaceFields.compute(np.zeros((3, 3)), [[0, 1, 3]])
    with pytest.raises(ValueError, match="smoothing"):
        SurfaceFields.compute(np.eye(3), [[0, 1, 2]], smoothing=-1)
    with pytest.raises(TypeError):
        SurfaceFields.compute(np.eye(3))


# -- smoothing ------------------------------------------------------------------------------------------------
def test_smoothing_tames_marching_cubes_noise():
    mesh = marching_cubes_torus(0.05)
    v = mesh.vertices
    rho = np.hypot(v[:, 0], v[:, 1])
    u, phi = np.arctan2(v[:, 1], v[:, 0]), np.arctan2(v[:, 2], rho - R)
    exact = torus_fields(u, phi)

    def rms_errors(fl):
        sign = np.sign(np.einsum("ij,ij->i", fl.e1, exact.e1))
        return (
            np.sqrt(np.mean((fl.k1 - exact.k1) ** 2)),
            np.sqrt(np.mean((fl.k2 - exact.k2) ** 2)),
            np.sqrt(np.mean((sign[:, None] * fl.dcurv - exact.dcurv) ** 2)),
        )

    raw = rms_errors(SurfaceFields.compute(mesh, smoothing=0))
    smooth = rms_errors(SurfaceFields.compute(mesh, smoothing=geo.RENDER_SMOOTHING))
    assert smooth[0] < raw[0] / 4 and smooth[1] < raw[1] / 4
    assert smooth[2] < raw[2] / 10


def test_smoothing_is_exact_on_linear_normals_and_constant_tensors():
    # the tilted 1-ring weights make each step a local linear fit, and the frame transport is exact: a
    # sphere (n linear in p) and a cylinder (constant tensor) keep their curvature, rims included
    v, f = cylinder_mesh(nz=30)
    fl = SurfaceFields.compute(v, f, smoothing=geo.RENDER_SMOOTHING)
    assert_valid(fl, len(v))
    np.testing.assert_allclose(fl.k1, 2.0, atol=1e-9)
    np.testing.assert_allclose(fl.k2, 0.0, atol=1e-9)
    assert np.abs(fl.dcurv).max() < 1e-9
    s = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    for sigma in (geo.RENDER_SMOOTHING, 2.5):
        sph = SurfaceFields.compute(s.vertices, s.faces, smoothing=sigma)
        np.testing.assert_allclose(sph.normals, s.vertices / 2.0, atol=1e-12)
        np.testing.assert_allclose(sph.k1, 0.5, atol=1e-10)
        np.testing.assert_allclose(sph.k2, 0.5, atol=1e-10)


def test_one_diffusion_step_is_a_local_linear_fit():
    # on a flat irregular patch the tilted weights reproduce linear functions, rims included, except at the
    # few corner vertices where the tilt is capped to keep a quarter of the weight
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 1, (400, 2))
    tri = Delaunay(xy).simplices
    v = np.c_[xy, np.zeros(len(xy))]
    p = v[tri]
    flip = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] < 0
    tri[flip] = tri[flip][:, ::-1]
    topo = Topology(v, tri.astype(np.int32))
    st = normals_and_areas(topo)
    diffusion = Diffusion(topo, st["normals"], st["point_areas"], st["mean_edge"], 1.0)
    step = diffusion.W.toarray() + np.diag(diffusion.diag)
    np.testing.assert_allclose(step.sum(1), 1.0, atol=1e-12)
    f = v @ [0.3, -1.2, 0.0] + 0.5
    err = np.abs(step @ f - f)
    assert np.mean(err < 1e-12) > 0.97 and err.max() < 0.05


def test_smoothing_bias_on_a_clean_torus():
    v, f, u, phi = torus_mesh(240, 96)
    fl = SurfaceFields.compute(v, f)
    exact = torus_fields(u, phi)
    assert np.abs(fl.k1 - exact.k1).max() < 5e-3  # against 4e-4 unsmoothed and 0.057 for libigl
    assert np.abs(fl.k2 - exact.k2).max() < 1.5e-2


# -- caches ---------------------------------------------------------------------------------------------------
def test_memory_and_disk_cache(tmp_path, monkeypatch):
    v, f, _, _ = torus_mesh(60, 24)
    geo.clear_cache()
    a = SurfaceFields.compute(v, f, cache_dir=tmp_path)
    assert SurfaceFields.compute(v.copy(), f.astype(np.int64)) is a  # keyed by content, not identity
    assert SurfaceFields.compute(v, f, smoothing=geo.RENDER_SMOOTHING) is not a  # the parameters are in the key
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    geo.clear_cache()

    def fail(*args):
        raise AssertionError("recomputed despite the disk cache")

    monkeypatch.setattr(fields_module, "_compute", fail)
    b = SurfaceFields.compute(v, f, cache_dir=tmp_path)
    for name in ("normals", "k1", "k2", "e1", "e2", "dcurv", "point_areas"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    assert b.feature_size == a.feature_size
    geo.clear_cache()
    monkeypatch.setenv(geo.CACHE_ENV, str(tmp_path))
    assert SurfaceFields.compute(v, f).k1.shape == (len(v),)  # found through the environment variable
    mesh = Mesh.from_arrays(v, f, clean=False)
    assert SurfaceFields.compute(mesh) is SurfaceFields.compute(v, f)  # a Mesh and its arrays share a key
    monkeypatch.undo()
    geo.clear_cache()
    files[0].write_bytes(b"not a zip")  # a damaged cache file is recomputed, not an error
    assert SurfaceFields.compute(v, f, cache_dir=tmp_path).k1.shape == (len(v),)
    with pytest.raises(ValueError):
        a.k1[0] = 1.0  # read-only


# -- the shared data ------------------------------------------------------------------------------------------
def data_files():
    if not DATA.exists():
        return []
    suffixes = (".glb", ".vtk", ".gii.gz", ".gii")
    return sorted(p for p in DATA.rglob("*") if p.name.endswith(suffixes) and "sulc" not in p.name)


@pytest.mark.skipif(not DATA.exists(), reason=f"shared test data not found at {DATA}")
def test_every_shared_mesh_gives_finite_fields():
    from sline_widget import io

    files = data_files()
    assert files, f"no mesh files under {DATA}"
    for path in files:
        for part in io.load(path):
            m = part.mesh
            for smoothing in (0.0, geo.RENDER_SMOOTHING):
                fl = SurfaceFields.compute(m, smoothing=smoothing, show_progress=False)
                try:
                    assert_valid(fl, len(m.vertices))
                except AssertionError as e:
                    raise AssertionError(f"{path.name} / {part.name} (smoothing {smoothing}): {e}") from None
            np.testing.assert_allclose(fl.point_areas.sum(), _area(m), rtol=1e-9)
            # the minimal sphere lies between half the largest box side and the box's half-diagonal;
            # Ritter's is at most a few per cent larger
            box = np.ptp(m.vertices, axis=0)
            assert 0.5 * box.max() <= fl.feature_size <= 1.05 * 0.5 * np.linalg.norm(box)


def _area(m: Mesh) -> float:
    p = m.vertices[m.faces]
    return 0.5 * float(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


def test_the_memory_cache_is_bounded_by_bytes(monkeypatch):
    # by bytes, not entries: fields of small meshes stay many, those of large ones few; the newest always stays
    v, f, _, _ = torus_mesh(40, 16)
    geo.clear_cache()
    one = SurfaceFields.compute(v, f)
    monkeypatch.setattr(fields_module, "MEMORY_CACHE_BYTES", 3 * one.nbytes)
    kept = [SurfaceFields.compute(v * (1 + 0.01 * k), f) for k in range(6)]
    cached = list(fields_module._MEMORY_CACHE.values())
    assert len(cached) == 3 and cached[-1] is kept[-1]
    assert sum(x.nbytes for x in cached) <= 3 * one.nbytes
    monkeypatch.setattr(fields_module, "MEMORY_CACHE_BYTES", 1)
    big = SurfaceFields.compute(v * 2.5, f)
    assert list(fields_module._MEMORY_CACHE.values()) == [big]
    geo.clear_cache()
