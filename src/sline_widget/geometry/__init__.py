"""Surface fields of a triangle mesh: normals, Voronoi areas, curvature and its derivative, feature size, and
the view-dependent fields of one camera, in the notation of docs/algorithms.md §0–3. Everything works on arrays
(float64 numpy without a Python loop over faces or vertices); `Mesh` calls it.

* `fields` — `SurfaceFields`, the per-vertex fields of a mesh, and their memory and disk caches;
* `curvature` — Max's normals and their two-ring fit, Voronoi areas, Rusinkiewicz's shape operator and its derivative;
* `smoothing` — the optional rtsc-style diffusion of normals, curvature and derivative;
* `bounds` — the enclosing sphere and the feature size F;
* `view` — <n, l>, κ_r·sin²θ, D_wκ and the light gradient for one camera, the faces a line pass needs, and the
  suggestive contours' fade by their length on screen;
* `arrays` — the component-array and block helpers the others share.

Conventions (trimesh2): outward normals, II(x, y) = <D_x n, y> without a minus sign, so an outward sphere of
radius r has k1 = k2 = +1/r; |k1| >= |k2|; e2 = n × e1; dcurv = (C111, C112, C122, C222) in the (e1, e2)
frame, so flipping e1 negates it.
"""

from .bounds import enclosing_sphere, feature_size
from .curvature import corner_areas, vertex_normals
from .fields import CACHE_ENV, CACHE_VERSION, DEFAULT_SMOOTHING, RENDER_SMOOTHING, SurfaceFields, clear_cache
from .view import (
    ViewFields,
    adjacency_indices,
    face_neighbours,
    line_faces,
    radial_derivative,
    suggestive_fade,
    view_fields,
)

__all__ = [
    "CACHE_ENV",
    "CACHE_VERSION",
    "DEFAULT_SMOOTHING",
    "RENDER_SMOOTHING",
    "SurfaceFields",
    "ViewFields",
    "adjacency_indices",
    "clear_cache",
    "corner_areas",
    "enclosing_sphere",
    "face_neighbours",
    "feature_size",
    "line_faces",
    "radial_derivative",
    "suggestive_fade",
    "vertex_normals",
    "view_fields",
]
