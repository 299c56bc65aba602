"""Loading meshes through `Scene.add`: the real data files, every format, in-memory objects, and bad input.

Bad input must raise `sw.LoadError` (a ValueError) naming the file, leave the scene as it was, and never crash
the process.
"""

from __future__ import annotations

import functools
import gzip
import json
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

import sline_widget as sw

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.exists(), reason=f"shared data folder {DATA} not present")

GLBS = sorted(DATA.glob("organs_hubmap/*.glb"))
SPL = sorted(DATA.glob("brain_atlas_spl_subcortical/*.vtk"))
SURFACES = [DATA / "brain_cortex_fsaverage5" / f"{s}_left.gii.gz" for s in ("pial", "white", "infl")]
SULC = DATA / "brain_cortex_fsaverage5" / "sulc_left.gii.gz"

# from the data README: parts per organ file, and how many of them are closed surfaces
GLB_PARTS = {"VH_F_Pelvis": (14, 8), "VH_M_Kidney_L": (22, 0), "VH_M_Liver": (26, 1), "VH_M_Urinary_Bladder": (6, 0)}
SPL_NON_MANIFOLD = {"Model_19_aqueduct", "Model_53_right_hippocampus"}  # 1 non-manifold edge each

MESH_SUFFIXES = [".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".vtk", ".vtp", ".gii", ".gii.gz"]


# -- helpers ------------------------------------------------------------------------------------------------
def signed_volume(mesh) -> float:
    p = mesh.vertices[mesh.faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def assert_sane(structure):
    m = structure.mesh
    assert m.vertices.ndim == 2 and m.vertices.shape[1] == 3 and len(m.vertices) > 0
    assert m.faces.ndim == 2 and m.faces.shape[1] == 3 and len(m.faces) > 0
    assert np.isfinite(m.vertices).all(), structure.name
    assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices), structure.name
    if m.is_closed:
        assert signed_volume(m) > 0, f"{structure.name}: closed but not oriented outward"


def glb_node_names(path: Path) -> list[str]:
    """Names of the nodes that carry a mesh, read straight from the GLB's JSON chunk (independent of trimesh)."""
    raw = path.read_bytes()
    magic, _, _ = struct.unpack("<4sII", raw[:12])
    assert magic == b"glTF"
    length, kind = struct.unpack("<I4s", raw[12:20])
    assert kind == b"JSON"
    doc = json.loads(raw[20 : 20 + length])
    return [n["name"] for n in doc["nodes"] if "mesh" in n]


@functools.cache
def loaded(path: Path):
    """Each data file is loaded once per test session: (scene, structures added, seconds)."""
    scene = sw.Scene()
    t = time.perf_counter()
    added = scene.add(path)
    return scene, added, time.perf_counter() - t


def ico(subdivisions=3):
    return trimesh.creation.icosphere(subdivisions=subdivisions)


def write_gifti(path: Path, vertices, faces=None, gz=False):
    import nibabel as nib

    code = nib.nifti1.intent_codes.code
    arrays = [
        nib.gifti.GiftiDataArray(
            np.asarray(vertices, np.float32), intent=code["NIFTI_INTENT_POINTSET"], datatype="NIFTI_TYPE_FLOAT32"
        )
    ]
    if faces is not None:
        arrays.append(
            nib.gifti.GiftiDataArray(
                np.asarray(faces, np.int32), intent=code["NIFTI_INTENT_TRIANGLE"], datatype="NIFTI_TYPE_INT32"
            )
        )
    image = nib.gifti.GiftiImage(darrays=arrays)
    if gz:
        path.write_bytes(gzip.compress(image.to_bytes()))
    else:
        nib.save(image, str(path))
    return path


def write_valid(tmp_path: Path, suffix: str, stem="ball") -> Path:
    """A valid icosphere (642 vertices, 1280 faces) file of the given format."""
    import pyvista as pv

    path = tmp_path / f"{stem}{suffix}"
    m = ico()
    if suffix in (".obj", ".stl", ".ply", ".off", ".glb"):
        m.export(str(path))
    elif suffix == ".gltf":
        files = trimesh.exchange.gltf.export_gltf(trimesh.Scene(m), embed_buffers=True)
        path.write_bytes(files["model.gltf"])
    elif suffix in (".vtk", ".vtp"):
        pv.PolyData.from_regular_faces(m.vertices, m.faces).save(str(path))
    elif suffix in (".gii", ".gii.gz"):
        write_gifti(path, m.vertices, m.faces, gz=suffix == ".gii.gz")
    else:
        raise AssertionError(suffix)
    return path


@pytest.fixture
def scene():
    """A scene that already holds a good structure, so a failed add is seen to remove or half-add nothing."""
    s = sw.Scene()
    m = ico(2)
    s.add((m.vertices, m.faces), name="good", group="keep")
    return s


def assert_rejected(scene, source, *fragments, **kwargs) -> str:
    before_names = scene.names
    before = [(s.name, s.mesh, s.group) for s in scene]
    with pytest.raises(sw.LoadError) as info:
        scene.add(source, **kwargs)
    assert isinstance(info.value, ValueError)
    msg = str(info.value)
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in message: {msg}"
    assert len(scene) == len(before) and scene.names == before_names
    assert [(s.name, s.mesh, s.group) for s in scene] == before
    return msg


# -- the shared data ----------------------------------------------------------------------------------------
@needs_data
@pytest.mark.parametrize("path", GLBS, ids=[p.stem for p in GLBS])
def test_hubmap_glb_gives_its_named_structures(path):
    scene, added, seconds = loaded(path)
    print(f"{path.name}: {len(added)} structures in {seconds:.2f} s: {[s.name for s in added]}")
    n_parts, n_closed = GLB_PARTS[path.stem]
    assert len(added) == len(scene) == n_parts > 1
    assert sorted(s.name for s in added) == sorted(glb_node_names(path))  # names taken from the file
    for s in added:
        assert s.group == path.stem or s.group.startswith(path.stem + "/"), s.group
        assert_sane(s)
    assert len(scene[path.stem]) == n_parts  # the file's stem is a group of all of them
    # glTF splits vertices at normal seams; welded, the closed parts are closed again
    assert sum(s.mesh.is_closed for s in added) == n_closed
    assert seconds < 20


@needs_data
def test_liver_glb_structures_and_groups():
    path = DATA / "organs_hubmap" / "VH_M_Liver.glb"
    scene, added, _ = loaded(path)
    assert len(added) == 26
    names = scene.names
    for expected in (
        "VH_M_liver_capsule",
        "VH_M_falciform_ligament",
        "VH_M_caudate_lobe_of_liver",
        "VH_M_bare_area_of_liver",
    ):
        assert expected in names
    capsule = scene["VH_M_liver_capsule"]
    assert capsule.group.startswith("VH_M_Liver")
    assert len(capsule.mesh.faces) == 27860
    assert capsule.mesh.is_closed
    # metres kept: the liver is ~0.19 m across, and its volume matches trimesh's reading of the same node
    assert 0.1 < np.ptp(capsule.mesh.vertices, axis=0).max() < 0.3
    raw = trimesh.load(str(path), process=False).geometry
    ref = next(g for name, g in raw.items() if len(g.faces) == 27860)
    assert signed_volume(capsule.mesh) == pytest.approx(abs(ref.volume), rel=1e-6)
    assert "VH_M_Liver/VH_M_ligament_of_liver" in scene.groups
    assert {s.name for s in scene["VH_M_Liver/VH_M_ligament_of_liver"]} >= {"VH_M_falciform_ligament"}


@needs_data
@pytest.mark.parametrize("path", SPL, ids=[p.stem for p in SPL])
def test_spl_vtk_triangle_strips_give_one_structure_named_by_stem(path):
    scene, added, _ = loaded(path)
    assert len(added) == 1
    s = added[0]
    assert s.name == path.stem and scene.names == [path.stem]
    assert_sane(s)
    assert s.mesh.is_closed == (path.stem not in SPL_NON_MANIFOLD)
    assert signed_volume(s.mesh) > 0
    # millimetres kept: subcortical structures are 5–110 mm across
    assert 5 < np.ptp(s.mesh.vertices, axis=0).max() < 120


@needs_data
def test_spl_pons_by_name_and_the_atlas_in_one_scene():
    assert (DATA / "brain_atlas_spl_subcortical" / "Model_35_pons.vtk") in SPL
    scene = sw.Scene()
    for p in SPL:
        scene.add(p)
    assert len(scene) == len(SPL) == 17
    assert "Model_35_pons" in scene.names
    assert len(scene["Model_35_pons"].mesh.faces) == 9456  # strips of the file → 9,456 triangles


@needs_data
@pytest.mark.parametrize("path", SURFACES, ids=[p.name for p in SURFACES])
def test_fsaverage5_gifti_surface(path):
    import nibabel as nib

    _, added, _ = loaded(path)
    assert len(added) == 1
    s = added[0]
    assert s.name == path.name[: -len(".gii.gz")]
    assert len(s.mesh.vertices) == 10242 and len(s.mesh.faces) == 20480
    assert s.mesh.is_closed and signed_volume(s.mesh) > 0
    assert_sane(s)
    # vertex order and millimetre coordinates as in the file, so per-vertex data (sulc) still lines up
    image = nib.GiftiImage.from_bytes(gzip.decompress(path.read_bytes()))
    np.testing.assert_array_equal(s.mesh.vertices, image.darrays[0].data.astype(np.float64))


@needs_data
def test_sulcal_depth_gifti_is_not_a_mesh(scene):
    assert SULC.exists()
    msg = assert_rejected(scene, SULC, SULC.name)
    assert "no surface" in msg


# -- every format, written here -----------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", MESH_SUFFIXES)
def test_each_format_loads(tmp_path, suffix):
    path = write_valid(tmp_path, suffix)
    scene = sw.Scene()
    added = scene.add(path)
    assert len(added) == 1
    s = added[0]
    ref = ico()
    assert len(s.mesh.vertices) == 642 and len(s.mesh.faces) == 1280
    assert s.mesh.is_closed
    assert signed_volume(s.mesh) == pytest.approx(ref.volume, rel=1e-5)
    np.testing.assert_allclose(s.mesh.bounds, ref.bounds, atol=1e-6)
    if suffix in (".glb", ".gltf"):
        assert s.group == "ball"  # the file's stem; the part is named by its node
    else:
        assert s.name == "ball"
    # a name= renames the single part
    assert sw.Scene().add(path, name="sphere")[0].name == "sphere"
    # str paths work as well as Path objects
    assert len(sw.Scene().add(str(path))[0].mesh.faces) == 1280


def test_multi_node_glb_keeps_node_names(tmp_path):
    sc = trimesh.Scene()
    sc.add_geometry(ico(), node_name="left_ball")
    sc.add_geometry(ico().apply_translation([3, 0, 0]), node_name="right_ball")
    path = tmp_path / "balls.glb"
    sc.export(str(path))
    scene = sw.Scene()
    added = scene.add(path, name="ignored for several parts")
    assert sorted(s.name for s in added) == ["left_ball", "right_ball"]
    assert all(s.group == "balls" for s in added)
    assert scene["right_ball"].mesh.bounds[0, 0] == pytest.approx(2.0, abs=1e-6)  # node transform applied


def test_legacy_vtk_with_triangle_strips_and_quads_are_triangulated(tmp_path):
    import pyvista as pv

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0], [1, 2, 0]], float)
    strip = pv.PolyData(pts, strips=np.array([6, 0, 1, 2, 3, 4, 5]))
    strip.save(str(tmp_path / "strip.vtk"), binary=True)
    strip.save(str(tmp_path / "strip_ascii.vtk"), binary=False)
    pv.Cube().save(str(tmp_path / "cube.vtp"))
    for name in ("strip.vtk", "strip_ascii.vtk"):
        s = sw.Scene().add(tmp_path / name)[0]
        assert len(s.mesh.faces) == 4 and not s.mesh.is_closed
    cube = sw.Scene().add(tmp_path / "cube.vtp")[0]
    assert len(cube.mesh.vertices) == 8 and len(cube.mesh.faces) == 12
    assert cube.mesh.is_closed and signed_volume(cube.mesh) == pytest.approx(1.0)


def test_gifti_vertex_units_kept(tmp_path):
    m = ico()
    path = write_gifti(tmp_path / "mm.gii", m.vertices * 70.0, m.faces)  # a 70 mm "brain"
    s = sw.Scene().add(path)[0]
    np.testing.assert_allclose(s.mesh.bounds, m.bounds * 70.0, rtol=1e-6)


# -- in-memory objects --------------------------------------------------------------------------------------
def test_trimesh_object():
    m = ico()
    scene = sw.Scene()
    s = scene.add(m)[0]
    assert s.name == "structure" and len(s.mesh.vertices) == 642
    assert scene.add(m, name="ball")[0].name == "ball"
    assert scene.add(m)[0].name == "structure_2"  # names stay unique
    assert len(scene) == 3


def test_trimesh_scene_object():
    sc = trimesh.Scene()
    sc.add_geometry(ico(), node_name="a")
    sc.add_geometry(ico().apply_translation([3, 0, 0]), node_name="b")
    added = sw.Scene().add(sc, name="pair")
    assert sorted(s.name for s in added) == ["a", "b"]


def test_pyvista_polydata_objects():
    import pyvista as pv

    sphere = sw.Scene().add(pv.Sphere(), name="sphere")[0]
    assert sphere.name == "sphere" and sphere.mesh.is_closed and signed_volume(sphere.mesh) > 0

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 2, 0], [1, 2, 0]], float)
    strip = pv.PolyData(pts, strips=np.array([6, 0, 1, 2, 3, 4, 5]))
    s = sw.Scene().add(strip)[0]
    assert len(s.mesh.faces) == 4  # a 6-point strip is 4 triangles
    assert {frozenset(f) for f in s.mesh.faces.tolist()} == {
        frozenset(x) for x in ([0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 5])
    }
    plane = pv.Plane(i_resolution=2, j_resolution=3)  # 6 quads
    assert plane.n_cells == 6
    q = sw.Scene().add(plane)[0]
    assert len(q.mesh.faces) == 12 and len(q.mesh.vertices) == 12

    cube = sw.Scene().add(pv.Cube())[0]  # 6 quads with split corners
    assert len(cube.mesh.vertices) == 8 and len(cube.mesh.faces) == 12 and cube.mesh.is_closed


def test_vertices_faces_arrays():
    m = ico()
    a = sw.Scene().add((m.vertices, m.faces))[0]
    b = sw.Scene().add([m.vertices.tolist(), m.faces.tolist()], name="lists")[0]
    assert b.name == "lists"
    np.testing.assert_array_equal(a.mesh.vertices, m.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)


# -- bad input ----------------------------------------------------------------------------------------------
def test_missing_file(scene, tmp_path):
    assert_rejected(scene, tmp_path / "nope.obj", "nope.obj", "no such file")
    assert_rejected(scene, str(tmp_path / "nope.glb"), "nope.glb")


def test_folder(scene, tmp_path):
    folder = tmp_path / "meshes.obj"
    folder.mkdir()
    assert_rejected(scene, folder, "meshes.obj", "folder")


@pytest.mark.parametrize("name", ["points.xyz", "mesh_without_extension"])
def test_unknown_or_missing_extension(scene, tmp_path, name):
    path = tmp_path / name
    path.write_text("0 0 0\n1 0 0\n0 1 0\n")
    assert_rejected(scene, path, name, "unknown file type")


@pytest.mark.parametrize("suffix", MESH_SUFFIXES)
def test_empty_file(scene, tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    assert_rejected(scene, path, path.name)


GARBAGE = "this is not a mesh\nv x y z\nf 1 2 3\nsolid? endsolid ply format end_header 3 0 0\n" * 20


@pytest.mark.parametrize("suffix", MESH_SUFFIXES)
def test_garbage_text(scene, tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_text(GARBAGE)
    assert_rejected(scene, path, path.name)


def test_gzipped_garbage_gifti(scene, tmp_path):
    path = tmp_path / "garbage_inside.gii.gz"
    path.write_bytes(gzip.compress(GARBAGE.encode()))
    assert_rejected(scene, path, path.name)


def test_random_bytes(scene, tmp_path):
    rng = np.random.default_rng(7)
    for suffix in (".stl", ".ply", ".glb", ".gii.gz"):
        path = tmp_path / f"noise{suffix}"
        path.write_bytes(rng.bytes(5000))
        assert_rejected(scene, path, path.name)


TRUNCATED = [
    (".glb", False),
    (".stl", False),
    (".ply", False),
    (".vtk", False),
    (".vtp", False),
    (".gii.gz", False),
    (".glb", True),
    (".vtk", True),
    (".gii.gz", True),
]


@pytest.mark.parametrize("suffix, real", TRUNCATED, ids=[f"{s[1:]}-{'real' if r else 'written'}" for s, r in TRUNCATED])
def test_truncated_binary(scene, tmp_path, suffix, real):
    if real:
        if not DATA.exists():
            pytest.skip(f"shared data folder {DATA} not present")
        source = {
            ".glb": DATA / "organs_hubmap" / "VH_M_Liver.glb",
            ".vtk": DATA / "brain_atlas_spl_subcortical" / "Model_35_pons.vtk",
            ".gii.gz": DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz",
        }[suffix]
    else:
        source = write_valid(tmp_path, suffix)  # .stl .ply .glb are binary by default; .vtk/.vtp from pyvista
        sw.Scene().add(source)  # valid before cutting
    raw = source.read_bytes()
    path = tmp_path / f"truncated{suffix}"
    path.write_bytes(raw[: int(0.4 * len(raw))])
    assert_rejected(scene, path, path.name)


def test_obj_with_nan_coordinates(scene, tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    assert_rejected(scene, path, "nan.obj", "NaN", "1 vertices", "index 2")


def test_obj_with_face_indices_out_of_range(scene, tmp_path):
    path = tmp_path / "out_of_range.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 9\nf 2 3 4\n")
    assert_rejected(scene, path, "out_of_range.obj")


def test_obj_point_cloud(scene, tmp_path):
    path = tmp_path / "cloud.obj"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in ico(1).vertices))
    assert_rejected(scene, path, "cloud.obj")


@pytest.mark.parametrize("suffix", [".ply", ".off", ".vtk", ".vtp", ".gii"])
def test_files_that_hold_no_triangles(scene, tmp_path, suffix):
    """Readers accept these without complaint; the loader must still refuse them."""
    import pyvista as pv

    path = tmp_path / f"no_triangles{suffix}"
    v = ico(1).vertices
    if suffix == ".ply":
        trimesh.PointCloud(v).export(str(path))
    elif suffix == ".off":
        path.write_text("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n")
    elif suffix == ".vtk":
        pv.PolyData(v, lines=np.array([3, 0, 1, 2])).save(str(path))
    elif suffix == ".vtp":
        pv.PolyData(v).save(str(path))  # points (vertices) only
    else:
        write_gifti(path, v)  # a POINTSET without TRIANGLE
    assert_rejected(scene, path, path.name)


def test_unsupported_object_type(scene):
    assert_rejected(scene, 42, "int")
    assert_rejected(scene, None, "NoneType")
    assert_rejected(scene, {"vertices": [], "faces": []}, "dict")
    assert_rejected(scene, (np.zeros((3, 3)),), "tuple")


def test_bad_in_memory_meshes(scene):
    m = ico(1)
    v = m.vertices.copy()
    v[5] = np.nan
    assert_rejected(scene, (v, m.faces), "NaN")
    assert_rejected(scene, (m.vertices, m.faces + 1000), "out of range")
    assert_rejected(scene, trimesh.Trimesh(m.vertices, np.zeros((0, 3), int), process=False), "empty")


def test_molecule_options_on_a_mesh_file(scene, tmp_path):
    path = write_valid(tmp_path, ".obj", stem="x")
    assert_rejected(scene, path, "x.obj", "probe", probe=2)
    assert_rejected(scene, str(path), "x.obj", "molecules", waters=True, spacing=0.5)


def test_a_failed_add_leaves_an_empty_scene_empty(tmp_path):
    scene = sw.Scene()
    path = tmp_path / "bad.stl"
    path.write_text("garbage")
    assert_rejected(scene, path, "bad.stl")
    assert len(scene) == 0
    scene.add(write_valid(tmp_path, ".stl"))  # and it is still usable
    assert scene.names == ["ball"]


# -- damaged VTK must not crash the process -----------------------------------------------------------------
_LEGACY = "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n"
VTK_NASTY = {
    "header_only.vtk": "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n",
    "count_overrun.vtk": _LEGACY + "POLYGONS 1 4\n1000000 0 1 2\n",  # VTK reads 1e6 ints past its buffer
    "count_overrun2.vtk": _LEGACY + "POLYGONS 5 4\n9 0 1 2\n",
    "negative_count.vtk": _LEGACY + "POLYGONS 1 4\n-5 0 1 2\n",
    "strip_overrun.vtk": _LEGACY + "TRIANGLE_STRIPS 1 4\n90000 0 1 2\n",
    "index_out_of_range.vtk": _LEGACY + "POLYGONS 1 4\n3 0 1 2000000000\n",
    "strip_index_out_of_range.vtk": _LEGACY + "TRIANGLE_STRIPS 1 5\n4 0 1 2 9\n",
    "negative_index.vtk": _LEGACY + "POLYGONS 1 4\n3 0 -1 2\n",
    "too_few_cells.vtk": _LEGACY + "POLYGONS 2 4\n3 0 1 2\n",
    "huge_points.vtk": "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 99999999999 float\n0 0 0\n",
    "binary_no_data.vtk": "# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\nPOINTS 1000 float\n",
    "bad_offsets.vtp": (
        '<?xml version="1.0"?><VTKFile type="PolyData" version="0.1"><PolyData>'
        '<Piece NumberOfPoints="3" NumberOfPolys="1"><Points><DataArray type="Float32" '
        'NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray></Points><Polys>'
        '<DataArray type="Int32" Name="connectivity" format="ascii">0 1 9</DataArray>'
        '<DataArray type="Int32" Name="offsets" format="ascii">3</DataArray></Polys></Piece>'
        "</PolyData></VTKFile>"
    ),
    "image_data.vtp": '<?xml version="1.0"?><VTKFile type="ImageData" version="0.1"><ImageData/></VTKFile>',
}


def test_damaged_vtk_files_raise_and_never_crash(tmp_path):
    """Run in a child process, so a segfault in VTK fails this test instead of killing the run."""
    for name, text in VTK_NASTY.items():
        (tmp_path / name).write_text(text)
    rng = np.random.default_rng(3)
    (tmp_path / "noise.vtk").write_bytes(
        b"# vtk DataFile Version 4.2\nx\nBINARY\nDATASET POLYDATA\nPOINTS 10 float\n" + rng.bytes(4000)
    )
    (tmp_path / "noise.vtp").write_bytes(rng.bytes(4000))
    (tmp_path / "noise_strips.vtk").write_bytes(
        b"# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\n"
        b"POINTS 3 float\n" + np.zeros(9, ">f4").tobytes() + b"\nTRIANGLE_STRIPS 50 200\n" + rng.bytes(800)
    )
    names = sorted(p.name for p in tmp_path.iterdir())
    script = textwrap.dedent("""
        import sys, numpy as np, pyvista as pv, sline_widget as sw
        folder = sys.argv[1]
        for name in sys.argv[2:]:
            print(name, end=" ", flush=True)
            try:
                sw.Scene().add(folder + "/" + name)
                print("ACCEPTED", flush=True)
            except sw.LoadError as e:
                print("LoadError" if name in str(e) else "LoadError-without-name", flush=True)
        # in-memory pyvista meshes whose cells point past the points
        pts = np.zeros((3, 3))
        for label, mesh in [("polys", pv.PolyData(pts, faces=np.array([3, 0, 1, 7]))),
                            ("strips", pv.PolyData(pts, strips=np.array([4, 0, 1, 2, 100000])))]:
            print(label, end=" ", flush=True)
            try:
                sw.Scene().add(mesh)
                print("ACCEPTED", flush=True)
            except sw.LoadError:
                print("LoadError", flush=True)
    """)
    r = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path), *names],
        capture_output=True,
        text=True,
        errors="replace",
        timeout=120,
    )
    assert r.returncode == 0, f"crashed (rc {r.returncode}) after:\n{r.stdout}\n{r.stderr[-2000:]}"
    results = dict(line.split(" ", 1) for line in r.stdout.strip().splitlines())
    assert set(results) == set(names) | {"polys", "strips"}
    assert all(v == "LoadError" for v in results.values()), results


def test_bzip2_gifti(scene, tmp_path):
    import bz2

    plain = write_gifti(tmp_path / "ball.gii", ico().vertices, ico().faces)
    path = tmp_path / "ball.gii.bz2"
    path.write_bytes(bz2.compress(plain.read_bytes()))
    (s,) = scene.add(path)
    assert s.name == "ball" and len(s.mesh.faces) == 1280


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".off", ".gltf", ".vtk", ".vtp", ".gii"])
@pytest.mark.parametrize("compression", [".gz", ".bz2"])
def test_each_text_format_loads_compressed(scene, tmp_path, suffix, compression):
    import bz2

    plain = write_valid(tmp_path, suffix)
    path = tmp_path / f"packed{suffix}{compression}"
    path.write_bytes((gzip if compression == ".gz" else bz2).compress(plain.read_bytes()))
    from sline_widget.io import load

    (expected,) = load(plain)
    (part,) = load(path)
    assert part.name == (expected.name if suffix == ".gltf" else "packed")  # a glTF names its nodes itself
    np.testing.assert_array_equal(part.mesh.faces, expected.mesh.faces)
    np.testing.assert_array_equal(part.mesh.vertices, expected.mesh.vertices)


@pytest.mark.parametrize("name", ["cut.vtk.gz", "cut.obj.bz2"])
def test_truncated_compressed_mesh(scene, tmp_path, name):
    import bz2

    plain = write_valid(tmp_path, "." + name.split(".")[1])
    data = (gzip if name.endswith(".gz") else bz2).compress(plain.read_bytes())
    path = tmp_path / name
    path.write_bytes(data[: len(data) // 2])
    assert_rejected(scene, path, f"{name}: cannot be read")


def test_glb_is_not_read_compressed(scene, tmp_path):
    path = tmp_path / "ball.glb.gz"
    path.write_bytes(gzip.compress(write_valid(tmp_path, ".glb").read_bytes()))
    assert_rejected(scene, path, "unknown file type")
