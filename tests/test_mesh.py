"""Mesh.from_arrays: validation, welding, dropping bad faces and outward orientation, as a user relies on them."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from sline_widget.mesh import Mesh


# -- helpers ------------------------------------------------------------------------------------------------
def signed_volume(vertices, faces) -> float:
    p = np.asarray(vertices, np.float64)[np.asarray(faces)]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def directed_edges(faces) -> np.ndarray:
    f = np.asarray(faces, np.int64)
    return np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])


def assert_consistent(faces, closed: bool):
    """Every interior edge is traversed once in each direction (no directed edge twice)."""
    e = directed_edges(faces)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 1, f"{int((counts > 1).sum())} directed edges are used twice: inconsistent winding"
    if closed:  # every directed edge has its reverse
        fwd = {tuple(x) for x in uniq}
        missing = sum((b, a) not in fwd for a, b in uniq)
        assert missing == 0, f"{missing} edges lack their reverse on a closed mesh"


def canonical(faces) -> set:
    """Faces as a set of triangles up to cyclic rotation (winding kept)."""
    out = set()
    for a, b, c in np.asarray(faces).tolist():
        k = min(range(3), key=lambda i: (a, b, c)[i])
        t = (a, b, c)[k:] + (a, b, c)[:k]
        out.add(t)
    return out


def flip_random_half(faces, seed=0):
    rng = np.random.default_rng(seed)
    f = np.array(faces, copy=True)
    mask = rng.random(len(f)) < 0.5
    f[mask] = f[mask][:, ::-1]
    assert 0.3 < mask.mean() < 0.7
    return f


def component_volumes(mesh: Mesh) -> list[float]:
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    f = mesh.faces.astype(np.int64)
    n = len(mesh.vertices)
    g = sp.coo_matrix((np.ones(2 * len(f)), (np.r_[f[:, 0], f[:, 1]], np.r_[f[:, 1], f[:, 2]])), shape=(n, n))
    _, lab = csgraph.connected_components(g, directed=False)
    comp = lab[f[:, 0]]
    return [signed_volume(mesh.vertices, f[comp == c]) for c in np.unique(comp)]


@pytest.fixture(scope="module")
def ico():
    return trimesh.creation.icosphere(subdivisions=3, radius=1.0)


# -- weld ---------------------------------------------------------------------------------------------------
def test_weld_merges_stl_triangle_soup_back_to_the_original_vertices(ico):
    soup_v = ico.vertices[ico.faces].reshape(-1, 3)  # every face with its own 3 vertices, as STL stores them
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    assert len(soup_v) == 3 * len(ico.faces)
    m = Mesh.from_arrays(soup_v, soup_f, "soup")
    assert len(m.vertices) == len(ico.vertices) == 642
    assert len(m.faces) == len(ico.faces)
    assert m.is_closed
    assert_consistent(m.faces, closed=True)
    assert signed_volume(m.vertices, m.faces) == pytest.approx(ico.volume, rel=1e-9)


def test_weld_works_at_millimetre_and_micrometre_scale(ico):
    for scale in (1e3, 1e-6):
        v = ico.vertices * scale
        soup_v = v[ico.faces].reshape(-1, 3)
        m = Mesh.from_arrays(soup_v, np.arange(len(soup_v)).reshape(-1, 3), "soup")
        assert len(m.vertices) == 642, f"scale {scale}"


def test_weld_does_not_merge_distinct_close_vertices():
    # two triangles 1e-4 apart in a unit box: distinct (tolerance is 1e-9 of the diagonal)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-4, 0, 1], [1, 0, 1], [0, 1, 1]], float)
    m = Mesh.from_arrays(v, [[0, 1, 2], [3, 4, 5]], "close")
    assert len(m.vertices) == 6


def test_clean_keeps_file_vertex_order(ico):
    """Per-vertex data (e.g. sulcal depth) refers to the file's vertex order; a clean mesh must keep it."""
    m = Mesh.from_arrays(ico.vertices, ico.faces, "ico")
    np.testing.assert_array_equal(m.vertices, ico.vertices)


# -- bad faces ----------------------------------------------------------------------------------------------
def test_degenerate_and_duplicate_faces_are_dropped():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0]], float)
    good = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]  # a tetrahedron
    bad = [
        [0, 0, 1],  # repeated index
        [1, 2, 2],  # repeated index
        [0, 1, 4],  # collinear (0,0,0)-(1,0,0)-(2,0,0): zero area
        [0, 2, 1],  # exact duplicate
        [2, 1, 0],  # duplicate, reversed
        [1, 3, 0],  # duplicate, rotated
        [3, 2, 1],  # duplicate, permuted
    ]
    m = Mesh.from_arrays(v, good + bad, "tet")
    assert len(m.faces) == 4
    assert {frozenset(f) for f in m.faces.tolist()} == {frozenset(f) for f in good}
    assert len(m.vertices) == 4  # vertex 4 was only used by the zero-area face
    assert m.is_closed
    assert signed_volume(m.vertices, m.faces) == pytest.approx(1 / 6)


def test_only_degenerate_faces_is_an_error():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    with pytest.raises(sw.LoadError, match=r"line.obj.*degenerate"):
        Mesh.from_arrays(v, [[0, 1, 2], [0, 0, 1]], "line.obj")


# -- orientation --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", ["icosphere", "torus"])
def test_random_half_flipped_faces_come_back_consistent_and_outward(shape):
    if shape == "icosphere":
        ref = trimesh.creation.icosphere(subdivisions=3)
    else:
        ref = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=32, minor_sections=16)
    assert ref.is_watertight and ref.volume > 0
    for seed in range(3):
        f = flip_random_half(ref.faces, seed)
        assert signed_volume(ref.vertices, f) != pytest.approx(ref.volume, rel=1e-3)
        m = Mesh.from_arrays(ref.vertices, f, shape)
        assert len(m.faces) == len(ref.faces)
        assert m.is_closed
        assert_consistent(m.faces, closed=True)
        assert signed_volume(m.vertices, m.faces) == pytest.approx(ref.volume, rel=1e-9)
        assert canonical(m.faces) == canonical(ref.faces)  # every face back to its outward winding


def test_fully_inverted_sphere_is_flipped_outward(ico):
    inverted = ico.faces[:, ::-1]
    assert signed_volume(ico.vertices, inverted) < 0
    m = Mesh.from_arrays(ico.vertices, inverted, "inverted")
    assert signed_volume(m.vertices, m.faces) == pytest.approx(ico.volume, rel=1e-9)
    assert canonical(m.faces) == canonical(ico.faces)
    # vertex normals point away from the centre
    assert np.all(np.einsum("ij,ij->i", m.vertex_normals, m.vertices) > 0)


def test_orientation_is_not_fooled_by_an_offset_centre(ico):
    v = ico.vertices + [100.0, -50.0, 7.0]
    m = Mesh.from_arrays(v, flip_random_half(ico.faces[:, ::-1], 5), "offset")
    assert signed_volume(m.vertices, m.faces) == pytest.approx(ico.volume, rel=1e-6)


def test_two_separate_components_are_each_oriented_outward(ico):
    small = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    v = np.vstack([ico.vertices, small.vertices + [5.0, 0, 0]])
    f = np.vstack([ico.faces, small.faces[:, ::-1] + len(ico.vertices)])  # second one fully inverted
    f = flip_random_half(f, 3)
    m = Mesh.from_arrays(v, f, "two")
    assert m.is_closed
    assert_consistent(m.faces, closed=True)
    vols = sorted(component_volumes(m))
    assert len(vols) == 2
    assert vols[0] == pytest.approx(small.volume, rel=1e-9)
    assert vols[1] == pytest.approx(ico.volume, rel=1e-9)


def test_nested_inverted_inner_sphere_is_also_made_outward(ico):
    """Each connected component is oriented on its own (a doc'd choice): a nested inner sphere faces out too."""
    inner = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    v = np.vstack([ico.vertices, inner.vertices])
    f = np.vstack([ico.faces, inner.faces[:, ::-1] + len(ico.vertices)])
    m = Mesh.from_arrays(v, f, "nested")
    assert all(vol > 0 for vol in component_volumes(m))


def test_open_hemisphere_keeps_a_consistent_winding_and_is_not_closed(ico):
    centres = ico.vertices[ico.faces].mean(axis=1)
    cap = ico.faces[centres[:, 2] > 0.05]
    for seed in range(3):
        m = Mesh.from_arrays(ico.vertices, flip_random_half(cap, seed), "hemisphere")
        assert len(m.faces) == len(cap)
        assert not m.is_closed
        assert_consistent(m.faces, closed=False)
        # one winding for the whole patch, and the natural one: normals away from the sphere's centre
        dots = np.einsum("ij,ij->i", m.face_normals, m.vertices[m.faces].mean(axis=1))
        assert np.all(dots > 0)


def test_sphere_is_closed_and_patch_is_not(ico):
    assert Mesh.from_arrays(ico.vertices, ico.faces, "sphere").is_closed
    assert not Mesh.from_arrays(ico.vertices, ico.faces[:-1], "holed").is_closed


def test_orientation_of_a_large_mesh_is_fast():
    import time

    big = trimesh.creation.icosphere(subdivisions=6)  # 81920 faces
    f = flip_random_half(big.faces, 1)
    t = time.perf_counter()
    m = Mesh.from_arrays(big.vertices, f, "big")
    assert time.perf_counter() - t < 10
    assert_consistent(m.faces, closed=True)
    assert signed_volume(m.vertices, m.faces) > 0


# -- units --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scale", [1e-3, 1.0, 50.0, 1e4])
def test_vertices_keep_their_units(ico, scale):
    v = ico.vertices * scale  # e.g. a sphere of radius 50 mm stays 50 mm
    m = Mesh.from_arrays(v, ico.faces, "units")
    np.testing.assert_array_equal(m.vertices, v)
    np.testing.assert_allclose(m.bounds, [[-scale] * 3, [scale] * 3], rtol=1e-12)
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int32


def test_arrays_are_read_only_and_input_is_not_modified(ico):
    v, f = ico.vertices.copy(), ico.faces[:, ::-1].copy()
    f0 = f.copy()
    m = Mesh.from_arrays(v, f, "ro")
    np.testing.assert_array_equal(f, f0)
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        m.faces[0, 0] = 1


# -- errors -------------------------------------------------------------------------------------------------
TRI_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
TRI_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def raises_load_error(vertices, faces, *fragments):
    where = "my_source.xyz"
    with pytest.raises(sw.LoadError) as info:
        Mesh.from_arrays(vertices, faces, where)
    assert isinstance(info.value, ValueError)
    msg = str(info.value)
    assert where in msg
    for frag in fragments:
        assert frag in msg, msg
    return msg


@pytest.mark.parametrize(
    "vertices, faces",
    [
        (TRI_V[:, :2], TRI_F),  # 2-D points
        (TRI_V.ravel(), TRI_F),  # flat
        (np.zeros((4, 3, 1)), TRI_F),
        (TRI_V, TRI_F[:, :2]),  # edges, not triangles
        (TRI_V, np.array([[0, 1, 2, 3]])),  # quads
        (TRI_V, TRI_F.ravel()),
    ],
    ids=["v2d", "vflat", "v3d", "f2", "quad", "fflat"],
)
def test_wrong_shapes(vertices, faces):
    raises_load_error(vertices, faces, "shape")


def test_non_numeric_input():
    raises_load_error([["a", "b", "c"]], TRI_F, "numeric")


@pytest.mark.parametrize(
    "vertices, faces",
    [
        (np.zeros((0, 3)), TRI_F[:0]),
        (np.zeros((0, 3)), TRI_F),
        (TRI_V, np.zeros((0, 3), int)),
    ],
)
def test_empty_mesh(vertices, faces):
    raises_load_error(vertices, faces, "empty")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_coordinates_report_count_and_first_index(bad):
    v = TRI_V.copy()
    v[2, 1] = bad
    v[3, 0] = bad
    msg = raises_load_error(v, TRI_F, "2 vertices", "index 2")
    assert "NaN" in msg or "infinite" in msg


@pytest.mark.parametrize(
    "faces",
    [
        [[0, 1, 4]],
        [[0, 1, 100]],
        [[-1, 1, 2]],
        [[0, -3, 2]],
    ],
    ids=["just-out", "far-out", "negative", "negative2"],
)
def test_face_indices_out_of_range(faces):
    raises_load_error(TRI_V, faces, "out of range", "4 vertices")


def test_non_integer_float_face_indices():
    raises_load_error(TRI_V, [[0.0, 1.5, 2.0]], "whole numbers")
    raises_load_error(TRI_V, [[0.0, np.nan, 2.0]], "whole numbers")


def test_integer_valued_float_face_indices_are_accepted():
    m = Mesh.from_arrays(TRI_V, TRI_F.astype(float), "float faces")
    assert len(m.faces) == 4 and m.faces.dtype == np.int32


def test_decimated_copy_has_about_the_faces_asked_and_is_cached():
    m = sw.Mesh.from_arrays(*(lambda s: (s.vertices, s.faces))(trimesh.creation.icosphere(5)))
    d = m.decimated(4000)
    assert 0.9 * 4000 <= len(d.faces) <= 1.1 * 4000
    assert d is m.decimated(4000) and m.decimated(len(m.faces)) is m
    assert d.is_closed
    # the shape stays: every vertex still on the unit sphere, within a fraction of an edge
    assert np.abs(np.linalg.norm(d.vertices, axis=1) - 1).max() < 0.01
