"""Molecular structures (PDB, mmCIF, plain, gzip or bzip2) → one solvent-excluded surface per chain and ligand.

Parsing uses gemmi: it is well kept, fast, reads PDB and mmCIF alike, sets up entities (polymer, ligand,
water) even for files without SEQRES, and knows element van der Waals radii, so no table lives here.

The surface is the solvent-excluded (Connolly) surface, the smooth skin a rolling probe sphere leaves, not a
union of spheres: it bounds the points at least `probe` away from every position the probe centre can
reach, which is the outside of the solvent-accessible surface (SAS). On a grid of `spacing` Å, all in numpy/scipy:

1. the SAS field, ``min over atoms of |x - a| - (r_vdw + probe)``, from per-atom stencils reduced with
   ``np.minimum.at``; cavities the probe cannot reach from outside are filled, as they would only add
   shells hidden inside the outer one;
2. the depth of every voxel near the surface below the SAS: exactly the distance to one atom's sphere where
   that sphere is exposed, else (at the creases between spheres) the distance to the nearest SAS
   marching-cubes vertex, found with a k-d tree. A Euclidean distance transform would be faster to write
   but only voxel-accurate, giving stair-stepped surfaces that need blurring, which in turn shrinks them;
3. marching cubes (VTK flying edges, through pyvista) at depth = probe, vertices in Å in the file's frame.

Chains and ligands are surfaced separately, each from its own atoms only.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from ..colormaps import ColorScale
from ..errors import LoadError
from ..mesh import Mesh
from ..progress import progress
from ..validation import MAX_COORDINATE
from . import Part, library_message, read_bytes, stem_of, suffix_of

DEFAULT_RADIUS = 1.7  # carbon's, for elements gemmi has no van der Waals radius for
MAX_PROBE = 10.0  # Å; the work per atom grows with the cube of probe + radius (20 Å took 152 s on 1HVR)
# atom × voxel steps of the SAS field, ~5e6 a second on one core (1HVR at the defaults: 5e6; a ribosome's
# 150k atoms: 5e8): past this a request would run for minutes
MAX_STENCIL_ENTRIES = 600_000_000
MAX_VOXELS = 200_000_000  # ~0.8 GB per float32 field; larger grids would exhaust memory before finishing
_STENCIL_BATCH = 2_000_000  # atom × stencil entries per batch, bounding the temporaries to a few tens of MB


def read(
    path: Path,
    probe: float = 1.4,
    spacing: float = 0.5,
    waters: bool = False,
    hydrogens: bool = False,
    color_by: str | None = None,
    **unknown,
) -> list[Part]:
    """Parts of a structure file: one per polymer chain, one per ligand (and one for all waters if asked).

    probe : solvent probe radius in Å (0 gives the van der Waals surface)
    spacing : grid spacing in Å; smaller is finer and slower (time grows with 1 / spacing³)
    waters, hydrogens : keep water molecules (as one part) and hydrogen/deuterium atoms
    color_by : "bfactor" or "hydrophobicity": per-vertex colours from each vertex's nearest atom (`COLOR_BY`)
    """
    path = Path(path)
    if unknown:
        raise LoadError(
            f"{path}: unknown option(s) {sorted(unknown)}; molecules take probe, spacing, waters, hydrogens, color_by"
        )
    _check_color_by(path, color_by)
    probe = _number(path, "probe", probe)
    if not 0 <= probe <= MAX_PROBE:
        raise LoadError(
            f"{path}: probe must be in [0, {MAX_PROBE:g}] Å (0 gives the van der Waals surface, "
            f"1.4 a water's), got {probe!r}"
        )
    spacing = _number(path, "spacing", spacing)
    if not 0.05 < spacing <= 5:
        raise LoadError(f"{path}: spacing must be in (0.05, 5] Å, got {spacing!r}")

    st = _structure(path, waters, hydrogens)
    stem = stem_of(path)
    groups = _atom_groups(st[0], stem, waters)
    scale = None if color_by is None else _color_scale(st[0], color_by)
    if not groups:
        raise LoadError(
            f"{path}: holds no atoms other than waters and hydrogens "
            "(pass waters=True or hydrogens=True to surface those)"
        )

    # size every grid before surfacing any, so a too-large request fails at once
    work = 0
    for name, _, xyz, radii, _ in groups:
        bad = ~(np.isfinite(xyz).all(axis=1) & (np.abs(xyz).max(axis=1) <= MAX_COORDINATE))
        if bad.any():
            raise LoadError(
                f"{path}: {name}: {int(bad.sum())} of its {len(xyz)} atoms have coordinates that are "
                f"NaN, infinite or beyond ±{MAX_COORDINATE:g} Å"
            )
        n = math.prod(_grid(xyz, radii, probe, spacing)[1])
        if n > MAX_VOXELS:
            raise LoadError(
                f"{path}: {name} needs a grid of {n:.2g} voxels at spacing {spacing} Å "
                f"(limit {MAX_VOXELS:.0e}); use a larger spacing"
            )
        work += len(xyz) * _stencil_size(radii.max() + probe, spacing)
    if work > MAX_STENCIL_ENTRIES:
        raise LoadError(
            f"{path}: surfacing at probe {probe} Å and spacing {spacing} Å takes {work:.2g} atom × "
            f"voxel steps (limit {MAX_STENCIL_ENTRIES:.0e}); use a larger spacing "
            "or a smaller probe"
        )

    parts = []
    for name, kind, xyz, radii, residues in progress(groups, desc=f"surfacing {path.name}", total=len(groups)):
        vertices, faces = ses(xyz, radii, probe, spacing)
        if len(faces) == 0:
            raise LoadError(f"{path}: {name} gives no surface at spacing {spacing} Å; use a smaller spacing")
        mesh = Mesh.from_arrays(vertices, faces, where=f"{path}: {name}")
        parts.append(_part(name, mesh, stem, kind, xyz, residues, scale))
    return parts


def outline(
    path: Path, waters: bool = False, hydrogens: bool = False, **surfacing
) -> list[tuple[str, str | None, str]]:
    """(name, group, what) of each part `read` would surface, from the parsing alone: a listing in a second
    where surfacing every chain takes many."""
    st = _structure(Path(path), waters, hydrogens)
    return [
        (name, stem_of(path), f"{kind}, {len(xyz)} atoms")
        for name, kind, xyz, _, _ in _atom_groups(st[0], stem_of(path), waters)
    ]


def _number(path: Path, what: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, (bool, str)) or not math.isfinite(x):
        raise LoadError(f"{path}: {what} must be a finite number of Å, got {value!r}")
    return x


def _structure(path: Path, waters: bool, hydrogens: bool):
    """The parsed file, cut down to its first model, without waters and hydrogens unless asked."""
    import gemmi

    fmt = gemmi.CoorFormat.Pdb if suffix_of(path).startswith((".pdb", ".ent")) else gemmi.CoorFormat.Mmcif
    data = read_bytes(path)
    try:
        st = gemmi.read_structure_string(data, format=fmt)
    except Exception as e:  # gemmi raises RuntimeError / ValueError quoting the offending line
        raise LoadError(
            f"{path}: not a valid {'PDB' if fmt == gemmi.CoorFormat.Pdb else 'mmCIF'} file ({library_message(e)})"
        ) from None
    if len(st) == 0 or st[0].count_atom_sites() == 0:
        records = "ATOM/HETATM records" if fmt == gemmi.CoorFormat.Pdb else "_atom_site rows"
        raise LoadError(f"{path}: holds no atoms (no {records})")
    if fmt == gemmi.CoorFormat.Pdb and not re.search(rb"(?m)^END *\r?$", data):
        # gemmi reads the records that are there; a file cut short would lose its later chains unsaid
        count = len(re.findall(rb"(?m)^(?:ATOM  |HETATM)", data))
        raise LoadError(
            f"{path}: PDB ends early: no END record after its {count} ATOM/HETATM records "
            "(a complete PDB file ends with END)"
        )
    while len(st) > 1:
        del st[1]
    st.setup_entities()
    # the first alternative conformation only: two copies of a side chain would bulge the surface
    st.remove_alternative_conformations()
    if not hydrogens:
        st.remove_hydrogens()  # deuterium too
    if not waters:
        st.remove_waters()
    return st


def _atom_groups(model, stem: str, waters: bool) -> list[tuple[str, str, np.ndarray, np.ndarray, list]]:
    """(name, kind, coordinates (n, 3), van der Waals radii (n,), residues) per chain, ligand and the waters."""
    import gemmi

    radius_of: dict[str, float] = {}

    def atoms(residues):
        xyz, els = [], []
        for res in residues:
            for a in res:
                xyz.append(a.pos.tolist())
                els.append(a.element.name)
        for el in set(els) - radius_of.keys():
            r = gemmi.Element(el).vdw_r
            radius_of[el] = r if el != "X" and r > 0 else DEFAULT_RADIUS
        return np.array(xyz, float).reshape(-1, 3), np.array([radius_of[e] for e in els], float)

    polymer, ligands, water = [], [], []
    for chain in model:
        own = [r for r in chain if r.entity_type == gemmi.EntityType.Polymer]
        if own:
            polymer.append((chain.name, own))
        for r in chain:
            if r.entity_type == gemmi.EntityType.Water:
                water.append(r)
            elif r.entity_type != gemmi.EntityType.Polymer:
                ligands.append((chain.name, r))

    taken: set[str] = set()

    def unique(name: str) -> str:
        n, k = name, 1
        while n in taken:
            k += 1
            n = f"{name}_{k}"
        taken.add(n)
        return n

    groups = []
    for chain_name, residues in polymer:
        groups.append((unique(f"{stem}_{chain_name}"), "chain", *atoms(residues), residues))
    count = Counter(r.name for _, r in ligands)
    for chain_name, r in ligands:
        seq = f"{r.seqid.num}{r.seqid.icode.strip()}"
        name = f"{stem}_{r.name}" if count[r.name] == 1 else f"{stem}_{r.name}_{chain_name}{seq}"
        groups.append((unique(name), "ligand", *atoms([r]), [r]))
    if waters and water:
        groups.append((unique(f"{stem}_waters"), "ligand", *atoms(water), water))
    return [g for g in groups if len(g[2])]


def _stencil_size(reach: float, h: float) -> int:
    """About how many voxels `_sas_field` visits per atom of this `reach` on a grid of spacing `h`."""
    return int(4 / 3 * math.pi * ((reach + 2 * h) / h + 0.87) ** 3)


def _grid(xyz: np.ndarray, radii: np.ndarray, probe: float, spacing: float):
    """Origin and shape of a grid holding the SAS with three spare voxels on every side."""
    pad = radii.max() + probe + 3 * spacing
    lo, hi = xyz.min(axis=0) - pad, xyz.max(axis=0) + pad
    shape = tuple(int(n) for n in np.ceil((hi - lo) / spacing).astype(int) + 1)
    return lo, shape


def ses(xyz: np.ndarray, radii: np.ndarray, probe: float = 1.4, spacing: float = 0.5, cavities: bool = False):
    """Vertices (Å) and triangles of the solvent-excluded surface of atoms at `xyz` with `radii`.

    cavities : keep the inner surfaces of cavities the probe cannot reach from outside (a buried ligand's
        pocket) instead of filling them
    """
    from scipy import ndimage

    h = float(spacing)
    reach = probe + radii
    origin, shape = _grid(xyz, radii, probe, h)
    sas = _sas_field(xyz, reach, origin, shape, h)
    inside = (sas < 0) if cavities else ndimage.binary_fill_holes(sas < 0)
    cavity = inside & (sas >= 0)
    sas[cavity] = -h
    # The SES field (depth below the SAS minus probe) changes by at most h along a cell edge, so only
    # values within h of zero decide where marching cubes puts a vertex; beyond 1.5 h they are clamped.
    band = 1.5 * h

    if probe == 0:
        field = np.clip(-sas, -band, band)
    else:
        field = np.where(inside, np.float32(band), np.maximum(-(probe + sas), -band).astype(np.float32))
        # -sas is a lower bound on the depth below the SAS, so deeper voxels are surely inside the SES
        near = np.flatnonzero(inside & (-sas < probe + band))
        depth = _depth(near, sas, cavity, origin, h, probe + band)
        field.flat[near] = np.minimum(depth, probe + band) - probe
    # keep the level off the grid points: a vertex there is shared by several cell edges, giving slivers
    # that cleaning would weld shut and drop, leaving holes
    tiny = np.float32(1e-3 * h)
    field[np.abs(field) < tiny] = tiny
    return _contour(field, origin, h)


def _depth(
    near: np.ndarray, sas: np.ndarray, cavity: np.ndarray, origin: np.ndarray, h: float, limit: float
) -> np.ndarray:
    """Distance from the voxels `near` (flat indices, inside the SAS) to the SAS boundary.

    -sas is a lower bound on it, so a boundary point at that distance proves it exact: step from the voxel
    along the field gradient, away from its deepest atom, onto that atom's sphere, and see whether the field
    there is zero (the sphere is exposed). Voxels under convex patches pass; those facing a crease between
    spheres (most of them in a protein) take the distance to the nearest SAS marching-cubes vertex instead,
    which overshoots by a few hundredths of an Å at the default spacing.
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    shape, flat = sas.shape, sas.ravel()
    x = origin + np.stack(np.unravel_index(near, shape), axis=1) * h
    depth = -flat[near]
    strides = np.array(sas.strides) // sas.itemsize
    g = np.stack([flat[near + s] - flat[near - s] for s in strides], axis=1)
    norm = np.linalg.norm(g, axis=1)
    p = x + g * (depth / np.maximum(norm, 1e-12))[:, None]
    level = ndimage.map_coordinates(sas, ((p - origin) / h).T, order=1, mode="nearest")
    crease = (level < -0.02 * h) | (norm < 1e-6)
    if cavity.any():
        # filled cavities are not exterior: a zero-looking value next to one proves nothing
        shut = ndimage.binary_dilation(cavity, iterations=2)
        pi = np.clip(np.rint((p - origin) / h).astype(np.int64), 0, np.array(shape) - 1)
        crease |= shut.ravel()[near] | shut[tuple(pi.T)]
    vertices = _contour(sas, origin, h)[0] if crease.any() else ()
    if len(vertices):
        d, _ = cKDTree(vertices).query(x[crease], distance_upper_bound=limit, workers=-1)
        depth[crease] = np.maximum(d, depth[crease])
    return depth


def _sas_field(xyz: np.ndarray, reach: np.ndarray, origin: np.ndarray, shape, h: float) -> np.ndarray:
    """min over atoms of |x - a| - reach_a at every voxel within reach_a + 2 voxels of an atom, else beyond."""
    rs = reach.max() + 2 * h
    k = math.ceil(rs / h) + 1
    o = np.stack(np.meshgrid(*[np.arange(-k, k + 1)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    # the radius cut allows for the atom sitting up to half a voxel diagonal off its base voxel
    o = o[np.linalg.norm(o, axis=1) * h <= rs + h * 0.87]
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    o_flat, o_pos = o @ strides, (o * h).astype(np.float32)

    field = np.full(math.prod(shape), rs, np.float32)
    base = np.rint((xyz - origin) / h).astype(np.int64)
    off = (origin + base * h - xyz).astype(np.float32)  # base voxel centre relative to the atom
    batch = max(1, _STENCIL_BATCH // len(o))
    for s in range(0, len(xyz), batch):
        sl = slice(s, s + batch)
        d = np.linalg.norm(off[sl, None, :] + o_pos[None], axis=2) - reach[sl, None].astype(np.float32)
        np.minimum.at(field, ((base[sl] @ strides)[:, None] + o_flat[None]).ravel(), d.ravel())
    return field.reshape(shape)


def _contour(field: np.ndarray, origin: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Marching-cubes zero level of a (nx, ny, nz) field: vertices in Å and (m, 3) triangles."""
    import pyvista as pv

    grid = pv.ImageData(dimensions=field.shape, spacing=(h, h, h), origin=tuple(origin))
    grid.point_data["f"] = field.ravel(order="F")  # VTK runs x fastest
    surf = grid.contour([0.0], scalars="f", compute_normals=False, compute_scalars=False, method="flying_edges")
    if surf.n_cells == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return np.asarray(surf.points, float), surf.regular_faces.astype(np.int64)


# -- parts by entity or selection, and binding pockets ---------------------------------------------------
SELECT_OPTIONS = ("by", "select", "pocket", "distance")


def read_selected(
    path: Path,
    by: str = "chain",
    select: str | None = None,
    pocket: str | None = None,
    distance: float = 5.0,
    probe: float = 1.4,
    spacing: float = 0.5,
    waters: bool = False,
    hydrogens: bool = False,
    color_by: str | None = None,
    **unknown,
) -> list[Part]:
    """Parts other than one per chain and ligand (`read`'s): per entity, a selection, or a binding pocket.

    by : "chain" (as `read`) or "entity": one part per polymer entity (all chains of one sequence together)
    select : a gemmi selection string (e.g. ``"/1/A/25-30"``, ``"(ASP,GLU)"``): one part of those atoms
    pocket : a ligand (its residue name or its part name, e.g. ``"XK2"`` or ``"1a28_STR_A901"``): one part,
        the patch of the polymer's solvent-excluded surface that belongs to the residues with an atom within
        `distance` Å of the ligand's atoms
    """
    if unknown:
        raise LoadError(
            f"{path}: unknown option(s) {sorted(unknown)}; molecules take probe, spacing, waters, "
            "hydrogens, color_by, by, select, pocket, distance"
        )
    _check_color_by(path, color_by)
    if by not in ("chain", "entity"):
        raise LoadError(f"{path}: by must be 'chain' or 'entity', got {by!r}")
    if sum(x is not None for x in (select, pocket)) + (by == "entity") > 1:
        raise LoadError(f"{path}: give one of by='entity', select= and pocket=")
    if select is None and pocket is None and by == "chain":
        return read(path, probe=probe, spacing=spacing, waters=waters, hydrogens=hydrogens, color_by=color_by)
    probe, spacing = _number(path, "probe", probe), _number(path, "spacing", spacing)
    if probe < 0:
        raise LoadError(f"{path}: probe must be >= 0 Å (0 gives the van der Waals surface), got {probe!r}")
    if not 0.05 < spacing <= 5:
        raise LoadError(f"{path}: spacing must be in (0.05, 5] Å, got {spacing!r}")
    st = _structure(path, waters, hydrogens)
    stem = stem_of(path)
    scale = None if color_by is None else _color_scale(st[0], color_by)
    if pocket is not None:
        return [_pocket_part(path, st, stem, pocket, distance, probe, spacing, scale)]
    if select is not None:
        groups = [(f"{stem} {select}", "selection", _selected_residues(path, st, select))]
    else:
        groups = _entity_groups(st, stem) + [(n, "ligand", [r]) for n, r in _ligands(st, stem)]
    return _surfaced(path, groups, probe, spacing, scale)


def pocket_residues(
    path, ligand: str, distance: float = 5.0, waters: bool = False, hydrogens: bool = False
) -> list[tuple[str, str, str]]:
    """(chain, residue number with insertion code, residue name) of every polymer residue with an atom
    within `distance` Å of an atom of `ligand`, in file order."""
    path = Path(path)
    st = _structure(path, waters, hydrogens)
    _, _, residues = _pocket(path, st, stem_of(path), ligand, distance)
    return [(chain, f"{r.seqid.num}{r.seqid.icode.strip()}", r.name) for chain, r in residues]


def _radii(elements) -> np.ndarray:
    import gemmi

    radius_of = {}
    for el in set(elements):
        r = gemmi.Element(el).vdw_r
        radius_of[el] = r if el != "X" and r > 0 else DEFAULT_RADIUS
    return np.array([radius_of[e] for e in elements], float)


def _coordinates(residues) -> tuple[np.ndarray, np.ndarray]:
    xyz = [a.pos.tolist() for r in residues for a in r]
    return np.array(xyz, float).reshape(-1, 3), _radii([a.element.name for r in residues for a in r])


def _surfaced(path: Path, groups, probe: float, spacing: float, scale: ColorScale | None = None) -> list[Part]:
    """Size every grid first (a too-large request fails at once), then one SES part per group."""
    groups = [(name, kind, _coordinates(residues), residues) for name, kind, residues in groups]
    for name, _, (xyz, radii), _ in groups:
        n = math.prod(_grid(xyz, radii, probe, spacing)[1])
        if n > MAX_VOXELS:
            raise LoadError(
                f"{path}: {name} needs a grid of {n:.2g} voxels at spacing {spacing} Å "
                f"(limit {MAX_VOXELS:.0e}); use a larger spacing"
            )
    parts = []
    stem = stem_of(path)
    for name, kind, (xyz, radii), residues in progress(groups, desc=f"surfacing {path.name}", total=len(groups)):
        vertices, faces = ses(xyz, radii, probe, spacing)
        if len(faces) == 0:
            raise LoadError(f"{path}: {name} gives no surface at spacing {spacing} Å; use a smaller spacing")
        mesh = Mesh.from_arrays(vertices, faces, where=f"{path}: {name}")
        parts.append(_part(name, mesh, stem, kind, xyz, residues, scale))
    return parts


def _polymer(st) -> list[tuple[str, Any]]:
    import gemmi

    return [(chain.name, r) for chain in st[0] for r in chain if r.entity_type == gemmi.EntityType.Polymer]


def _ligands(st, stem: str) -> list[tuple[str, Any]]:
    """(part name as `read` gives it, residue) per ligand."""
    import gemmi

    found = [
        (chain.name, r)
        for chain in st[0]
        for r in chain
        if r.entity_type not in (gemmi.EntityType.Polymer, gemmi.EntityType.Water) and len(r)
    ]
    count = Counter(r.name for _, r in found)
    return [
        (f"{stem}_{r.name}" if count[r.name] == 1 else f"{stem}_{r.name}_{c}{r.seqid.num}{r.seqid.icode.strip()}", r)
        for c, r in found
    ]


def _entity_groups(st, stem: str):
    by_entity: dict[str, list] = {}
    chains: dict[str, list[str]] = {}
    for chain in st[0]:
        polymer = chain.get_polymer()
        if not len(polymer):
            continue
        entity = st.get_entity_of(polymer)
        key = entity.name if entity is not None else chain.name
        by_entity.setdefault(key, []).extend(polymer)
        chains.setdefault(key, []).append(chain.name)
    return [
        (f"{stem}_entity_{key}" if len(by_entity) > 1 else f"{stem}_{''.join(chains[key])}", "chain", residues)
        for key, residues in by_entity.items()
    ]


def _selected_residues(path: Path, st, select: str):
    """Residues cut down to the atoms the gemmi selection picks (copies: the structure is left as it is)."""
    import gemmi

    try:
        selection = gemmi.Selection(str(select))
    except (RuntimeError, ValueError) as e:
        raise LoadError(f"{path}: selection {select!r} is not valid gemmi selection syntax ({e})") from None
    picked = selection.copy_model_selection(st[0])
    residues = [r for chain in picked for r in chain if len(r)]
    if not residues:
        raise LoadError(
            f"{path}: selection {select!r} matches no atoms "
            f"(chains {[c.name for c in st[0]]}; waters and hydrogens are left out unless asked)"
        )
    return residues


def _pocket(path: Path, st, stem: str, ligand: str, distance) -> tuple[str, Any, list]:
    """The ligand's part name and residue, and the polymer residues within `distance` Å of it
    (chain name, residue)."""
    from scipy.spatial import cKDTree

    d = _number(path, "distance", distance)
    if d <= 0:
        raise LoadError(f"{path}: distance must be > 0 Å, got {distance!r}")
    ligands = _ligands(st, stem)
    exact = [(name, r) for name, r in ligands if name == ligand]
    by_residue = [(name, r) for name, r in ligands if r.name == str(ligand)]
    if exact:
        name, target = exact[0]
    elif len(by_residue) == 1:
        name, target = by_residue[0]
    elif by_residue:
        raise LoadError(
            f"{path}: ligand {ligand!r} occurs {len(by_residue)} times; pass one of {[n for n, _ in by_residue]}"
        )
    else:
        raise LoadError(
            f"{path}: no ligand {ligand!r}; its ligands are "
            f"{sorted({r.name for _, r in ligands} | {n for n, _ in ligands}) or 'none'}"
        )
    polymer = _polymer(st)
    if not polymer:
        raise LoadError(f"{path}: holds no polymer for a pocket around {ligand!r}")
    atoms = np.array([a.pos.tolist() for _, r in polymer for a in r], float).reshape(-1, 3)
    owner = np.repeat(np.arange(len(polymer)), [len(r) for _, r in polymer])
    ligand_xyz = np.array([a.pos.tolist() for a in target], float)
    near = cKDTree(ligand_xyz).query(atoms, distance_upper_bound=d)[0] <= d
    return name, target, [polymer[i] for i in np.unique(owner[near])]


def _pocket_part(
    path: Path, st, stem: str, ligand: str, distance, probe: float, spacing: float, scale: ColorScale | None = None
) -> Part:
    """The polymer's SES (all chains at once: pockets often lie between chains) cut to where it lies within
    `distance` Å of the ligand's atoms — cut exactly at that distance (VTK's scalar clip), not face by face."""
    import pyvista as pv
    from scipy.spatial import cKDTree

    ligand_name, target, lining = _pocket(path, st, stem, ligand, distance)
    d = float(distance)
    if not lining:
        raise LoadError(f"{path}: no polymer atom lies within {d} Å of ligand {ligand!r}")
    polymer = [r for _, r in _polymer(st)]
    xyz, radii = _coordinates(polymer)
    n = math.prod(_grid(xyz, radii, probe, spacing)[1])
    if n > MAX_VOXELS:
        raise LoadError(
            f"{path}: the polymer needs a grid of {n:.2g} voxels at spacing {spacing} Å "
            f"(limit {MAX_VOXELS:.0e}); use a larger spacing"
        )
    vertices, faces = ses(xyz, radii, probe, spacing, cavities=True)  # a buried ligand sits in a cavity
    surface = pv.PolyData(vertices, np.c_[np.full(len(faces), 3), faces].ravel())
    surface.point_data["reach"] = cKDTree(np.array([a.pos.tolist() for a in target])).query(vertices)[0]
    patch = surface.clip_scalar(scalars="reach", value=d, invert=True).triangulate()
    name = f"{ligand_name}_pocket"
    if patch.n_cells == 0:
        raise LoadError(
            f"{path}: the protein's surface comes nowhere within {d} Å of ligand {ligand!r} "
            "at this probe; use a larger distance"
        )
    mesh = Mesh.from_arrays(np.asarray(patch.points, float), patch.regular_faces, where=f"{path}: {name}")
    return _part(name, mesh, stem, "pocket", xyz, polymer, scale)


# -- per-vertex colours ------------------------------------------------------------------------------------
COLOR_BY = ("bfactor", "hydrophobicity")
# Kyte & Doolittle (1982), J. Mol. Biol. 157, 105–132: the hydropathy index per amino acid, positive where
# hydrophobic; ChimeraX's kdHydrophobicity, coloured over the scale's own range −4.5 … 4.5 as ChimeraX does
KYTE_DOOLITTLE = {
    "I": 4.5, "V": 4.2, "L": 3.8, "F": 2.8, "C": 2.5, "M": 1.9, "A": 1.8, "G": -0.4, "T": -0.7, "S": -0.8,
    "W": -0.9, "Y": -1.3, "P": -1.6, "H": -3.2, "E": -3.5, "Q": -3.5, "D": -3.5, "N": -3.5, "K": -3.9, "R": -4.5,
}  # fmt: skip


def _check_color_by(path: Path, color_by) -> None:
    if color_by is not None and color_by not in COLOR_BY:
        raise LoadError(f"{path}: color_by must be one of {COLOR_BY} or None, got {color_by!r}")


def _color_scale(model, by: str) -> ColorScale:
    """The value range of a colouring: B-factors from the lowest to the highest of the model's atoms (every
    part of a file on one scale, so chains, selections and pockets compare), hydrophobicity on Kyte–Doolittle's
    fixed range."""
    if by == "hydrophobicity":
        return ColorScale(by, -4.5, 4.5)
    b = [a.b_iso for chain in model for r in chain for a in r]
    return ColorScale(by, float(min(b)), float(max(b)))


def atom_values(residues, by: str) -> np.ndarray:
    """Per atom, in the order of `residues` and their atoms: the B-factor (Å²), or the Kyte–Doolittle index
    of its residue (a modified amino acid, MSE, takes its parent's; other residues NaN, no value)."""
    import gemmi

    if by == "bfactor":
        return np.array([a.b_iso for r in residues for a in r], float)
    per_residue = []
    for r in residues:
        info = gemmi.find_tabulated_residue(r.name)
        code = info.one_letter_code.upper() if info is not None and info.is_amino_acid() else ""
        per_residue.append(KYTE_DOOLITTLE.get(code, math.nan))
    return np.repeat(np.array(per_residue, float), [len(r) for r in residues])


def _part(name: str, mesh: Mesh, stem: str, kind: str, xyz, residues, scale: ColorScale | None) -> Part:
    """The part, with per-vertex colours from the value of each vertex's nearest atom where `scale` asks for
    them and some atom has a value (a ligand has no hydrophobicity: it keeps one colour)."""
    from scipy.spatial import cKDTree

    if scale is None:
        return Part(name, mesh, stem, kind)
    values = atom_values(residues, scale.by)
    if not np.isfinite(values).any():
        return Part(name, mesh, stem, kind)
    nearest = cKDTree(xyz).query(mesh.vertices, workers=-1)[1]
    colors = scale.colors(values[nearest])
    colors.setflags(write=False)
    return Part(name, mesh, stem, kind, vertex_colors=colors, color_scale=scale)
