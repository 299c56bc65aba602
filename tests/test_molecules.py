"""Molecule reader: parts per chain and ligand, closed SES surfaces of the right size, clear errors."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from sline_widget.errors import LoadError
from sline_widget.io import load

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "proteins"
BUNDLED_1HVR = Path(__file__).resolve().parents[1] / "src" / "sline_widget" / "examples" / "data" / "1hvr.pdb"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared test structures not found at {DATA}")

C_VDW = 1.7  # gemmi.Element("C").vdw_r


def atom(serial, res, chain, seq, xyz, element="C", name=None, het=True):
    """One PDB ATOM/HETATM line in fixed columns."""
    rec = "HETATM" if het else "ATOM  "
    name = name or f" {element}{serial}"
    x, y, z = xyz
    return (
        f"{rec}{serial:5d} {name:<4s} {res:>3s} {chain}{seq:4d}    {x:8.3f}{y:8.3f}{z:8.3f}"
        f"  1.00  0.00          {element:>2s}\n"
    )


def write_pdb(path: Path, lines) -> Path:
    path.write_text("".join(lines) + "END\n")
    return path


def closed_and_consistent(mesh) -> bool:
    """Every directed edge once and its reverse once: closed, manifold, consistently wound."""
    f = mesh.faces.astype(np.int64)
    n = len(mesh.vertices)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    forward, backward = np.sort(e[:, 0] * n + e[:, 1]), np.sort(e[:, 1] * n + e[:, 0])
    return bool(np.all(np.diff(forward) > 0) and np.array_equal(forward, backward))


def volume_and_area(mesh) -> tuple[float, float]:
    p = mesh.vertices[mesh.faces]
    volume = float(np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2]))) / 6
    area = float(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()) / 2
    return volume, area


def midplane_radii(mesh, x0: float) -> np.ndarray:
    """Distances from the x axis of the points where the surface's edges cross the plane x = x0."""
    f = mesh.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    a, b = mesh.vertices[e[:, 0]], mesh.vertices[e[:, 1]]
    cross = (a[:, 0] - x0) * (b[:, 0] - x0) < 0
    a, b = a[cross], b[cross]
    p = a + (b - a) * ((x0 - a[:, 0]) / (b[:, 0] - a[:, 0]))[:, None]
    return np.hypot(p[:, 1], p[:, 2])


@pytest.fixture(scope="module")
def hvr():
    return load(BUNDLED_1HVR)


def test_1hvr_parts(hvr):
    assert [p.name for p in hvr] == ["1hvr_A", "1hvr_B", "1hvr_XK2"]
    assert [p.kind for p in hvr] == ["chain", "chain", "ligand"]
    assert {p.group for p in hvr} == {"1hvr"}


def test_1hvr_surfaces_closed_and_plausible(hvr):
    import gemmi

    st = gemmi.read_structure(str(BUNDLED_1HVR))
    st.remove_hydrogens()
    st.remove_waters()
    radii = {"1hvr_A": [], "1hvr_B": [], "1hvr_XK2": []}
    xyz = {k: [] for k in radii}
    for chain in st[0]:
        for res in chain:
            key = "1hvr_XK2" if res.name == "XK2" else f"1hvr_{chain.name}"
            radii[key] += [a.element.vdw_r for a in res]
            xyz[key] += [a.pos.tolist() for a in res]
    for part in hvr:
        assert closed_and_consistent(part.mesh), part.name
        volume, area = volume_and_area(part.mesh)
        r = np.array(radii[part.name])
        # isoperimetric bound below; the atoms' own spheres, none buried, above
        assert (36 * math.pi * volume**2) ** (1 / 3) < area < np.sum(4 * math.pi * r**2), part.name
        assert 0.3 * np.sum(4 / 3 * math.pi * r**3) < volume < 2 * np.sum(4 / 3 * math.pi * r**3)
        # the SES lies within the convex hull of the atoms' spheres, so within their box
        box = np.array(xyz[part.name])
        assert np.all(part.mesh.bounds[0] > box.min(axis=0) - r.max() - 0.1)
        assert np.all(part.mesh.bounds[1] < box.max(axis=0) + r.max() + 0.1)


def test_one_atom_gives_its_vdw_sphere(tmp_path):
    path = write_pdb(tmp_path / "one.pdb", [atom(1, "MTH", "A", 1, (1.0, -2.0, 3.0))])
    (part,) = load(path)
    assert (part.name, part.kind, part.group) == ("one_MTH", "ligand", "one")
    d = np.linalg.norm(part.mesh.vertices - [1.0, -2.0, 3.0], axis=1)
    assert abs(d.mean() - C_VDW) < 0.1
    assert d.min() > C_VDW - 0.1 and d.max() < C_VDW + 0.1
    assert closed_and_consistent(part.mesh)
    volume, area = volume_and_area(part.mesh)
    assert volume == pytest.approx(4 / 3 * math.pi * C_VDW**3, rel=0.08)
    assert area == pytest.approx(4 * math.pi * C_VDW**2, rel=0.08)


def test_two_atoms_have_a_filled_saddle(tmp_path):
    path = write_pdb(tmp_path / "two.pdb", [atom(1, "ETH", "A", 1, (0, 0, 0)), atom(2, "ETH", "A", 1, (3, 0, 0))])
    union = math.sqrt(C_VDW**2 - 1.5**2)  # 0.8 Å: where two bare spheres meet
    probe = 1.4
    ses_neck = math.sqrt((C_VDW + probe) ** 2 - 1.5**2) - probe  # 1.31 Å: the probe touching both atoms
    (part,) = load(path, probe=probe)
    r = midplane_radii(part.mesh, 1.5)
    assert r.min() > union + 0.3
    assert abs(r.mean() - ses_neck) < 0.1
    assert closed_and_consistent(part.mesh)


def test_probe_and_spacing_change_the_surface(tmp_path):
    path = write_pdb(tmp_path / "two.pdb", [atom(1, "ETH", "A", 1, (0, 0, 0)), atom(2, "ETH", "A", 1, (3, 0, 0))])
    default = load(path)[0].mesh
    bare = load(path, probe=0)[0].mesh
    fine = load(path, spacing=0.25)[0].mesh
    assert midplane_radii(bare, 1.5).mean() < midplane_radii(default, 1.5).mean() - 0.2
    assert volume_and_area(bare)[0] < volume_and_area(default)[0]
    assert len(fine.faces) > 3 * len(default.faces)
    assert volume_and_area(fine)[0] == pytest.approx(volume_and_area(default)[0], rel=0.03)


def test_waters_and_hydrogens_left_out_unless_asked(tmp_path):
    path = write_pdb(
        tmp_path / "mix.pdb",
        [
            atom(1, "LIG", "A", 1, (0, 0, 0)),
            atom(2, "LIG", "A", 1, (1.5, 0, 0)),
            atom(3, "LIG", "A", 1, (-1.0, 0, 0), element="H", name=" H1 "),
            atom(4, "HOH", "A", 2, (10, 0, 0), element="O", name=" O  "),
        ],
    )
    (plain,) = load(path)
    assert plain.name == "mix_LIG"
    assert plain.mesh.bounds[0, 0] > -C_VDW - 0.1  # nothing reaches out around the hydrogen

    (with_h,) = load(path, hydrogens=True)
    assert with_h.mesh.bounds[0, 0] < -1.0 - 1.1  # the hydrogen's sphere (vdW 1.2 Å) sticks out

    names = [p.name for p in load(path, waters=True)]
    assert names == ["mix_LIG", "mix_waters"]


def test_only_waters_is_an_error(tmp_path):
    path = write_pdb(tmp_path / "wet.pdb", [atom(1, "HOH", "A", 1, (0, 0, 0), element="O", name=" O  ")])
    with pytest.raises(LoadError, match=r"wet\.pdb.*waters=True"):
        load(path)
    assert [p.name for p in load(path, waters=True)] == ["wet_waters"]


def test_same_ligand_twice_gets_chain_and_number(tmp_path):
    path = write_pdb(
        tmp_path / "pair.pdb",
        [
            atom(1, "ZN", "A", 301, (0, 0, 0), element="ZN", name="ZN  "),
            atom(2, "ZN", "B", 302, (20, 0, 0), element="ZN", name="ZN  "),
            atom(3, "SO4", "B", 303, (40, 0, 0), element="S", name=" S  "),
        ],
    )
    parts = load(path)
    assert [p.name for p in parts] == ["pair_ZN_A301", "pair_ZN_B302", "pair_SO4"]
    # a lone ion still gets its small sphere (gemmi's vdW radius of Zn, 1.39 Å)
    d = np.linalg.norm(parts[0].mesh.vertices, axis=1)
    assert abs(d.mean() - 1.39) < 0.1


def test_first_model_only(tmp_path):
    path = tmp_path / "nmr.pdb"
    path.write_text(
        "MODEL        1\n" + atom(1, "MTH", "A", 1, (0, 0, 0)) + "ENDMDL\n"
        "MODEL        2\n" + atom(1, "MTH", "A", 1, (30, 0, 0)) + "ENDMDL\nEND\n"
    )
    (part,) = load(path)
    assert np.abs(part.mesh.vertices.mean(axis=0)).max() < 0.1


def test_gzip_of_bundled_file(tmp_path):
    path = tmp_path / "1hvr.pdb.gz"
    path.write_bytes(gzip.compress(BUNDLED_1HVR.read_bytes()))
    parts = load(path, spacing=1.0)
    assert [p.name for p in parts] == ["1hvr_A", "1hvr_B", "1hvr_XK2"]


@needs_data
def test_1a28_loads_without_waters():
    parts = load(DATA / "1a28.pdb.gz")
    names = [p.name for p in parts]
    assert names[:2] == ["1a28_A", "1a28_B"]
    assert all(p.kind == "ligand" for p in parts[2:]) and len(parts) > 2
    assert not any("HOH" in n or "waters" in n for n in names)
    assert all(closed_and_consistent(p.mesh) for p in parts)


@needs_data
def test_5pti_cif_loads():
    parts = load(DATA / "5PTI.cif.gz")
    assert parts[0].name == "5PTI_A" and parts[0].kind == "chain"
    assert {p.group for p in parts} == {"5PTI"}
    assert not any(p.name.endswith(("DOD", "HOH", "waters")) for p in parts)
    volume, _ = volume_and_area(parts[0].mesh)
    assert volume > 0 and closed_and_consistent(parts[0].mesh)


@needs_data
def test_truncated_gzip_of_real_file(tmp_path):
    data = (DATA / "1a28.pdb.gz").read_bytes()
    path = tmp_path / "cut.pdb.gz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LoadError, match=r"cut\.pdb\.gz"):
        load(path)


def test_truncated_gzip(tmp_path):
    data = gzip.compress(BUNDLED_1HVR.read_bytes())
    path = tmp_path / "half.pdb.gz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LoadError, match=r"half\.pdb\.gz"):
        load(path)


@pytest.mark.parametrize(
    "name, content, problem",
    [
        ("x.pdb", b"this is not\na structure file at all\n", "no atoms"),
        ("x.cif", bytes(range(256)) * 8, "mmCIF"),
        ("header.pdb", b"HEADER    NOTHING HERE\nREMARK   1 NO COORDINATES\nEND\n", "holds no atoms"),
        ("empty.cif", b"data_empty\n_cell.length_a 10.0\n", "no atoms"),
        ("junk.pdb.gz", b"\x1f\x8b not really gzip", "cannot be read"),
    ],
)
def test_bad_files(tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(LoadError) as e:
        load(path)
    assert name in str(e.value) and problem in str(e.value)


@pytest.mark.parametrize(
    "options, problem",
    [
        ({"probe": -1}, "probe"),
        ({"probe": float("inf")}, "probe"),
        ({"probe": "big"}, "probe"),
        ({"spacing": 0}, "spacing"),
        ({"spacing": float("nan")}, "spacing"),
        ({"spacing": 10}, "spacing"),
        ({"spacing": 0.051}, "larger spacing"),  # 1hvr at 0.051 Å needs ~1e9 voxels
        ({"probes": 1.0}, "probes"),
    ],
)
def test_bad_options(options, problem):
    with pytest.raises(LoadError) as e:
        load(BUNDLED_1HVR, **options)
    assert "1hvr.pdb" in str(e.value) and problem in str(e.value)


@pytest.mark.parametrize("suffix", [".pdb.bz2", ".ent.bz2"])
def test_bzip2_of_bundled_file(tmp_path, suffix):
    import bz2

    path = tmp_path / f"1hvr{suffix}"
    path.write_bytes(bz2.compress(BUNDLED_1HVR.read_bytes()))
    parts = load(path, spacing=1.0)
    assert [p.name for p in parts] == ["1hvr_A", "1hvr_B", "1hvr_XK2"]


@needs_data
def test_bzip2_mmcif_loads_as_its_gzip_does(tmp_path):
    import bz2

    path = tmp_path / "5PTI.cif.bz2"
    path.write_bytes(bz2.compress(gzip.decompress((DATA / "5PTI.cif.gz").read_bytes())))
    assert [p.name for p in load(path, spacing=1.0)] == [p.name for p in load(DATA / "5PTI.cif.gz", spacing=1.0)]


def test_truncated_bzip2(tmp_path):
    import bz2

    data = bz2.compress(BUNDLED_1HVR.read_bytes())
    path = tmp_path / "half.cif.bz2"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LoadError, match=r"half\.cif\.bz2: cannot be read"):
        load(path)
