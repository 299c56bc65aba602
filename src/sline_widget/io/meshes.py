"""Mesh files and in-memory meshes.

trimesh reads OBJ/STL/PLY/OFF/glTF (its glTF reader keeps node names and the node tree); VTK's own readers
through pyvista read legacy VTK (including the triangle strips of the SPL atlas) and VTP; nibabel reads GIFTI.
Each also reads its format gzip- or bzip2-compressed, decompressed here first.
"""

from __future__ import annotations

import io
import json
import re
import tempfile
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..mesh import Mesh
from . import Part, compressed, format_of, library_message, read_bytes, stem_of, suffix_of


def read(path: Path) -> list[Part]:
    suffix = suffix_of(path)
    reader = {".gii": _read_gifti, ".vtk": _read_vtk, ".vtp": _read_vtk}.get(format_of(path), _read_trimesh)
    try:
        parts = reader(path)
    except LoadError:
        raise
    except Exception as e:  # each library has its own exceptions for a damaged file
        raise LoadError(f"{path}: could not read as {suffix[1:].upper()} ({library_message(e)})") from None
    if not parts:
        raise LoadError(f"{path}: the file holds no triangles")
    return parts


def from_object(obj, name: str) -> list[Part]:
    """A sline_widget.Mesh (already clean), a trimesh.Trimesh, a pyvista.PolyData or a (vertices, faces) pair."""
    import pyvista as pv
    import trimesh

    if isinstance(obj, Mesh):
        return [Part(name, obj)]
    if isinstance(obj, trimesh.Trimesh):
        return [Part(name, Mesh.from_arrays(obj.vertices, obj.faces, f"trimesh {name!r}"))]
    if isinstance(obj, trimesh.Scene):
        return _scene_parts(obj, name, "trimesh.Scene")
    if isinstance(obj, pv.DataSet):
        return [Part(name, _polydata_mesh(obj, f"pyvista {name!r}"))]
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        return [Part(name, Mesh.from_arrays(obj[0], obj[1], f"arrays {name!r}"))]
    raise LoadError(
        f"cannot add a {type(obj).__name__}: give a file path, a sline_widget.Mesh, "
        "a trimesh.Trimesh, a pyvista.PolyData, or a (vertices, faces) pair"
    )


def _read_trimesh(path: Path) -> list[Part]:
    import trimesh

    check = {".gltf": _check_gltf, ".stl": _check_stl, ".ply": _check_ply, ".off": _check_off, ".obj": _check_obj}.get(
        format_of(path)
    )
    data = read_bytes(path) if check is not None or compressed(path) else b""
    if check is not None:
        check(path, data)
    if compressed(path):
        # a glTF's buffers and textures are still found beside the file
        loaded = trimesh.load(
            io.BytesIO(data),
            file_type=format_of(path)[1:],
            process=False,
            force=None,
            resolver=trimesh.resolvers.FilePathResolver(str(path)),
        )
    else:
        loaded = trimesh.load(str(path), process=False, force=None)
    if isinstance(loaded, trimesh.Scene):
        return _scene_parts(loaded, stem_of(path), str(path))
    if isinstance(loaded, trimesh.Trimesh):
        if len(loaded.faces) == 0:
            raise LoadError(f"{path}: the file holds no triangles (a point cloud or an empty mesh)")
        return [Part(stem_of(path), Mesh.from_arrays(loaded.vertices, loaded.faces, str(path)))]
    raise LoadError(f"{path}: holds a {type(loaded).__name__}, not a triangle mesh")


def _check_gltf(path: Path, raw: bytes) -> None:
    """A .gltf is JSON; trimesh reports one that is not as a missing 'model.gltf'."""
    try:
        json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise LoadError(f"{path}: not a glTF file: not valid JSON ({e})") from None
    except RecursionError:
        raise LoadError(f"{path}: not a glTF file: its JSON is nested too deeply") from None


def _check_stl(path: Path, raw: bytes) -> None:
    """Binary STL is an 80-byte header, a triangle count and 50 bytes per triangle; ASCII STL is `solid`,
    facets and `endsolid`. trimesh reads anything else as an empty scene."""
    if len(raw) >= 84:
        declared = int.from_bytes(raw[80:84], "little")
        if len(raw) == 84 + 50 * declared:
            return
    head = raw[:1024].lstrip()
    if head[:5].lower() == b"solid" and b"\0" not in head:
        facets = len(re.findall(rb"(?im)^\s*facet\s", raw))
        complete = len(re.findall(rb"(?im)^\s*endfacet\b", raw))
        if not raw.rstrip().split(b"\n")[-1].lstrip().lower().startswith(b"endsolid"):
            raise LoadError(
                f"{path}: ASCII STL ends early: {complete} complete facets of {facets} begun, and no 'endsolid' line"
            )
        if complete != facets:
            raise LoadError(f"{path}: damaged ASCII STL: {facets} facets begun but {complete} ended")
        return
    if len(raw) < 84:
        raise LoadError(
            f"{path}: not an STL file: {len(raw)} bytes, too short for a binary STL's 84-byte "
            "header, and no ASCII 'solid' line"
        )
    if len(raw) > 84 + 50 * declared:
        return  # trailing bytes after the triangles: trimesh reads the declared ones
    raise LoadError(
        f"{path}: binary STL ends early: its header declares {declared} triangles "
        f"({84 + 50 * declared} bytes) but the file has {len(raw)} bytes, "
        f"{max(len(raw) - 84, 0) // 50} triangles"
    )


# Text formats that end early still parse: trimesh reads the records that are there. PLY and OFF declare their
# counts in the header; OBJ declares none, so only a last record cut in the middle shows.


def _records(body: bytes, comment: bytes | None = None) -> list[bytes]:
    lines = (line.strip() for line in body.split(b"\n"))
    return [line for line in lines if line and not (comment and line.startswith(comment))]


def _counted(path: Path, kind: str, declared: dict[str, int], lines: list[bytes], list_at: dict[str, int]):
    """Elements with `declared` counts, one per line in that order, are all in `lines`, the last one whole.
    `list_at[element]`: the token holding the length of its list (0 for a face "3 1 2 3")."""
    found, rest = {}, len(lines)
    for element, n in declared.items():
        found[element] = min(n, rest)
        rest -= found[element]
    filled = [e for e, n in declared.items() if n]
    if found == declared and filled:
        last, end = filled[-1], sum(declared.values())
        tokens, first = lines[end - 1].split(), lines[end - declared[last]].split()
        at = list_at.get(last)
        if at is None:
            whole = len(tokens) >= len(first)
        else:
            whole = len(tokens) > at and tokens[at].isdigit() and len(tokens) >= at + 1 + int(tokens[at])
        found[last] -= not whole
    if found != declared:
        said = " and ".join(f"{n} {e}" for e, n in declared.items())
        got = " and ".join(f"{found[e]} {e}" for e in declared)
        raise LoadError(f"{path}: {kind} ends early: its header declares {said}, but the file holds {got}")


def _check_ply(path: Path, raw: bytes) -> None:
    """An ASCII PLY holds the elements its header declares (binary PLY: trimesh checks the length)."""
    end = raw.find(b"end_header")
    header = raw[:end].decode("ascii", "replace").splitlines() if end >= 0 else []
    if not header or not any(line.split()[:2] == ["format", "ascii"] for line in header if line.strip()):
        return
    declared: dict[str, int] = {}
    list_at: dict[str, int] = {}
    element, scalars = None, 0
    for line in header:
        words = line.split()
        if words[:1] == ["element"] and len(words) == 3 and words[2].isdigit():
            element, scalars = ("vertices" if words[1] == "vertex" else "faces" if words[1] == "face" else words[1]), 0
            declared[element] = int(words[2])
        elif words[:1] == ["property"] and element is not None:
            if words[1:2] == ["list"]:
                list_at.setdefault(element, scalars)
            scalars += 1
    body = raw[raw.index(b"\n", end) + 1 :] if b"\n" in raw[end:] else b""
    _counted(path, "ASCII PLY", declared, _records(body, b"comment"), list_at)


def _check_off(path: Path, raw: bytes) -> None:
    """An OFF holds the vertices and faces its count line declares."""
    lines = _records(raw, b"#")
    if not lines or (not lines[0].upper().endswith(b"OFF") and not lines[0].upper().startswith(b"OFF")):
        return  # trimesh reports a missing header
    words = lines[0].split()
    counts, rest = (
        (words[1:4], lines[1:]) if len(words) > 1 else (lines[1].split()[:3] if len(lines) > 1 else [], lines[2:])
    )
    if len(counts) < 2 or not all(c.isdigit() for c in counts[:2]):
        return
    declared = {"vertices": int(counts[0]), "faces": int(counts[1])}
    _counted(path, "OFF", declared, rest, {"faces": 0})


def _check_obj(path: Path, raw: bytes) -> None:
    """OBJ declares no counts: a last vertex or face cut short (no line break after it) is all that shows."""
    if raw.endswith(b"\n") or not raw.strip():
        return
    last = raw.rsplit(b"\n", 1)[-1].split()
    kind, values = (last[0], last[1:]) if last else (b"", [])
    cut = (kind == b"v" and len(values) < 3) or (
        kind == b"f"
        and (len(values) < 3 or values[-1].count(b"/") != values[0].count(b"/") or values[-1].endswith(b"/"))
    )
    if cut:
        raise LoadError(
            f"{path}: OBJ ends early: its last line, {kind.decode('ascii', 'replace')!r} with "
            f"{len(values)} values, is cut short"
        )


def _scene_parts(scene, stem: str, where: str) -> list[Part]:
    """One part per node that carries triangles, named by the node, grouped by the file stem and parents."""
    import trimesh

    graph = scene.graph
    parents = {child: parent for parent, child, *_ in graph.to_edgelist()}
    parts, seen = [], set()
    for node in graph.nodes_geometry:
        transform, geometry_name = graph[node]
        geometry = scene.geometry.get(geometry_name)
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        v = trimesh.transform_points(np.asarray(geometry.vertices, np.float64), transform)
        chain, p = [], parents.get(node)
        while p is not None and p != graph.base_frame:
            chain.append(str(p))
            p = parents.get(p)
        group = "/".join([stem] + [c for c in reversed(chain) if c.lower() != stem.lower()])
        name = str(node)
        while name in seen:
            name += "_"
        seen.add(name)
        parts.append(Part(name, Mesh.from_arrays(v, geometry.faces, f"{where} node {node!r}"), group))
    return parts


def _read_vtk(path: Path) -> list[Part]:
    import pyvista as pv

    raw = read_bytes(path) if compressed(path) or format_of(path) == ".vtk" else b""
    if format_of(path) == ".vtk":
        _check_legacy_cells(path, raw)
    with tempfile.TemporaryDirectory() as folder:
        plain = path
        if compressed(path):  # VTK's readers take a file name
            plain = Path(folder) / f"{stem_of(path)}{format_of(path)}"
            plain.write_bytes(raw)
        with pv.VtkErrorCatcher(raise_errors=True) as caught:
            data = pv.read(str(plain))
    if caught.warning_events:  # a truncated binary file is only a VTK warning, and leaves uninitialised cells
        raise LoadError(f"{path}: damaged or truncated VTK file ({caught.warning_events[0].alert.strip()})")
    if isinstance(data, pv.MultiBlock):
        data = data.combine()
    if data.n_cells == 0:
        raise LoadError(f"{path}: the file holds no cells")
    return [Part(stem_of(path), _polydata_mesh(data, str(path)))]


_LEGACY_CELLS = re.compile(rb"\n(VERTICES|LINES|POLYGONS|TRIANGLE_STRIPS|CELLS)[ \t]+(\d+)[ \t]+(\d+)[ \t]*\r?\n")


def _check_legacy_cells(path: Path, raw: bytes) -> None:
    """VTK's legacy (< 5.0) reader trusts each cell's point count and reads past its buffer on a bad one
    (a segfault), so walk the counts first. Version 5 files store offsets, checked by `_check_cells`."""
    head = raw[:512].split(b"\n", 4)
    if len(head) < 4 or not head[0].startswith(b"# vtk DataFile Version"):
        return  # VTK itself reports a bad header
    try:
        if float(head[0].split()[-1]) >= 5:
            return
    except ValueError:
        return
    binary = head[2].strip().upper() == b"BINARY"
    for m in _LEGACY_CELLS.finditer(raw):
        n, size = int(m[2]), int(m[3])
        if binary:
            ints = np.frombuffer(raw, ">i4", count=min(size, (len(raw) - m.end()) // 4), offset=m.end())
        else:
            try:
                ints = np.array(raw[m.end() :].split(maxsplit=size)[:size]).astype(np.int64)
            except ValueError:
                continue  # not numbers: VTK reports it
        first = int(ints[0]) if len(ints) else 0
        ok = len(ints) == size and first >= 0
        if ok and size and size == n * (first + 1) and np.all(ints[:: first + 1] == first):
            continue  # all cells of one size (the usual case), checked without a loop
        i = k = 0
        while ok and k < n and i < size:
            ok = ints[i] >= 0
            i, k = i + 1 + int(ints[i]), k + 1
        if not (ok and k == n and i == size):
            raise LoadError(
                f"{path}: damaged VTK file: the {m[1].decode()} list does not match its "
                f"declared {n} cells and {size} numbers"
            )


def _check_cells(data, where: str) -> None:
    """Offsets and point indices of every cell list in range, before a VTK filter trusts them."""
    import pyvista as pv
    from vtkmodules.util.numpy_support import vtk_to_numpy

    if isinstance(data, pv.PolyData):
        lists = [data.GetVerts(), data.GetLines(), data.GetPolys(), data.GetStrips()]
    elif isinstance(data, pv.UnstructuredGrid):
        lists = [data.GetCells()]
    else:
        return
    for cells in lists:
        if cells is None or cells.GetOffsetsArray() is None:
            continue
        off = vtk_to_numpy(cells.GetOffsetsArray())
        conn = vtk_to_numpy(cells.GetConnectivityArray())
        if len(off) == 0:
            continue
        if (
            off[0] != 0
            or off[-1] != len(conn)
            or np.any(np.diff(off) < 0)
            or (len(conn) and (conn.min() < 0 or conn.max() >= data.n_points))
        ):
            raise LoadError(
                f"{where}: damaged cell list: offsets or point indices out of range ({data.n_points} points)"
            )


def _polydata_mesh(data, where: str) -> Mesh:
    import pyvista as pv
    from vtkmodules.util.numpy_support import vtk_to_numpy

    _check_cells(data, where)
    if not isinstance(data, pv.PolyData):
        data = data.extract_surface()
    tri = data.triangulate()
    off = vtk_to_numpy(tri.GetPolys().GetOffsetsArray())
    conn = vtk_to_numpy(tri.GetPolys().GetConnectivityArray())
    starts = off[:-1][np.diff(off) == 3]  # a polygon of < 3 points stays as it is: skip it, not the file
    if len(starts) == 0:
        raise LoadError(f"{where}: holds no polygons (points or lines only)")
    faces = conn[starts[:, None] + np.arange(3)]
    return Mesh.from_arrays(np.asarray(tri.points, np.float64), faces, where)


def _read_gifti(path: Path) -> list[Part]:
    import nibabel as nib

    image = nib.GiftiImage.from_bytes(read_bytes(path))
    code = nib.nifti1.intent_codes.code
    points = [d for d in image.darrays if d.intent == code["NIFTI_INTENT_POINTSET"]]
    triangles = [d for d in image.darrays if d.intent == code["NIFTI_INTENT_TRIANGLE"]]
    if not points or not triangles:
        raise LoadError(
            f"{path}: holds no surface (no POINTSET and TRIANGLE arrays); "
            "a per-vertex data file such as sulcal depth is not a mesh"
        )
    return [Part(stem_of(path), Mesh.from_arrays(points[0].data, triangles[0].data, str(path)))]
