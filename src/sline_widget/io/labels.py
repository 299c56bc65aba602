"""Label maps (segmentations, atlases) → one smooth closed surface per label, in world millimetres (RAS).

Sources: NIfTI and FreeSurfer MGH/MGZ through nibabel (their affines map voxels to RAS), NRRD through pynrrd
(3D Slicer's format, LPS as a rule: converted to RAS), a nibabel image, or a numpy array indexed ``[i, j, k]``
with an affine mapping ``(i, j, k, 1)`` to world millimetres, or just the voxel spacing.

Surfaces are what 3D Slicer makes of a segmentation: VTK's surface nets (vtkSurfaceNets3D, through pyvista)
without its own smoothing, which encloses the labelled voxels exactly, then VTK's windowed-sinc smoothing
(``smooth_taubin``) with Slicer's pass band ``10 ** (-4 * smoothing)``. Windowed sinc is a low-pass filter that
does not shrink: the smoothed surface keeps the voxels' volume within a fraction of a percent once a structure
is a few voxels across, where surface nets' built-in Laplacian smoothing loses 8 % of a 10-voxel sphere.
Each label is surfaced alone within its own bounding box, so every surface is closed and the work per label
is that of its box, not of the whole volume.

Names and colours come from a dict, a FreeSurfer colour LUT, a 3D Slicer colour table (.ctbl / .txt / .csv),
a tab- or comma-separated table with a value, a name and a colour column (the SPL atlas's), or the segment
fields of a Slicer ``.seg.nrrd``.
"""

from __future__ import annotations

import csv
import io as _io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LoadError
from ..mesh import Mesh
from ..progress import progress
from . import Part, stem_of

# NRRD's anatomical spaces → the signs that take them to RAS
_SPACES = {
    "right-anterior-superior": (1, 1, 1),
    "ras": (1, 1, 1),
    "left-anterior-superior": (-1, 1, 1),
    "las": (-1, 1, 1),
    "left-posterior-superior": (-1, -1, 1),
    "lps": (-1, -1, 1),
}
_MAX_LABEL_FOR_BOXES = 1 << 20  # find_objects lists every value up to the largest; beyond this, np.unique
_SMOOTHING_ITERATIONS = 20  # Slicer's


def is_label_source(source) -> bool:
    """A 3D array or a nibabel image (anything with an affine and voxel data)."""
    if isinstance(source, np.ndarray):
        return source.ndim == 3
    return hasattr(source, "affine") and hasattr(source, "dataobj")


def read(
    source,
    affine=None,
    spacing=None,
    names=None,
    table=None,
    labels=None,
    space="RAS",
    smoothing: float = 0.5,
    fill_cavities: bool = True,
    where: str | None = None,
    **unknown,
) -> list[Part]:
    """One part per label of a label map, named and coloured from `names` / `table`.

    affine : (4, 4) voxel (i, j, k, 1) → world mm, for an array (files carry their own)
    spacing : voxel size in mm, one number or three, for an array instead of an affine
    space : "RAS" or "LPS" (or "LAS"): the world frame of an array's affine; the surfaces are always in RAS
    names : {value: name}; overrides the table's names
    table : path of a FreeSurfer LUT, a Slicer colour table or a value/name/colour TSV/CSV
    labels : the values (or names) to surface; default every non-zero value in the volume
    smoothing : 0 (voxel staircase) … 1 (smoothest), Slicer's smoothing factor
    fill_cavities : surface a label without the holes inside it (where other labels lie within it, as organs
        within a body label), so it is one outer shell; False keeps an inner shell around each cavity
    """
    if unknown:
        raise LoadError(
            f"{_describe(source, where)}: unknown option(s) {sorted(unknown)}; label maps take "
            "affine, spacing, space, names, table, labels, smoothing, fill_cavities"
        )
    volume, matrix, header_table, stem, where = _volume(source, affine, spacing, space, where)
    ras = _checked_affine(matrix, where)
    try:
        smoothing = float(smoothing)
    except (TypeError, ValueError):
        smoothing = math.nan
    if not 0.0 <= smoothing <= 1.0:
        raise LoadError(f"{where}: smoothing must be in [0, 1], got {smoothing!r}")

    entries = dict(header_table)
    if table is not None:
        entries = read_table(table)
    if names is not None:
        if not isinstance(names, dict):
            raise LoadError(f"{where}: names must be a dict {{value: name}}, got {type(names).__name__}")
        for value, name in names.items():
            v = _label_value(value, f"{where}: names key")
            entries[v] = (str(name), entries.get(v, (None, None))[1])
    named = table is not None or names is not None or bool(header_table)

    boxes = _label_boxes(volume, where)
    if not boxes:
        raise LoadError(f"{where}: holds no labels (every voxel is 0, the background)")
    chosen = _chosen(labels, boxes, entries, where)
    absent = [v for v in chosen if v not in entries] if named else []
    if absent:
        origin = (
            f"the table {Path(table).name}"
            if table is not None
            else "the file's segment table"
            if header_table
            else "names"
        )
        raise LoadError(
            f"{where}: label value(s) {absent[:10]}{' …' if len(absent) > 10 else ''} are not in "
            f"{origin}; name them with names={{value: name}} or pick labels=[...]"
        )

    pass_band = 10.0 ** (-4.0 * smoothing)
    parts, taken = [], set()
    for value in progress(chosen, desc=f"surfacing {len(chosen)} labels of {stem}", total=len(chosen)):
        name, color = entries.get(value, (None, None))
        name = name or f"{stem}_{value}"
        unique, k = name, 2
        while unique in taken:  # tables may give two values one name (left / right of a symmetric atlas)
            unique, k = f"{name}_{k}", k + 1
        taken.add(unique)
        vertices, faces = _surface(volume, value, boxes[value], smoothing > 0, pass_band, bool(fill_cavities))
        vertices = vertices @ ras[:3, :3].T + ras[:3, 3]
        mesh = Mesh.from_arrays(vertices, faces, where=f"{where}: label {value} ({unique})")
        parts.append(Part(unique, mesh, stem, "surface", color))
    return parts


# -- volume and affine -------------------------------------------------------------------------------------
def _describe(source, where) -> str:
    if where:
        return where
    if isinstance(source, (str, Path)):
        return str(source)
    return f"label map {type(source).__name__}"


def _volume(source, affine, spacing, space, where):
    """(integer volume, 4 × 4 affine to RAS, {value: (name, rgb)} from the header, stem, where)."""
    header_table: dict = {}
    if isinstance(source, (str, Path)):
        path = Path(source).expanduser()
        where = where or str(path)
        if affine is not None or spacing is not None:
            raise LoadError(f"{where}: the file carries its own affine; affine= and spacing= are for arrays")
        stem = stem_of(path)
        name = path.name.lower()
        try:
            if name.endswith((".nrrd", ".nhdr")):
                data, matrix, header_table = _read_nrrd(path, where)
            else:
                import nibabel as nib

                image: Any = nib.load(str(path))  # a spatial image, which nibabel's hints do not say
                data, matrix = np.asanyarray(image.dataobj), np.asarray(image.affine, float)
        except LoadError:
            raise
        except Exception as e:  # nibabel and pynrrd each raise their own errors for a damaged file
            raise LoadError(f"{where}: could not read as a label map ({type(e).__name__}: {e})") from None
    elif is_label_source(source) and not isinstance(source, np.ndarray):  # a nibabel image
        where = where or f"label map {type(source).__name__}"
        if affine is not None or spacing is not None:
            raise LoadError(f"{where}: the image carries its own affine; affine= and spacing= are for arrays")
        data, matrix, stem = np.asanyarray(source.dataobj), np.asarray(source.affine, float), "labels"
    elif isinstance(source, np.ndarray):
        where = where or f"label map array {source.shape}"
        data, stem = source, "labels"
        matrix = _array_affine(affine, spacing, space, where)
    else:
        raise LoadError(
            f"cannot read a {type(source).__name__} as a label map: give a .nii/.nii.gz/.mgz/.nrrd "
            "path, a nibabel image or a 3D numpy array"
        )
    data = np.asarray(data)
    if data.ndim > 3:  # trailing singleton axes (time, component) of a 3D map
        data = data.reshape(data.shape[:3] + (-1,))[..., 0] if math.prod(data.shape[3:]) == 1 else data
    if data.ndim != 3:
        raise LoadError(f"{where}: a label map must be 3D, got shape {data.shape}")
    return _integer_labels(data, where), matrix, header_table, stem, where


def _array_affine(affine, spacing, space, where) -> np.ndarray:
    if affine is not None and spacing is not None:
        raise LoadError(f"{where}: give affine= or spacing=, not both")
    if affine is not None:
        try:
            matrix = np.array(affine, float)
        except (TypeError, ValueError):
            raise LoadError(f"{where}: affine {affine!r} is not a 4 × 4 matrix of numbers") from None
        if matrix.shape == (3, 4):
            matrix = np.vstack([matrix, [0, 0, 0, 1]])
        if matrix.shape != (4, 4):
            raise LoadError(f"{where}: affine must be 4 × 4 (or 3 × 4), got shape {matrix.shape}")
    else:
        try:
            steps = np.broadcast_to(np.asarray(1.0 if spacing is None else spacing, float), (3,))
        except (TypeError, ValueError):
            steps = np.full(3, np.nan)
        if not np.all(np.isfinite(steps)) or np.any(steps <= 0):
            raise LoadError(f"{where}: spacing must be one positive number or three, got {spacing!r}")
        matrix = np.diag([*steps, 1.0])
    key = str(space).lower()
    if key not in _SPACES:
        raise LoadError(f"{where}: space must be 'RAS', 'LPS' or 'LAS', got {space!r}")
    return np.diag([*_SPACES[key], 1.0]) @ matrix


def _checked_affine(matrix: np.ndarray, where: str) -> np.ndarray:
    if not np.all(np.isfinite(matrix)) or not np.allclose(matrix[3], [0, 0, 0, 1]):
        raise LoadError(f"{where}: the affine must be finite with a last row 0 0 0 1, got\n{matrix}")
    linear = matrix[:3, :3]
    scale = np.abs(linear).max()
    if scale == 0 or abs(np.linalg.det(linear)) <= 1e-9 * scale**3:
        raise LoadError(
            f"{where}: the affine is not invertible (determinant {np.linalg.det(linear):.3g}): "
            f"it maps the voxel grid onto a plane or a line\n{matrix}"
        )
    return matrix


def _integer_labels(data: np.ndarray, where: str) -> np.ndarray:
    if data.dtype.kind in "iu":
        if data.dtype.kind == "i" and data.size and data.min() < 0:
            raise LoadError(f"{where}: holds negative value {int(data.min())}; label values must be >= 0")
        return data
    if data.dtype.kind == "b":
        return data.astype(np.uint8)
    if data.dtype.kind != "f":
        raise LoadError(f"{where}: holds {data.dtype} values, not integer labels")
    bad = ~np.isfinite(data) | (data != np.round(data)) | (data < 0)
    if bad.any():
        raise LoadError(
            f"{where}: holds value {data[bad].flat[0].item()!r}, not a label (labels are integers >= 0): "
            "is this an intensity image rather than a segmentation?"
        )
    top = data.max() if data.size else 0
    return data.astype(np.uint8 if top < 256 else np.uint16 if top < 65536 else np.uint32)


def _read_nrrd(path: Path, where: str):
    import nrrd

    data, header = nrrd.read(str(path), index_order="F")
    if data.ndim == 4 and data.shape[0] == 1:
        data = data[0]
    spatial = [
        i for i, k in enumerate(header.get("kinds", ["domain"] * data.ndim)) if str(k).lower() in ("domain", "space")
    ]
    if data.ndim != 3 or len(spatial) != 3:
        raise LoadError(
            f"{where}: a label map must have three spatial axes, got shape {data.shape} "
            f"(kinds {header.get('kinds')}); a layered Slicer segmentation must be exported "
            "as a label map first"
        )
    if "space directions" in header:
        directions = np.asarray(header["space directions"], float)
        directions = directions[[i for i in range(len(directions)) if np.all(np.isfinite(directions[i]))]]
        linear = directions.T  # row i of 'space directions' is the world step along axis i
        origin = np.asarray(header.get("space origin", np.zeros(3)), float)
    else:
        s = np.asarray(header.get("spacings", [1.0, 1.0, 1.0]), float)
        linear, origin = np.diag(np.where(np.isfinite(s), s, 1.0)), np.zeros(3)
    if linear.shape != (3, 3) or origin.shape != (3,):
        raise LoadError(
            f"{where}: space directions {header.get('space directions')} / origin "
            f"{header.get('space origin')} do not describe a 3D grid"
        )
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = linear, origin
    space = header.get("space")
    if space is not None:
        key = str(space).lower()
        if key not in _SPACES:
            raise LoadError(
                f"{where}: space {space!r} is not an anatomical frame this reader knows "
                f"({', '.join(k for k in _SPACES if '-' in k)})"
            )
        matrix = np.diag([*_SPACES[key], 1.0]) @ matrix
    return data, matrix, _segment_table(header, where)


def _segment_table(header: dict, where: str) -> dict:
    """{value: (name, rgb)} from a Slicer .seg.nrrd's Segment<N>_* fields (single-layer ones)."""
    table = {}
    for key in header:
        m = re.fullmatch(r"Segment(\d+)_Name", key)
        if not m:
            continue
        n = m[1]
        if str(header.get(f"Segment{n}_Layer", "0")).strip() != "0":
            raise LoadError(
                f"{where}: segment {header[key]!r} lies in layer {header[f'Segment{n}_Layer']}: "
                "overlapping segments; export the segmentation as a label map first"
            )
        value = _label_value(header.get(f"Segment{n}_LabelValue", int(n) + 1), f"{where}: Segment{n}_LabelValue")
        try:
            rgb = tuple(float(c) for c in str(header.get(f"Segment{n}_Color", "")).split())
        except ValueError:
            rgb = ()
        table[value] = (str(header[key]), rgb if len(rgb) == 3 and all(0 <= c <= 1 for c in rgb) else None)
    return table


# -- labels --------------------------------------------------------------------------------------------
def _label_value(value, what: str) -> int:
    try:
        v = int(value)
        ok = float(value) == v and v > 0
    except (TypeError, ValueError):
        ok = False
    if not ok or isinstance(value, bool):
        raise LoadError(f"{what} {value!r} is not a label value (an integer > 0)")
    return v


def _label_boxes(volume: np.ndarray, where: str) -> dict[int, tuple[slice, ...]]:
    """{value: its bounding box} for every non-zero value present."""
    from scipy import ndimage

    top = int(volume.max()) if volume.size else 0
    if top == 0:
        return {}
    if top <= _MAX_LABEL_FOR_BOXES:
        found = ndimage.find_objects(volume if volume.dtype.itemsize <= 4 else volume.astype(np.int64))
        return {v + 1: box for v, box in enumerate(found) if box is not None}
    boxes = {}
    for v in np.unique(volume):
        if v:
            idx = np.nonzero(volume == v)
            boxes[int(v)] = tuple(slice(int(a.min()), int(a.max()) + 1) for a in idx)
    return boxes


def _chosen(labels, boxes: dict, entries: dict, where: str) -> list[int]:
    if labels is None:
        return sorted(boxes)
    by_name = {name: v for v, (name, _) in entries.items() if name}
    values = []
    for item in [labels] if isinstance(labels, (int, str, np.integer)) else list(labels):
        if isinstance(item, str) and item in by_name:
            values.append(by_name[item])
        elif isinstance(item, str) and not item.strip().isdigit():
            raise LoadError(f"{where}: no label named {item!r} in the names or the table")
        else:
            values.append(_label_value(item, f"{where}: labels entry"))
    missing = [v for v in values if v not in boxes]
    if missing:
        raise LoadError(
            f"{where}: label value(s) {missing} do not occur in the volume "
            f"(it holds {sorted(boxes)[:20]}{' …' if len(boxes) > 20 else ''})"
        )
    if not values:
        raise LoadError(f"{where}: labels=[] picks no labels")
    return list(dict.fromkeys(values))


def _surface(volume, value: int, box, smooth: bool, pass_band: float, fill_cavities: bool):
    """Vertices in voxel indices and triangles of the closed surface around the voxels equal to `value`."""
    import pyvista as pv
    from scipy import ndimage

    mask = volume[box] == value
    if fill_cavities:
        # the background reachable from outside the box is the one component touching the padding
        outside, _ = ndimage.label(np.pad(~mask, 1, constant_values=True))
        mask = (outside != outside[0, 0, 0])[1:-1, 1:-1, 1:-1]
    mask = mask.view(np.uint8)
    grid = pv.ImageData(dimensions=mask.shape, origin=tuple(s.start for s in box))
    grid.point_data["label"] = mask.ravel(order="F")  # VTK runs x fastest
    surf = grid.contour_labels(smoothing=False, output_mesh_type="triangles")
    if smooth:
        surf = surf.smooth_taubin(
            n_iter=_SMOOTHING_ITERATIONS, pass_band=pass_band, non_manifold_smoothing=True, normalize_coordinates=True
        )
    return np.asarray(surf.points, float), surf.regular_faces.astype(np.int64)


# -- tables --------------------------------------------------------------------------------------------
_MODEL_VALUE = re.compile(r"^Model_(\d+)(?:_|$)")  # 3D Slicer's Model Maker: Model_<label value>_<name>.vtk


def named_by_table(path: Path, parts: list[Part], table) -> list[Part]:
    """A mesh file surfaced from one label (``Model_17_left_hippocampus.vtk``, as 3D Slicer's Model Maker and
    the SPL atlases name them), named and coloured by that label's entry in a colour table."""
    m = _MODEL_VALUE.match(stem_of(path))
    if m is None or len(parts) != 1:
        raise LoadError(
            f"{path}: a colour table names a mesh file by the label value in its name "
            "('Model_<value>_<name>.vtk'); this name has none"
        )
    entries = read_table(table)
    value = int(m[1])
    if value not in entries:
        raise LoadError(f"{path}: label value {value} is not in the table {Path(table).name}")
    name, color = entries[value]
    part = parts[0]
    return [Part(name or part.name, part.mesh, part.group, part.kind, color)]


def read_table(table) -> dict[int, tuple[str, tuple | None]]:
    """{value: (name, rgb in 0–1)} from a colour table file.

    FreeSurfer LUTs and Slicer .ctbl/.txt tables are lines ``value name r g b [a]`` (0–255, ``#`` comments);
    Slicer's .csv tables and the SPL atlas's .tsv have a header row naming a value, a name and colour columns.
    """
    path = Path(table).expanduser()
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as e:
        raise LoadError(f"{path}: cannot read the colour table ({e.strerror or e})") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise LoadError(f"{path}: the colour table holds no entries")
    first = re.split(r"[\t,]|\s+", lines[0].strip())[0].strip('"')
    entries = _delimited_table(path, lines) if not first.lstrip("-").isdigit() else _plain_table(path, lines)
    if not entries:
        raise LoadError(f"{path}: the colour table holds no entries")
    return entries


def _plain_table(path: Path, lines: list[str]) -> dict:
    entries = {}
    for line in lines:
        tokens = line.split()
        numbers = 0
        while numbers < min(4, len(tokens) - 2) and re.fullmatch(r"-?\d+(\.\d*)?", tokens[-1 - numbers]):
            numbers += 1
        if len(tokens) < 5 or numbers < 3 or not tokens[0].isdigit():
            raise LoadError(f"{path}: line {line.strip()!r} is not 'value name r g b [a]'")
        rgb_tokens = tokens[-numbers:][:3]
        value = int(tokens[0])
        if value == 0:
            continue  # the background
        entries[value] = (" ".join(tokens[1:-numbers]), _rgb255(rgb_tokens, path, line))
    return entries


def _delimited_table(path: Path, lines: list[str]) -> dict:
    delimiter = "\t" if "\t" in lines[0] else ","
    rows = list(csv.DictReader(_io.StringIO("\n".join(lines)), delimiter=delimiter))
    fields = {f.lower().strip(): f for f in (rows[0].keys() if rows else []) if f}

    def column(*options):
        return next((fields[o] for o in options if o in fields), None)

    value_col = column("labelvalue", "label_value", "value", "index", "id")
    name_col = column("name", "label", "labelname", "structure")
    color_col = column("color", "colour", "rgb")
    channel_cols = [column(f"color_{c}", c) for c in "rgb"]
    if value_col is None or name_col is None or value_col == name_col:
        raise LoadError(
            f"{path}: the colour table's header {list(fields.values())} has no value and name "
            "columns (e.g. 'LabelValue' and 'Name')"
        )
    entries = {}
    for row in rows:
        raw = (row.get(value_col) or "").strip()
        if not raw.isdigit():
            raise LoadError(f"{path}: value {raw!r} in column {value_col!r} is not a label value")
        if int(raw) == 0:
            continue
        if color_col and row.get(color_col):
            numbers = re.findall(r"\d+(?:\.\d+)?", row[color_col])[:3]
            rgb = _rgb255(numbers, path, row[color_col]) if len(numbers) == 3 else None
        elif all(channel_cols) and all(row.get(c) for c in channel_cols):
            rgb = _rgb255([row[c] for c in channel_cols], path, str(row))
        else:
            rgb = None
        entries[int(raw)] = ((row.get(name_col) or "").strip() or None, rgb)
    return entries


def _rgb255(tokens, path: Path, line: str) -> tuple[float, float, float]:
    rgb = (float(tokens[0]), float(tokens[1]), float(tokens[2]))
    if not all(0 <= c <= 255 for c in rgb):
        raise LoadError(f"{path}: colour in {line.strip()!r} is not three numbers in 0–255")
    r, g, b = (round(c / 255.0, 6) for c in rgb)
    return r, g, b
