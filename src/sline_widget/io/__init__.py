"""Readers: every supported source becomes a list of named `Part`s with cleaned meshes.

`load(source)` dispatches on the source's type or file extension; each reader wraps whatever its library
raises into a `LoadError` that names the file, so bad input never escapes as a foreign exception.
"""

from __future__ import annotations

import bz2
import gzip
import re
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..colormaps import ColorScale
from ..errors import LoadError
from ..mesh import Mesh


@dataclass(frozen=True)
class Part:
    """One named surface of a source: a GLB node, a VTK file, a PDB chain or ligand."""

    name: str
    mesh: Mesh
    group: str | None = None
    kind: str = "surface"  # "surface", "chain", "ligand" or "pocket"
    color: tuple | None = None  # (r, g, b) in 0–1 where the source names one (a label map's colour table)
    # (n, 3) colours in 0–1, one per vertex of `mesh` (a molecule read with color_by=), and what they show
    vertex_colors: np.ndarray | None = field(default=None, compare=False)
    color_scale: ColorScale | None = None


COMPRESSIONS = (".gz", ".bz2")
# every format but GLB (a binary container) is also read gzip- or bzip2-compressed: `brain.vtk.gz`, `1hvr.pdb.bz2`
MESH_SUFFIXES = (
    ".glb",
    *(
        f"{s}{c}"
        for s in (".obj", ".stl", ".ply", ".off", ".gltf", ".vtk", ".vtp", ".gii")
        for c in ("", *COMPRESSIONS)
    ),
)
MOLECULE_SUFFIXES = tuple(f"{s}{c}" for s in (".pdb", ".ent", ".cif", ".mmcif") for c in ("", *COMPRESSIONS))
LABEL_SUFFIXES = (".nii", ".nii.gz", ".mgz", ".mgh", ".seg.nrrd", ".nrrd", ".nhdr")


# Bytes a compressed file may inflate to (a GIFTI surface of 160k vertices is ~5 MB, a ribosome's mmCIF ~50 MB):
# a small file of zeros could otherwise ask for gigabytes.
MAX_DECOMPRESSED_BYTES = 1 << 29


def library_message(e: Exception) -> str:
    """What a reading library's exception says, without the file's own text: gemmi and numpy quote the line
    or the value they could not parse, which may be anything (a patient's name in a header), so the message
    keeps its first line, drops what it quotes, and says where by line number."""
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    text = re.sub(r"^string:(\d+):\d+(?:\(\d+\))?:\s*", r"line \1: ", text)  # gemmi's position in the text
    text = re.sub(r"'[^']*'|\"[^\"]*\"", "…", text).rstrip(" :")
    return f"{type(e).__name__}: {text[:160]}" if text else type(e).__name__


def suffix_of(path: Path) -> str:
    """The format suffix, including a trailing .gz or .bz2: ``brain.gii.gz`` → ``.gii.gz``."""
    name = path.name.lower()
    for s in sorted(MESH_SUFFIXES + MOLECULE_SUFFIXES + LABEL_SUFFIXES, key=len, reverse=True):
        if name.endswith(s):
            return s
    return path.suffix.lower()


def format_of(path: Path) -> str:
    """The format suffix without its compression: ``brain.vtk.gz`` → ``.vtk``."""
    s = suffix_of(path)
    for c in COMPRESSIONS:
        if s.endswith(c) and s != c:
            return s[: -len(c)]
    return s


def compressed(path: Path) -> bool:
    return path.name.lower().endswith(COMPRESSIONS)


def stem_of(path: Path) -> str:
    """The file name without its format suffix: ``1hvr.pdb.gz`` → ``1hvr``."""
    s = suffix_of(path)
    return path.name[: -len(s)] if s and path.name.lower().endswith(s) else path.stem


def read_bytes(path: Path) -> bytes:
    """The file's bytes, decompressed when its name ends in .gz or .bz2, refusing more than
    `MAX_DECOMPRESSED_BYTES` (a small file of zeros can inflate to gigabytes).

    Python's own gzip and bz2, not a reader's: they refuse a truncated stream instead of handing on the part
    they got.
    """
    name = path.name.lower()
    opener = gzip.open if name.endswith(".gz") else bz2.open if name.endswith(".bz2") else None
    try:
        if opener is None:
            return path.read_bytes()
        with opener(path, "rb") as fh:
            data = fh.read(MAX_DECOMPRESSED_BYTES + 1)
    except (OSError, EOFError, ValueError, zlib.error) as e:  # bz2 says ValueError for a cut stream
        raise LoadError(f"{path}: cannot be read ({library_message(e)})") from None
    if len(data) > MAX_DECOMPRESSED_BYTES:
        raise LoadError(
            f"{path}: inflates to more than {MAX_DECOMPRESSED_BYTES / 2**20:g} MiB (MAX_DECOMPRESSED_BYTES); not read"
        )
    return data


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
            known = " ".join(s for s in MESH_SUFFIXES + MOLECULE_SUFFIXES if not s.endswith(COMPRESSIONS))
            raise LoadError(
                f"{path}: unknown file type {suffix or '(no extension)'!r}; supported: {known} "
                f"(all but .glb also as .gz or .bz2), and label maps: {' '.join(LABEL_SUFFIXES)}"
            )
    elif labels.is_label_source(source):
        parts = labels.read(source, **options)
    else:
        if options:
            raise LoadError(f"options {sorted(options)} apply to molecule files only, not to a {type(source).__name__}")
        parts = meshes.from_object(source, name or "structure")
    if name is not None and len(parts) == 1:
        parts = [replace(parts[0], name=name)]
    return parts


def outline(path, **options) -> list[tuple[str, str | None, str]]:
    """(name, group, what) of each part `load(path)` gives; molecules are parsed but not surfaced."""
    from . import molecules

    path = Path(path).expanduser()
    if path.is_file() and suffix_of(path) in MOLECULE_SUFFIXES:
        return molecules.outline(path, **options)
    return [(p.name, p.group, f"{len(p.mesh.faces)} faces") for p in load(path, **options)]
