"""Molecules beyond one part per chain: per entity, gemmi selections, and binding pockets."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.errors import LoadError
from sline_widget.io import load
from sline_widget.io.molecules import pocket_residues

HVR = sw.examples.data_path("1hvr.pdb")
A28 = DATA / "proteins" / "1a28.pdb.gz"


def heavy_atoms(path):
    """(chain, residue number, residue name, is_het, xyz) of every non-hydrogen atom of model 1, first
    alternative conformation only — read from the fixed PDB columns, not by gemmi."""
    opener = gzip.open if str(path).endswith(".gz") else open
    rows = []
    with opener(path, "rt") as fh:
        for line in fh:
            if line.startswith("ENDMDL"):
                break
            if not line.startswith(("ATOM  ", "HETATM")) or line[16] not in " A":
                continue
            element = line[76:78].strip() or line[12:14].strip()
            if element in ("H", "D") or line[17:20] == "HOH":
                continue
            rows.append(
                (
                    line[21],
                    line[22:27].strip(),
                    line[17:20].strip(),
                    line.startswith("HETATM"),
                    (float(line[30:38]), float(line[38:46]), float(line[46:54])),
                )
            )
    return rows


def brute_force_pocket(path, ligand, chain_of_ligand, distance):
    atoms = heavy_atoms(path)
    ligand_xyz = np.array([a[4] for a in atoms if a[2] == ligand and a[3] and a[0] == chain_of_ligand])
    found = set()
    for chain, num, name, het, xyz in atoms:
        if not het and np.min(np.linalg.norm(ligand_xyz - xyz, axis=1)) <= distance:
            found.add((chain, num, name))
    return found


@pytest.mark.parametrize("distance", [3.5, 5.0, 8.0])
def test_pocket_residues_are_exactly_those_within_the_distance(distance):
    got = pocket_residues(HVR, "XK2", distance)
    assert len(got) == len(set(got))
    assert set(got) == brute_force_pocket(HVR, "XK2", "A", distance)
    assert {c for c, _, _ in got} == {"A", "B"}  # the protease's cleft lies between its two chains


@needs_data
def test_pocket_of_one_of_two_copies_of_a_ligand():
    with pytest.raises(LoadError, match=r"ligand 'STR' occurs 2 times; pass one of \['1a28_STR_A"):
        pocket_residues(A28, "STR")
    name = next(p.name for p in load(A28, spacing=1.0) if p.kind == "ligand" and "_B" in p.name)
    assert set(pocket_residues(A28, name, 4.0)) == brute_force_pocket(A28, "STR", "B", 4.0)
    (pocket,) = load(A28, pocket=name, distance=4.0, spacing=1.0)
    assert pocket.name == f"{name}_pocket"  # each copy's pocket has its own name


def test_the_pocket_is_a_patch_of_the_protein_surface_around_the_ligand():
    from scipy.spatial import cKDTree

    protein = next(p for p in load(HVR, by="entity", spacing=1.0) if p.kind == "chain")
    (near,) = load(HVR, pocket="XK2", distance=4.0, spacing=1.0)
    (far,) = load(HVR, pocket="XK2", distance=8.0, spacing=1.0)
    assert near.kind == "pocket" and near.name == "1hvr_XK2_pocket"
    # the whole protein's surface (all chains at once), cut where it lies farther than the distance from
    # every ligand atom: all of it that is nearer, nothing that is farther — up to the cut being linear
    # along each edge (a tenth of the spacing at most here) while the distance is not
    ligand = np.array([a[4] for a in heavy_atoms(HVR) if a[2] == "XK2"])
    reach = cKDTree(ligand).query(protein.mesh.vertices)[0]
    assert cKDTree(ligand).query(near.mesh.vertices)[0].max() <= 4.0 + 0.3
    inside = protein.mesh.vertices[reach < 4.0 - 1e-6]
    assert cKDTree(near.mesh.vertices).query(inside)[0].max() < 1e-9
    assert 0.02 * len(protein.mesh.faces) < len(near.mesh.faces) < len(far.mesh.faces) < len(protein.mesh.faces)


def test_per_entity_parts_join_the_chains_of_one_sequence():
    parts = load(HVR, by="entity", spacing=1.0)
    assert [(p.name, p.kind) for p in parts] == [("1hvr_AB", "chain"), ("1hvr_XK2", "ligand")]


def test_a_gemmi_selection_gives_one_part_of_those_atoms():
    (part,) = load(HVR, select="/1/A/25-30", spacing=1.0)
    assert part.kind == "selection" and part.name == "1hvr /1/A/25-30"
    chosen = np.array([a[4] for a in heavy_atoms(HVR) if a[0] == "A" and 25 <= int(a[1]) <= 30 and not a[3]])
    lo, hi = chosen.min(axis=0) - 1.9 - 1.0, chosen.max(axis=0) + 1.9 + 1.0
    assert np.all(part.mesh.vertices >= lo) and np.all(part.mesh.vertices <= hi)


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(select="/1/C"), r"selection '/1/C' matches no atoms"),
        (dict(select="((("), r"selection '\(\(\(' is not valid gemmi selection syntax"),
        (dict(pocket="ABC"), r"no ligand 'ABC'; its ligands are \['1hvr_XK2', 'XK2'\]"),
        (dict(pocket="XK2", distance=-1), "distance must be > 0"),
        (dict(by="residue"), "by must be 'chain' or 'entity'"),
        (dict(by="entity", select="//*/25"), "give one of by='entity', select= and pocket="),
        (dict(select="//*/25", spacing=0.01), r"spacing must be in \(0.05, 5\]"),
    ],
)
def test_bad_selections_and_ligands_are_load_errors_naming_them(options, message):
    with pytest.raises(LoadError, match=message):
        load(HVR, **{"spacing": 1.0, **options})


def test_add_pocket_finds_the_ligand_in_the_scene_and_round_trips():
    scene = sw.Scene()
    scene.add(HVR, spacing=1.0)
    before = scene.names
    with pytest.raises(LoadError, match=r"no ligand 'ABC'"):
        scene.add_pocket("ABC")
    assert scene.names == before
    pocket = scene.add_pocket("XK2", distance=4.0, gamma=4.0, color="#2ca02c")
    assert isinstance(pocket, sw.Structure) and pocket.name == "1hvr_XK2_pocket" and pocket.gamma == 4.0
    assert pocket.source["options"] == {"pocket": "XK2", "distance": 4.0, "spacing": 1.0}
    again = sw.Scene.from_json(scene.to_json())
    assert np.array_equal(again[pocket.name].mesh.faces, pocket.mesh.faces)
    with pytest.raises(LoadError, match="no ligand 'XK2' in the scene"):
        sw.Scene().add_pocket("XK2")
