"""Label maps → surfaces: volume kept, placed by the affine (RAS; LPS converted), named from tables, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.errors import LoadError
from sline_widget.io import load
from sline_widget.io.labels import read_table

# a rotation about (1, 2, 2) / 3 by 40°, anisotropic voxels and a shear: no axis of the grid stays a world axis
_axis = np.array([1.0, 2.0, 2.0]) / 3
_K = np.array([[0, -_axis[2], _axis[1]], [_axis[2], 0, -_axis[0]], [-_axis[1], _axis[0], 0]])
_R = np.eye(3) + np.sin(0.7) * _K + (1 - np.cos(0.7)) * _K @ _K
OBLIQUE = np.eye(4)
OBLIQUE[:3, :3] = _R @ np.diag([0.9, 1.3, 2.0]) @ np.array([[1, 0.25, 0], [0, 1, 0], [0, 0, 1]])
OBLIQUE[:3, 3] = (-40.0, 12.5, 70.0)


def rgb(*channels):
    return tuple(round(c / 255, 6) for c in channels)


def two_touching(n=48) -> np.ndarray:
    """A ball (label 3) and a box (label 7) that share a face, so each is surfaced beside a neighbour."""
    i, j, k = np.mgrid[:n, :n, :n]
    v = np.zeros((n, n, n), np.uint16)
    v[(i - 17) ** 2 + (j - 24) ** 2 + (k - 22.5) ** 2 <= 9.5**2] = 3
    v[(i >= 27) & (i <= 40) & (abs(j - 24) <= 10) & (abs(k - 25) <= 6)] = 7
    return v


def enclosed_volume(mesh) -> float:
    p = mesh.vertices[mesh.faces]
    return float(np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2]))) / 6


def closed(mesh) -> bool:
    f = mesh.faces.astype(np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def check_placed(parts, volume, affine):
    """Each label's surface encloses its voxels' volume within 2 % and is centred where the affine puts them."""
    det = abs(np.linalg.det(affine[:3, :3]))
    by_value = {int(p.name.rsplit("_", 1)[-1]) if p.name.rsplit("_", 1)[-1].isdigit() else None: p for p in parts}
    for value, part in by_value.items():
        voxels = np.argwhere(volume == value)
        assert closed(part.mesh), part.name
        assert enclosed_volume(part.mesh) == pytest.approx(len(voxels) * det, rel=0.02), part.name
        # the centroid of the enclosed solid (not of the vertices, which crowd where the surface bends)
        p = part.mesh.vertices[part.mesh.faces]
        w = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2]))
        centroid = (w[:, None] * p.sum(axis=1)).sum(axis=0) / (4 * w.sum())
        expected = affine[:3, :3] @ voxels.mean(axis=0) + affine[:3, 3]
        assert np.linalg.norm(centroid - expected) < 0.05 * np.abs(affine[:3, :3]).max(), part.name


@pytest.mark.parametrize(
    "affine",
    [np.diag([0.7, 0.7, 1.5, 1.0]), np.diag([-0.7, 0.7, 1.5, 1.0]), OBLIQUE],
    ids=["axis-aligned", "mirrored", "oblique"],
)
def test_each_surface_keeps_its_voxels_volume_where_the_affine_puts_it(affine):
    volume = two_touching()
    parts = load(volume, affine=affine)
    assert [p.name for p in parts] == ["labels_3", "labels_7"]
    check_placed(parts, volume, affine)


def test_spacing_alone_and_the_staircase_without_smoothing_is_exact():
    volume = two_touching()
    parts = load(volume, spacing=(0.5, 0.8, 1.25), smoothing=0)
    for part, value in zip(parts, (3, 7)):
        assert enclosed_volume(part.mesh) == pytest.approx((volume == value).sum() * 0.5 * 0.8 * 1.25, rel=1e-9)
    smoothed = load(volume, spacing=(0.5, 0.8, 1.25))
    # smoothing moves the vertices off the voxel faces (a smooth surface, not the staircase)
    assert not np.isclose(enclosed_volume(smoothed[0].mesh), enclosed_volume(parts[0].mesh), rtol=1e-6)


def test_a_label_around_others_is_one_outer_shell_unless_its_cavities_are_kept():
    volume = two_touching(56)
    shell = np.zeros_like(volume, bool)
    shell[4:52, 4:52, 4:52] = True
    volume[shell & (volume == 0)] = 1  # a body label around the ball and the box
    body, ball, box = load(volume)
    assert closed(body.mesh)
    assert enclosed_volume(body.mesh) == pytest.approx(shell.sum(), rel=0.02)
    body_with_cavities, *_ = load(volume, fill_cavities=False)
    inner = len(body_with_cavities.mesh.faces) - len(body.mesh.faces)  # the shells around ball and box
    assert inner == pytest.approx(len(ball.mesh.faces) + len(box.mesh.faces), rel=0.2)


def test_nifti_file_with_a_freesurfer_lut_gives_names_and_colours(tmp_path):
    import nibabel as nib

    volume = two_touching().astype(np.int16)
    nib.save(nib.Nifti1Image(volume, OBLIQUE), tmp_path / "seg.nii.gz")
    lut = tmp_path / "FreeSurferColorLUT.txt"
    lut.write_text(
        "#No. Label Name:                            R   G   B   A\n\n"
        "0   Unknown                                 0   0   0   0\n"
        "3   Left-Cerebral-Cortex                    205 62  78  0\n"
        "7   Left-Cerebellum-White-Matter            220 248 164 0\n"
    )
    scene = sw.Scene()
    added = scene.add_labels(tmp_path / "seg.nii.gz", table=lut)
    assert [s.name for s in added] == ["Left-Cerebral-Cortex", "Left-Cerebellum-White-Matter"]
    assert sw.scene.to_hex(added[0].color) == "#cd3e4e"
    assert added[0].group == "seg"
    # nibabel's float scaling of the stored ints is undone; the placement is the file's affine
    parts = load(tmp_path / "seg.nii.gz")
    check_placed(parts, volume, OBLIQUE)


def test_nrrd_in_lps_is_converted_to_ras(tmp_path):
    import nrrd

    volume = two_touching().astype(np.uint8)
    lps = OBLIQUE.copy()
    header = {
        "space": "left-posterior-superior",
        "space directions": lps[:3, :3].T,
        "space origin": lps[:3, 3],
        "kinds": ["domain"] * 3,
    }
    nrrd.write(str(tmp_path / "seg.nrrd"), volume, header, index_order="F")
    from_file = load(tmp_path / "seg.nrrd")
    ras = np.diag([-1.0, -1.0, 1.0, 1.0]) @ lps
    check_placed(from_file, volume, ras)
    from_array = load(volume, affine=lps, space="LPS")
    assert np.allclose(from_file[0].mesh.vertices, from_array[0].mesh.vertices)


def test_slicer_seg_nrrd_names_and_colours_its_segments(tmp_path):
    import nrrd

    volume = two_touching().astype(np.uint8)
    header = {
        "space": "left-posterior-superior",
        "space directions": np.diag([1.0, 1.0, 1.0]),
        "space origin": np.zeros(3),
        "kinds": ["domain"] * 3,
        "Segment0_Name": "tumour",
        "Segment0_LabelValue": "3",
        "Segment0_Layer": "0",
        "Segment0_Color": "0.9 0.1 0.1",
        "Segment1_Name": "liver",
        "Segment1_LabelValue": "7",
        "Segment1_Layer": "0",
        "Segment1_Color": "0.5 0.3 0.2",
    }
    nrrd.write(str(tmp_path / "case.seg.nrrd"), volume, header, index_order="F")
    parts = load(tmp_path / "case.seg.nrrd")
    assert [(p.name, p.group, p.color) for p in parts] == [
        ("tumour", "case", (0.9, 0.1, 0.1)),
        ("liver", "case", (0.5, 0.3, 0.2)),
    ]


def test_tables_in_slicer_and_tsv_forms(tmp_path):
    ctbl = tmp_path / "labels.ctbl"
    ctbl.write_text(
        "# Color table file labels.ctbl\n# 3 values\n0 background 0 0 0 0\n"
        "1 liver 221 130 101 255\n2 portal_vein 0 151 206 255\n"
    )
    assert read_table(ctbl) == {1: ("liver", rgb(221, 130, 101)), 2: ("portal_vein", rgb(0, 151, 206))}
    csv_table = tmp_path / "labels.csv"
    csv_table.write_text("LabelValue,Name,Color_R,Color_G,Color_B,Color_A\n1,liver,221,130,101,255\n")
    assert read_table(csv_table)[1][0] == "liver"
    tsv = tmp_path / "atlas.tsv"
    tsv.write_text(
        'value\tlabel\tcolor\n0\tbackground\t"rgba(0,0,0,0)"\n4\tleft lateral ventricle\t"rgb(90,105,215)"\n'
    )
    assert read_table(tsv) == {4: ("left lateral ventricle", rgb(90, 105, 215))}


@needs_data
def test_the_spl_atlas_table_names_its_values():
    table = read_table(DATA / "brain_atlas_spl_subcortical" / "brain-atlas-labels-with-metadata.tsv")
    assert table[17][0] == "left hippocampus"
    assert table[3004] == ("corpus callosum", rgb(250, 240, 20))


def test_names_dict_labels_subset_and_json_round_trip(tmp_path):
    import nibabel as nib

    volume = two_touching().astype(np.uint8)
    path = tmp_path / "seg.nii"
    nib.save(nib.Nifti1Image(volume, np.diag([1.0, 1.0, 2.0, 1.0])), path)
    scene = sw.Scene()
    scene.add_labels(path, names={3: "ball", 7: "box"}, labels=["box"], gamma=2)
    assert scene.names == ["box"]
    again = sw.Scene.from_json(scene.to_json())
    assert again.names == ["box"] and again["box"].gamma == 2
    assert np.array_equal(again["box"].mesh.vertices, scene["box"].mesh.vertices)
    assert json.loads(scene.to_json())["structures"][0]["source"]["options"]["names"] == {"3": "ball", "7": "box"}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(volume=np.zeros((8, 8, 8), np.uint8)), "holds no labels"),
        (dict(names={3: "ball"}), r"label value\(s\) \[7\] are not in names"),
        (dict(affine=np.diag([1.0, 1.0, 0.0, 1.0])), "not invertible"),
        (dict(affine=[[1, 2, 3, 0], [2, 4, 6, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "not invertible"),
        (dict(labels=[5]), r"label value\(s\) \[5\] do not occur"),
        (dict(volume=np.full((6, 6, 6), 0.5)), "holds value 0.5"),
        (dict(spacing=(1, -1, 1)), "spacing must be"),
        (dict(space="XYZ"), "space must be"),
    ],
)
def test_bad_input_is_a_load_error_naming_the_value_and_adds_nothing(kwargs, message):
    scene = sw.Scene()
    scene.add((np.eye(3), [[0, 1, 2]]), name="before")
    volume = kwargs.pop("volume", two_touching())
    with pytest.raises(LoadError, match=message):
        scene.add_labels(volume, **kwargs)
    assert scene.names == ["before"]


def test_a_label_absent_from_the_table_names_the_value_and_the_table(tmp_path):
    lut = tmp_path / "lut.txt"
    lut.write_text("3 ball 255 0 0 0\n")
    with pytest.raises(LoadError, match=r"\[7\] are not in the table lut.txt"):
        load(two_touching(), table=lut)
    lut.write_text("3 ball red green blue\n")
    with pytest.raises(LoadError, match=r"lut.txt: line '3 ball red green blue' is not"):
        load(two_touching(), table=lut)


def test_a_file_refuses_an_affine_of_its_own(tmp_path):
    import nibabel as nib

    nib.save(nib.Nifti1Image(two_touching().astype(np.uint8), np.eye(4)), tmp_path / "seg.nii.gz")
    with pytest.raises(LoadError, match=r"seg.nii.gz: the file carries its own affine"):
        load(tmp_path / "seg.nii.gz", spacing=2)
    (tmp_path / "broken.nii.gz").write_bytes(b"not a nifti")
    with pytest.raises(LoadError, match=r"broken.nii.gz: could not read as a label map"):
        load(tmp_path / "broken.nii.gz")


@needs_data
def test_an_spl_model_file_is_named_and_coloured_by_the_atlas_table(tmp_path):
    atlas = DATA / "brain_atlas_spl_subcortical"
    table = atlas / "brain-atlas-labels-with-metadata.tsv"
    scene = sw.Scene()
    (hippocampus,) = scene.add(atlas / "Model_17_left_hippocampus.vtk", table=table, gamma=3)
    assert hippocampus.name == "left hippocampus" and sw.scene.to_hex(hippocampus.color) == "#dcd814"
    assert sw.Scene.from_json(scene.to_json())["left hippocampus"].color == hippocampus.color
    unnumbered = tmp_path / "amygdala.vtk"
    unnumbered.write_bytes((atlas / "Model_18_left_amygdala.vtk").read_bytes())
    with pytest.raises(LoadError, match=r"amygdala.vtk: a colour table names a mesh file by the label value"):
        load(unnumbered, table=table)


def test_a_slow_label_map_shows_a_bar_over_its_labels(monkeypatch):
    import tqdm.auto

    from sline_widget import progress as progress_module

    made = []

    class Bar:
        def __init__(self, **kwargs):
            self.kwargs, self.n = kwargs, kwargs.get("initial", 0)
            made.append(self)

        def update(self, n=1):
            self.n += n

        def close(self):
            pass

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    monkeypatch.setattr(progress_module, "DELAY_S", 0.0)  # as if each label took over a second
    load(two_touching())
    (bar,) = made
    assert bar.kwargs["total"] == 2 and bar.n == 2 and bar.kwargs["desc"] == "surfacing 2 labels of labels"
