"""The view of a frame: its matrices and where the GPU's model coordinates start (pure numpy, no GL)."""

from __future__ import annotations

import math

import numpy as np

from ..scene import Scene, bounding_sphere


def frame_view(scene: Scene, aspect: float, window=(-1.0, 1.0, -1.0, 1.0)) -> tuple:
    """(view, projection, near, origin) of a frame of `scene` at width/height `aspect`: the near and far planes
    hug the scene's bounding sphere, so the depth buffer's precision is spent on the scene; `origin` is where
    the GPU's model coordinates start (`render_origin`)."""
    camera = scene.camera
    centre, radius = bounding_sphere(scene)
    d = float(np.linalg.norm(camera.eye - centre))
    near = max(d - radius * 1.01, (d + radius) * 1e-4)
    far = d + radius * 1.01
    projection = camera.projection_matrix(aspect, near, far, window)
    return camera.view_matrix(), projection, near, render_origin(centre, radius)


def view_from(view: np.ndarray, origin) -> np.ndarray:
    """`view` for positions relative to `origin`, as the mesh buffers hold them: the shift is taken back in
    double precision."""
    shifted = view.copy()
    shifted[:3, 3] += view[:3, :3] @ np.asarray(origin)
    return shifted


def render_origin(centre, radius: float) -> tuple[float, float, float]:
    """Where the GPU's model coordinates start for a scene of this bounding sphere: the origin itself while the
    scene is within 1000 radii of it (a single-precision position is then good to 6e-5 radii), else the
    centre snapped to a power-of-two grid of about the radius, so small changes of the scene keep the buffers."""
    centre = np.asarray(centre, np.float64)
    if float(np.abs(centre).max()) <= 1000 * radius:
        return (0.0, 0.0, 0.0)
    grid = 2.0 ** math.ceil(math.log2(radius))
    x, y, z = (float(c) for c in np.round(centre / grid) * grid)
    return x, y, z
