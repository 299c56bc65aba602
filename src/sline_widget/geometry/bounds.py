"""The feature size F of a mesh: the radius of a sphere holding every vertex (Ritter 1990, grown until it
holds every vertex; within a few per cent of the minimal sphere), the length Sline's widths and thresholds
are measured in."""

from __future__ import annotations

import numpy as np

from .arrays import dot, unit_scale


def feature_size(vertices, faces=None) -> float:
    """F, the radius of `enclosing_sphere` of the vertices (of those used by `faces`, when given); 1 if none."""
    p = np.asarray(vertices, np.float64)
    if faces is not None and len(faces):
        used = np.zeros(len(p), bool)
        used[np.asarray(faces).ravel()] = True
        if not used.all():
            p = p[used]
    radius = enclosing_sphere(p)[1]
    return radius if radius > 0 else 1.0


def enclosing_sphere(points) -> tuple[np.ndarray, float]:
    """(centre, radius) of a sphere holding every point.

    Ritter's sphere (on the diameter between two far-apart points found by farthest-point passes), then
    grown towards the farthest outlier until every point is inside; within a few per cent above the minimal
    sphere (exact for points on a sphere or a torus), and independent of the order of the points.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros(3), 0.0
    s = unit_scale(p)
    p = p * s
    pt = np.ascontiguousarray(p.T)

    def dist2(q):
        d = pt - q[:, None]
        return dot(d, d)

    # start from the point farthest from the box centre, not p[0], so the result does not depend on order
    y = p[np.argmax(dist2(0.5 * (p.min(axis=0) + p.max(axis=0))))]
    y = p[np.argmax(dist2(y))]
    z = p[np.argmax(dist2(y))]
    centre, radius = 0.5 * (y + z), 0.5 * float(np.linalg.norm(z - y))
    # each grown sphere holds the previous one, so only points outside the first can ever stick out
    out = p[dist2(centre) > radius * radius]
    while len(out):
        d = np.sqrt(((out - centre) ** 2).sum(axis=1))
        outside = d > radius * (1 + 1e-12)
        if not outside.any():
            break
        out, d = out[outside], d[outside]
        i = int(np.argmax(d))
        # the smallest sphere holding the old one and the outlier
        new = 0.5 * (radius + d[i])
        centre = centre + (new - radius) / d[i] * (out[i] - centre)
        radius = new
    return centre / s, radius / s
