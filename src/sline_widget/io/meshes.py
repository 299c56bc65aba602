"""Mesh files and in-memory meshes.

trimesh reads OBJ/STL/PLY/OFF/glTF (its glTF reader keeps node names and the node tree); VTK's own readers
through pyvista read legacy VTK (including the triangle strips of the SPL atlas) and VTP; nibabel reads GIFTI.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np

from ..errors import LoadError
from ..mesh import Mesh
from . import Part, stem_of, suffix_of


def read(path: Path) -> list[Part]:
    suffix = suffix_of(path)
    reader = {".gii": _read_gifti, ".gii.gz": _read_gifti, ".vtk": _read_vtk, ".vtp": _read_vtk}.get(suffix, _read_trimesh)
    try:
        parts = reader(path)
    except LoadError:
        raise
    except Exception as e:  # each library has its own exceptions for a damaged file
        raise LoadError(f"{path}: could not read as {suffix[1:].upper()} ({type(e).__name__}: {e})") from None
    if not parts:
        raise LoadError(f"{path}: the file holds no triangles")
    return parts


def from_object(obj, name: str) -> list[Part]:
    """A trimesh.Trimesh, a pyvista.PolyData or a (vertices, faces) pair."""
    import pyvista as pv
    import trimesh

    if isinstance(obj, trimesh.Trimesh):
        return [Part(name, Mesh.from_arrays(obj.vertices, obj.faces, f"trimesh {name!r}"))]
    if isinstance(obj, trimesh.Scene):
        return _scene_parts(obj, name, "trimesh.Scene")
    if isinstance(obj, pv.DataSet):
        return [Part(name, _polydata_mesh(obj, f"pyvista {name!r}"))]
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        return [Part(name, Mesh.from_arrays(obj[0], obj[1], f"arrays {name!r}"))]
    raise LoadError(f"cannot add a {type(obj).__name__}: give a file path, a trimesh.Trimesh, "
                    "a pyvista.PolyData, or a (vertices, faces) pair")


def _read_trimesh(path: Path) -> list[Part]:
    import trimesh

    loaded = trimesh.load(str(path), process=False, force=None)
    if isinstance(loaded, trimesh.Scene):
        return _scene_parts(loaded, stem_of(path), str(path))
    if isinstance(loaded, trimesh.Trimesh):
        if len(loaded.faces) == 0:
            raise LoadError(f"{path}: the file holds no triangles (a point cloud or an empty mesh)")
        return [Part(stem_of(path), Mesh.from_arrays(loaded.vertices, loaded.faces, str(path)))]
    raise LoadError(f"{path}: holds a {type(loaded).__name__}, not a triangle mesh")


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

    with pv.VtkErrorCatcher(raise_errors=True) as caught:
        data = pv.read(str(path))
    if caught.warning_events:  # a truncated binary file is only a VTK warning, and leaves uninitialised cells
        raise LoadError(f"{path}: damaged or truncated VTK file ({caught.warning_events[0].alert.strip()})")
    if isinstance(data, pv.MultiBlock):
        data = data.combine()
    if data.n_cells == 0:
        raise LoadError(f"{path}: the file holds no cells")
    return [Part(stem_of(path), _polydata_mesh(data, str(path)))]


def _polydata_mesh(data, where: str) -> Mesh:
    import pyvista as pv

    if not isinstance(data, pv.PolyData):
        data = data.extract_surface()
    tri = data.triangulate()
    faces = tri.faces
    if len(faces) == 0:
        raise LoadError(f"{where}: holds no polygons (points or lines only)")
    return Mesh.from_arrays(np.asarray(tri.points, np.float64), faces.reshape(-1, 4)[:, 1:], where)


def _read_gifti(path: Path) -> list[Part]:
    import nibabel as nib

    raw = path.read_bytes()
    if path.name.lower().endswith(".gz"):
        raw = gzip.decompress(raw)
    image = nib.GiftiImage.from_bytes(raw)
    code = nib.nifti1.intent_codes.code
    points = [d for d in image.darrays if d.intent == code["NIFTI_INTENT_POINTSET"]]
    triangles = [d for d in image.darrays if d.intent == code["NIFTI_INTENT_TRIANGLE"]]
    if not points or not triangles:
        raise LoadError(f"{path}: holds no surface (no POINTSET and TRIANGLE arrays); "
                        "a per-vertex data file such as sulcal depth is not a mesh")
    return [Part(stem_of(path), Mesh.from_arrays(points[0].data, triangles[0].data, str(path)))]
