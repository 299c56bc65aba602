"""Readers: every supported source becomes a list of named `Part`s with cleaned meshes.

`load(source)` dispatches on the source's type or file extension; each reader wraps whatever its library
raises into a `LoadError` that names the file, so bad input never escapes as a foreign exception.
"""

from __future__ import annotations

import re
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


MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".vtk", ".vtp", ".gii", ".gii.gz")
MOLECULE_SUFFIXES = (".pdb", ".pdb.gz", ".ent", ".ent.gz", ".cif", ".cif.gz", ".mmcif", ".mmcif.gz")


# Bytes a compressed file may inflate to (a GIFTI surface of 160k vertices is ~5 MB, a ribosome's mmCIF ~50 MB):
# a small file of zeros could otherwise ask for gigabytes.
MAX_DECOMPRESSED_BYTES = 1 << 29


def read_maybe_gzip(path: Path) -> bytes:
    """The file's bytes, inflated if it ends in .gz, refusing more than `MAX_DECOMPRESSED_BYTES`. Python's
    gzip, not a library's own: it refuses a truncated stream instead of returning the part it got."""
    import gzip
    import zlib

    try:
        if not path.name.lower().endswith(".gz"):
            return path.read_bytes()
        with gzip.open(path, "rb") as fh:
            data = fh.read(MAX_DECOMPRESSED_BYTES + 1)
    except (OSError, EOFError, zlib.error) as e:
        raise LoadError(f"{path}: cannot be read ({library_message(e)})") from None
    if len(data) > MAX_DECOMPRESSED_BYTES:
        raise LoadError(f"{path}: inflates to more than {MAX_DECOMPRESSED_BYTES / 2 ** 20:g} MiB "
                        "(MAX_DECOMPRESSED_BYTES); not read")
    return data


def library_message(e: Exception) -> str:
    """What a reading library's exception says, without the file's own text: gemmi and numpy quote the line
    or the value they could not parse, which may be anything (a patient's name in a header), so the message
    keeps its first line, drops what it quotes, and says where by line number."""
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    text = re.sub(r"^string:(\d+):\d+(?:\(\d+\))?:\s*", r"line \1: ", text)  # gemmi's position in the text
    text = re.sub(r"'[^']*'|\"[^\"]*\"", "…", text).rstrip(" :")
    return f"{type(e).__name__}: {text[:160]}" if text else type(e).__name__


def suffix_of(path: Path) -> str:
    """The format suffix, including a trailing .gz: ``brain.gii.gz`` → ``.gii.gz``."""
    name = path.name.lower()
    for s in sorted(MESH_SUFFIXES + MOLECULE_SUFFIXES, key=len, reverse=True):
        if name.endswith(s):
            return s
    return path.suffix.lower()


def stem_of(path: Path) -> str:
    """The file name without its format suffix: ``1hvr.pdb.gz`` → ``1hvr``."""
    s = suffix_of(path)
    return path.name[: -len(s)] if s and path.name.lower().endswith(s) else path.stem


def load(source, name: str | None = None, **options) -> list[Part]:
    """Read `source` (a path, a trimesh.Trimesh, a pyvista.PolyData, or a (vertices, faces) pair)."""
    from . import meshes, molecules

    if isinstance(source, (str, Path)):
        path = Path(source).expanduser()
        if not path.exists():
            raise LoadError(f"{path}: no such file")
        if path.is_dir():
            raise LoadError(f"{path}: is a folder; give the mesh or structure files inside it")
        suffix = suffix_of(path)
        if suffix in MOLECULE_SUFFIXES:
            parts = molecules.read(path, **options)
        elif suffix in MESH_SUFFIXES:
            if options:
                raise LoadError(f"{path}: options {sorted(options)} apply to molecules only")
            parts = meshes.read(path)
        else:
            known = " ".join(MESH_SUFFIXES + MOLECULE_SUFFIXES)
            raise LoadError(f"{path}: unknown file type {suffix or '(no extension)'!r}; supported: {known}")
    else:
        if options:
            raise LoadError(f"options {sorted(options)} apply to molecule files only, not to a "
                            f"{type(source).__name__}")
        parts = meshes.from_object(source, name or "structure")
    if name is not None and len(parts) == 1:
        parts = [Part(name, parts[0].mesh, parts[0].group, parts[0].kind)]
    return parts
