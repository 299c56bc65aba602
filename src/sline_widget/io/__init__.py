"""Readers: every supported source becomes a list of named `Part`s with cleaned meshes.

`load(source)` dispatches on the source's type or file extension; each reader wraps whatever its library
raises into a `LoadError` that names the file, so bad input never escapes as a foreign exception.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import LoadError
from ..mesh import Mesh


@dataclass(frozen=True)
class Part:
    """One named surface of a source: a GLB node, a VTK file, a PDB chain or ligand."""

    name: str
    mesh: Mesh
    group: str | None = None
    kind: str = "surface"  # "surface", "chain" or "ligand"
    color: tuple | None = None  # (r, g, b) in 0–1 where the source names one (a label map's colour table)


MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".vtk", ".vtp", ".gii", ".gii.gz")
MOLECULE_SUFFIXES = (".pdb", ".pdb.gz", ".ent", ".ent.gz", ".cif", ".cif.gz", ".mmcif", ".mmcif.gz")
LABEL_SUFFIXES = (".nii", ".nii.gz", ".mgz", ".mgh", ".seg.nrrd", ".nrrd", ".nhdr")


def suffix_of(path: Path) -> str:
    """The format suffix, including a trailing .gz: ``brain.gii.gz`` → ``.gii.gz``."""
    name = path.name.lower()
    for s in sorted(MESH_SUFFIXES + MOLECULE_SUFFIXES + LABEL_SUFFIXES, key=len, reverse=True):
        if name.endswith(s):
            return s
    return path.suffix.lower()


def stem_of(path: Path) -> str:
    """The file name without its format suffix: ``1hvr.pdb.gz`` → ``1hvr``."""
    s = suffix_of(path)
    return path.name[: -len(s)] if s and path.name.lower().endswith(s) else path.stem


def load(source, name: str | None = None, **options) -> list[Part]:
    """Read `source` (a path, a trimesh.Trimesh, a pyvista.PolyData, a (vertices, faces) pair, or a label map:
    a 3D array or a nibabel image)."""
    from . import labels, meshes, molecules

    if isinstance(source, (str, Path)):
        path = Path(source).expanduser()
        if not path.exists():
            raise LoadError(f"{path}: no such file")
        if path.is_dir():
            raise LoadError(f"{path}: is a folder; give the mesh or structure files inside it")
        suffix = suffix_of(path)
        if suffix in MOLECULE_SUFFIXES:
            selecting = any(k in options for k in molecules.SELECT_OPTIONS)
            parts = (molecules.read_selected if selecting else molecules.read)(path, **options)
        elif suffix in LABEL_SUFFIXES:
            parts = labels.read(path, **options)
        elif suffix in MESH_SUFFIXES:
            table = options.pop("table", None)
            if options:
                raise LoadError(f"{path}: options {sorted(options)} apply to molecules and label maps only")
            parts = meshes.read(path)
            if table is not None:
                parts = labels.named_by_table(path, parts, table)
        else:
            known = " ".join(MESH_SUFFIXES + MOLECULE_SUFFIXES + LABEL_SUFFIXES)
            raise LoadError(f"{path}: unknown file type {suffix or '(no extension)'!r}; supported: {known}")
    elif labels.is_label_source(source):
        parts = labels.read(source, **options)
    else:
        parts = meshes.from_object(source, name or "structure")
    if name is not None and len(parts) == 1:
        parts = [Part(name, parts[0].mesh, parts[0].group, parts[0].kind, parts[0].color)]
    return parts
