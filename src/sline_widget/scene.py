"""The scene: structures with their style, an orbit camera, a headlight, a background, and the patient frame
and named views (bookmarks and the anatomical views) the camera can be sent to.

Pure data — no GL and no traitlets — so it can be saved as JSON, rendered headlessly and shared by the widget.
Every change made through the public attributes is reported to the scene's observers (the widget re-renders on
them); nothing is half-applied: values are validated before they are stored.
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from collections.abc import Callable, Iterator, MutableMapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MIXED_UNITS, LoadError, UnitsWarning
from .mesh import Mesh
from .stages import FILE_GAMMA, HATCH_STYLES, check_gamma
from .validation import MAX_COORDINATE, MIN_EXTENT, number, unit

MAX_LINE_WIDTH = 10.0  # the largest `Structure.line_width` factor
FIT_FILL = 0.9  # the share of the frame's smaller side `Camera.fit` gives the scene's screen box

# A qualitative palette of muted, print-safe colours (Tableau 10, lightened), so neighbours read apart.
PALETTE = ("#6f9fd8", "#f2a65a", "#e87f7f", "#7cc6be", "#7fbf6a", "#ecd36b", "#c39bd3", "#f4a7bb", "#b3957f", "#bab0ac")


def to_rgb(value, what: str = "color") -> tuple[float, float, float]:
    """A CSS colour name, ``#rgb``/``#rrggbb``, or an RGB triple in [0, 1] → an RGB tuple of floats."""
    if isinstance(value, str):
        from PIL import ImageColor

        try:
            r, g, b = ImageColor.getrgb(value)[:3]
        except ValueError:
            raise ValueError(f"{what} {value!r} is not a CSS colour name or #rrggbb") from None
        return round(r / 255.0, 6), round(g / 255.0, 6), round(b / 255.0, 6)
    try:
        rgb = tuple(float(c) for c in value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} {value!r} is not a colour: give a CSS name, '#rrggbb' or (r, g, b) in 0–1") from None
    if len(rgb) != 3 or not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in rgb):
        raise ValueError(f"{what} {value!r} must be three numbers in [0, 1]")
    return rgb[0], rgb[1], rgb[2]


def to_hex(rgb) -> str:
    return "#" + "".join(f"{round(c * 255):02x}" for c in rgb)


def check_hatching(value, what: str = "hatching") -> str:
    if value not in HATCH_STYLES:
        raise ValueError(f"{what} must be one of {HATCH_STYLES}, got {value!r}")
    return value


class _Observed:
    """Calls `_notify(what)` after each accepted change of a public style attribute."""

    # not `_fields`: pydoc takes a class with that attribute for a namedtuple and lists its private methods
    _checked_fields: tuple[str, ...] = ()

    def __setattr__(self, key, value):
        if key in self._checked_fields:
            value = getattr(type(self), "_check_" + key)(self, value)
            if getattr(self, key, None) == value:
                return
            object.__setattr__(self, key, value)
            self._notify(key)
        elif key.startswith("_") or hasattr(type(self), key):
            object.__setattr__(self, key, value)
        else:
            raise AttributeError(f"{type(self).__name__} has no attribute {key!r}")

    def _notify(self, what: str) -> None:
        owner = getattr(self, "_owner", None)
        if owner is not None:
            owner._changed(self, what)


class Structure(_Observed):
    """One named surface in a scene and its style.

    gamma : float in [0, 5] — Sline's abstraction parameter Γ (0 silhouette … 5 Phong)
    color : (r, g, b) in 0–1 — fill colour of shading and hatching
    line_color : (r, g, b) in 0–1 — colour of its silhouette, contours and hatching strokes
    opacity : float in [0, 1]
    visible : bool
    group : "a/b/c" path or None — set all members at once with ``scene["a"]``
    hatching : "lines" (line-search strokes) or "stipple" (dots: one search step, paper Fig. 10)
    halo : stroke value of a seed's halo in [0, 1] (0.6 in the paper): lower gives darker, fuller strokes
    line_width : a factor in (0, 10] on the width of its silhouette and contours, which is in screen units
        (`stages.LINE_WIDTH` of the frame's height at 1, the same for every structure)
    occlusion : float in [0, 1] — how much its surface hides the lines and fills behind it, as a sheet of paper
        would: 0 see-through (the paper's context, at every Γ), 1 a hidden-line illustration (behind it only the
        page shows; its own lines and fill stay), between the two what lies behind fades toward the page
    vertex_colors : (n, 3) colours in 0–1, one per vertex of `mesh`, shading it instead of `color` (a molecule
        added with ``color_by="bfactor"``); None for the single colour. `color_scale` says what they show.
    """

    _checked_fields = (
        "gamma",
        "color",
        "line_color",
        "opacity",
        "visible",
        "group",
        "hatching",
        "halo",
        "line_width",
        "occlusion",
    )

    def __init__(
        self,
        name: str,
        mesh: Mesh,
        gamma=5.0,
        color="#bab0ac",
        line_color="#1a1a1a",
        opacity=1.0,
        visible=True,
        group=None,
        kind="surface",
        source=None,
        hatching="lines",
        halo=0.6,
        vertex_colors=None,
        color_scale=None,
        line_width=1.0,
        occlusion=0.0,
    ):
        object.__setattr__(self, "_owner", None)
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "mesh", mesh)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "source", source)  # {"path", "part", "options"} or {"memory"}: for to_json
        values = (gamma, color, line_color, opacity, visible, group, hatching, halo, line_width, occlusion)
        for key, value in zip(self._checked_fields, values):
            object.__setattr__(self, key, getattr(self, "_check_" + key)(value))
        self._set_vertex_colors(self._check_vertex_colors(vertex_colors), color_scale)

    name: str
    mesh: Mesh
    kind: str
    source: dict | None
    # set through _check_* in __init__ and __setattr__; declared for type checkers
    gamma: float
    color: tuple[float, float, float]
    line_color: tuple[float, float, float]
    opacity: float
    visible: bool
    group: str | None
    hatching: str
    halo: float
    line_width: float
    occlusion: float
    _colouring: tuple  # (vertex colours or None, their hash, their ColorScale): set together, read together

    def _check_gamma(self, v):
        return check_gamma(v, f"gamma of {self.name!r}")

    def _check_color(self, v):
        return to_rgb(v, f"color of {self.name!r}")

    def _check_line_color(self, v):
        return to_rgb(v, f"line_color of {self.name!r}")

    def _check_opacity(self, v):
        return unit(v, f"opacity of {self.name!r}")

    def _check_visible(self, v):
        if not isinstance(v, (bool, np.bool_)):
            raise ValueError(f"visible of {self.name!r} must be True or False, got {v!r}")
        return bool(v)

    def _check_hatching(self, v):
        return check_hatching(v, f"hatching of {self.name!r}")

    def _check_halo(self, v):
        return unit(v, f"halo of {self.name!r}")

    def _check_line_width(self, v):
        v = number(v, f"line_width of {self.name!r}", 0.0, MAX_LINE_WIDTH)
        if v <= 0:
            raise ValueError(f"line_width of {self.name!r} must be above 0 (a factor on the line width), got 0")
        return v

    def _check_occlusion(self, v):
        return unit(v, f"occlusion of {self.name!r}")

    def _check_group(self, v):
        if v is None:
            return None
        v = "/".join(p for p in str(v).split("/") if p)
        return v or None

    @property
    def vertex_colors(self) -> np.ndarray | None:
        """(n, 3) float32 colours in 0–1, one per vertex of `mesh` (read-only), or None: the single `color`.

        Set an array to colour the surface per vertex, None to go back to `color`. Colours a molecule's reader
        made (``color_by=``) are saved in scene JSON as that option; colours set here are not saved."""
        return self._colouring[0]

    @vertex_colors.setter
    def vertex_colors(self, value):
        colors = self._check_vertex_colors(value)
        old = self.vertex_colors
        if (colors is None and old is None) or (colors is not None and old is not None and np.array_equal(colors, old)):
            return
        self._set_vertex_colors(colors, None)
        # the reader's colouring no longer applies: a saved scene must not recompute it
        if self.source and "color_by" in self.source.get("options", {}):
            options = {k: v for k, v in self.source["options"].items() if k != "color_by"}
            object.__setattr__(self, "source", {**self.source, "options": options})
        self._notify("vertex_colors")

    @property
    def color_scale(self):
        """What `vertex_colors` show (`colormaps.ColorScale`: the quantity, the values at the ramp's ends, the
        ramp) where a reader made them; None for colours set by hand or none."""
        return self._colouring[2]

    @property
    def keyed_vertex_colors(self) -> tuple[str, np.ndarray] | None:
        """(a hash of `vertex_colors`, `vertex_colors`), read together (a frame drawn on another thread while
        they are set gets one colouring or the other), or None; the renderer keeps a GPU buffer per hash."""
        colors, key, _ = self._colouring
        return None if colors is None else (key, colors)

    def _check_vertex_colors(self, v):
        if v is None:
            return None
        what = f"vertex_colors of {self.name!r}"
        try:
            a = np.array(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{what} must be an (n, 3) array of numbers in 0–1, got {type(v).__name__}") from None
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f"{what} must be an (n, 3) array of RGB in 0–1, got shape {a.shape}")
        n = len(self.mesh.vertices) if self.mesh is not None else len(a)
        if len(a) != n:
            raise ValueError(f"{what}: {len(a)} colours given for a mesh of {n} vertices")
        bad = ~(np.isfinite(a) & (a >= 0.0) & (a <= 1.0))
        if bad.any():
            i = int(np.flatnonzero(bad.any(axis=1))[0])
            raise ValueError(
                f"{what} must be RGB in 0–1: {int(bad.any(axis=1).sum())} of the {n} are not "
                f"(vertex {i}: {a[i].tolist()})"
            )
        a = a.astype(np.float32)
        a.setflags(write=False)
        return a

    def _set_vertex_colors(self, colors, scale) -> None:
        import hashlib

        key = None if colors is None else hashlib.blake2b(colors.tobytes(), digest_size=16).hexdigest()
        object.__setattr__(self, "_colouring", (colors, key, None if colors is None else scale))

    def style(self) -> dict:
        """The JSON-ready style: what `to_json` and the widget's panel carry."""
        return {
            "name": self.name,
            "gamma": self.gamma,
            "color": to_hex(self.color),
            "line_color": to_hex(self.line_color),
            "opacity": self.opacity,
            "visible": self.visible,
            "group": self.group,
            "kind": self.kind,
            "hatching": self.hatching,
            "halo": self.halo,
            "line_width": self.line_width,
            "occlusion": self.occlusion,
        }

    def __repr__(self) -> str:
        return (
            f"Structure({self.name!r}, gamma={self.gamma:g}, color={to_hex(self.color)!r}, "
            f"opacity={self.opacity:g}, visible={self.visible}, group={self.group!r}, {self.mesh!r})"
        )


class Group:
    """All structures under a group path; setting an attribute sets it on every member.

    Reading an attribute gives the members' common value, or None where they differ.
    """

    def __init__(self, name: str, members: list[Structure]):
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "members", members)

    def __getattr__(self, key):
        if key not in Structure._checked_fields:
            raise AttributeError(f"a group has no attribute {key!r}")
        values = [getattr(s, key) for s in self.members]
        return values[0] if all(v == values[0] for v in values) else None

    def __setattr__(self, key, value):
        if key not in Structure._checked_fields:
            raise AttributeError(f"a group has no attribute {key!r}")
        for s in self.members:  # validate on all first, so a bad value changes none of them
            getattr(Structure, "_check_" + key)(s, value)
        for s in self.members:
            setattr(s, key, value)

    def __iter__(self):
        return iter(self.members)

    def __len__(self):
        return len(self.members)

    def __repr__(self):
        return f"Group({self.name!r}, {len(self.members)} structures)"


def group_paths(groups: dict, structures: list[Structure]) -> dict[Structure, str]:
    """{structure: group path} from a group tree ``{group: [names or fnmatch patterns] or {subgroup: ...}}``.

    Every entry must match a structure and each structure may sit in one group only; a ValueError names the
    entry otherwise.
    """
    from fnmatch import fnmatchcase

    if not isinstance(groups, dict):
        raise ValueError(
            f"groups must be a dict {{group: [structure names] or {{subgroup: ...}}}}, got {type(groups).__name__}"
        )
    by_name = {s.name: s for s in structures}
    paths: dict[Structure, str] = {}

    def walk(tree: dict, prefix: str):
        for key, value in tree.items():
            if not isinstance(key, str) or not key.strip("/ "):
                raise ValueError(f"group name {key!r} must be a non-empty string")
            path = "/".join(p for p in (prefix, key) if p)
            if isinstance(value, dict):
                walk(value, path)
                continue
            entries = [value] if isinstance(value, str) else value
            try:
                entries = list(entries)
            except TypeError:
                raise ValueError(f"group {path!r}: give a list of structure names, got {value!r}") from None
            for entry in map(str, entries):
                if entry in by_name:
                    found = [by_name[entry]]
                else:  # a pattern (a name alone matches only itself, even with brackets in it)
                    found = [s for s in structures if fnmatchcase(s.name, entry)]
                if not found:
                    more = " …" if len(by_name) > 8 else ""
                    raise ValueError(
                        f"group {path!r}: no structure named {entry!r} "
                        f"(there are {len(by_name)}: {list(by_name)[:8]}{more})"
                    )
                for s in found:
                    if s in paths and paths[s] != path:
                        raise ValueError(f"structure {s.name!r} is put in two groups, {paths[s]!r} and {path!r}")
                    paths[s] = path

    walk(groups, "")
    return paths


class Camera(_Observed):
    """An orbit camera around `target`.

    azimuth, elevation : degrees. With ``up="z"`` (medical and VTK data) azimuth 0 looks from −y toward +y;
        with ``up="y"`` (glTF) from +z toward −z. Elevation 90 looks down from above.
    distance : from the eye to the target, in scene units.
    fov : vertical field of view in degrees; with `orthographic` the visible height is the same as the
        perspective view's at the target, so switching keeps the size.
    """

    _checked_fields = ("target", "azimuth", "elevation", "distance", "fov", "orthographic", "up")
    target: tuple[float, float, float]
    azimuth: float
    elevation: float
    distance: float
    fov: float
    orthographic: bool
    up: str

    def __init__(
        self, target=(0.0, 0.0, 0.0), azimuth=0.0, elevation=15.0, distance=1.0, fov=30.0, orthographic=False, up="z"
    ):
        object.__setattr__(self, "_owner", None)
        for key, value in zip(self._checked_fields, (target, azimuth, elevation, distance, fov, orthographic, up)):
            object.__setattr__(self, key, getattr(self, "_check_" + key)(value))

    @staticmethod
    def _number(v, what):
        return number(v, f"camera {what}")

    def _check_target(self, v):
        try:
            t = tuple(float(c) for c in v)
        except (TypeError, ValueError):
            t = ()
        if len(t) != 3 or not all(math.isfinite(c) for c in t):
            raise ValueError(f"camera target must be three finite numbers, got {v!r}")
        if max(map(abs, t)) > MAX_COORDINATE:
            raise ValueError(f"camera target {t} is too far out: coordinates must be within ±{MAX_COORDINATE:g}")
        return t

    def _check_azimuth(self, v):
        v = self._number(v, "azimuth") % 360.0
        return 0.0 if v == 360.0 else v  # -1e-20 % 360 rounds to 360, which would not read back as itself

    def _check_elevation(self, v):
        return min(max(self._number(v, "elevation"), -90.0), 90.0)

    def _check_distance(self, v):
        v = self._number(v, "distance")
        if not MIN_EXTENT <= v <= MAX_COORDINATE:
            raise ValueError(f"camera distance must be in [{MIN_EXTENT:g}, {MAX_COORDINATE:g}], got {v!r}")
        return v

    def _check_fov(self, v):
        v = self._number(v, "fov")
        if not 0.5 <= v <= 120:
            raise ValueError(f"camera fov must be in [0.5, 120] degrees, got {v!r}")
        return v

    def _check_orthographic(self, v):
        if not isinstance(v, (bool, np.bool_)):
            raise ValueError(f"camera orthographic must be True or False, got {v!r}")
        return bool(v)

    def _check_up(self, v):
        if v not in ("y", "z"):
            raise ValueError(f"camera up must be 'y' or 'z', got {v!r}")
        return v

    # -- geometry ---------------------------------------------------------------------------------------
    @property
    def direction(self) -> np.ndarray:
        """Unit vector from the target toward the eye."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        c = math.cos(el)
        if self.up == "z":
            return np.array([math.sin(az) * c, -math.cos(az) * c, math.sin(el)])
        return np.array([math.sin(az) * c, math.sin(el), math.cos(az) * c])

    @property
    def eye(self) -> np.ndarray:
        return np.asarray(self.target) + self.distance * self.direction

    def view_matrix(self) -> np.ndarray:
        """(4, 4) world → eye (OpenGL convention: the eye looks down −z)."""
        back = self.direction
        up_axis = np.array([0.0, 0.0, 1.0]) if self.up == "z" else np.array([0.0, 1.0, 0.0])
        az = math.radians(self.azimuth)
        # at the poles the up axis is parallel to the view: use the azimuth's horizontal forward instead
        side = np.cross(up_axis, back)
        if np.linalg.norm(side) < 1e-9:
            fwd = (
                np.array([math.sin(az), -math.cos(az), 0.0])
                if self.up == "z"
                else np.array([math.sin(az), 0.0, math.cos(az)])
            )
            side = np.cross(fwd * -np.sign(self.elevation), back)
        right = side / np.linalg.norm(side)
        up = np.cross(back, right)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, back
        m[:3, 3] = -m[:3, :3] @ self.eye
        return m

    def projection_matrix(self, aspect: float, near: float, far: float, window=(-1.0, 1.0, -1.0, 1.0)) -> np.ndarray:
        """(4, 4) eye → clip. `window` picks a sub-rectangle of the image in NDC (for tiled rendering)."""
        t = math.tan(math.radians(self.fov) / 2)
        half_h = (self.distance if self.orthographic else near) * t
        half_w = half_h * aspect
        x0, x1, y0, y1 = window
        l, r, b, tp = x0 * half_w, x1 * half_w, y0 * half_h, y1 * half_h
        m = np.zeros((4, 4))
        if self.orthographic:
            m[0, 0], m[1, 1], m[2, 2] = 2 / (r - l), 2 / (tp - b), -2 / (far - near)
            m[0, 3], m[1, 3], m[2, 3], m[3, 3] = (
                -(r + l) / (r - l),
                -(tp + b) / (tp - b),
                -(far + near) / (far - near),
                1,
            )
        else:
            m[0, 0], m[1, 1] = 2 * near / (r - l), 2 * near / (tp - b)
            m[0, 2], m[1, 2] = (r + l) / (r - l), (tp + b) / (tp - b)
            m[2, 2], m[2, 3], m[3, 2] = -(far + near) / (far - near), -2 * far * near / (far - near), -1
        return m

    def project(self, points, width: int, height: int) -> np.ndarray:
        """(n, 2) pixel positions (x right, y down, row 0 at the top) of model-space `points` in a
        width × height view — for labels, picking and tests."""
        p = np.c_[np.asarray(points, np.float64).reshape(-1, 3), np.ones(len(np.asarray(points).reshape(-1, 3)))]
        clip = (
            self.projection_matrix(width / height, 0.01 * self.distance, 100 * self.distance) @ self.view_matrix() @ p.T
        ).T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]

    def orbit(self, d_azimuth: float = 0.0, d_elevation: float = 0.0) -> Camera:
        self.azimuth = self.azimuth + d_azimuth
        self.elevation = self.elevation + d_elevation
        return self

    def pan(self, dx: float, dy: float) -> Camera:
        """Slide the target in the view plane; dx, dy are fractions of the view's height (x right, y down),
        so the scene follows a pointer that moved by that much."""
        m = self.view_matrix()
        visible = 2 * self.distance * math.tan(math.radians(self.fov) / 2)
        shift = (-self._number(dx, "pan dx") * m[0, :3] + self._number(dy, "pan dy") * m[1, :3]) * visible
        self.target = tuple(np.asarray(self.target) + shift)
        return self

    def zoom(self, factor: float) -> Camera:
        """factor > 1 moves closer."""
        factor = self._number(factor, "zoom factor")
        if factor <= 0:
            raise ValueError(f"zoom factor must be positive (> 1 moves closer), got {factor!r}")
        self.distance = self.distance / factor
        return self

    def fit(self, what, fill: float = FIT_FILL, aspect: float = 1.0) -> Camera:
        """Aim at and frame a Scene, a Structure, a Group, a Mesh or a (2, 3) box; keeps the view direction.

        The box of what shows on screen is centred and spans `fill` of the frame's smaller side (its larger
        extent, so it fits both ways) in a frame of width/height `aspect`: every landscape frame with the
        default 1.
        """
        fill = self._number(fill, "fit fill")
        aspect = self._number(aspect, "fit aspect")
        if not (fill > 0 and aspect > 0):
            raise ValueError(f"fit needs fill > 0 and aspect > 0, got {fill!r} and {aspect!r}")
        center, radius = bounding_sphere(what, tight=True)
        rotation = self.view_matrix()[:3, :3]  # rows: right, up, toward the eye; the target does not matter
        x, y, z = (rotation @ (fit_points(what) - center).T).reshape(3, -1)
        half = math.tan(math.radians(self.fov) / 2)
        want = 2 * half * fill * min(aspect, 1.0)  # the box's larger extent over the distance to the target
        ox = oy = 0.0
        if self.orthographic:  # the visible height at the target is 2·distance·tan(fov/2) at any distance
            ox, oy = (x.max() + x.min()) / 2, (y.max() + y.min()) / 2
            distance = max(np.ptp(x), np.ptp(y)) / want
            distance = max(distance, 1.05 * radius)  # the eye stays outside what it looks at
        else:
            # the screen box of a perspective view depends on the distance: a few fixed-point steps from
            # the enclosing sphere's fit
            distance = radius / math.sin(math.radians(self.fov) / 2)
            for _ in range(20):
                depth = np.maximum(distance - z, 1e-3 * radius)
                sx, sy = (x - ox) / depth, (y - oy) / depth
                ox += (sx.max() + sx.min()) / 2 * distance
                oy += (sy.max() + sy.min()) / 2 * distance
                ratio = max(np.ptp(sx), np.ptp(sy)) / want
                distance = max(distance * ratio, 1.01 * float(z.max()), 1e-3 * radius)
                if abs(ratio - 1) < 1e-4:
                    break
        self.target = tuple(center + ox * rotation[0] + oy * rotation[1])
        self.distance = min(max(distance, MIN_EXTENT), MAX_COORDINATE)
        return self

    def state(self) -> dict:
        return {k: (list(getattr(self, k)) if k == "target" else getattr(self, k)) for k in self._checked_fields}

    def set(self, **state) -> Camera:
        """Set several fields at once, all-or-nothing."""
        unknown = set(state) - set(self._checked_fields)
        if unknown:
            raise ValueError(f"camera has no fields {sorted(unknown)}; it has {list(self._checked_fields)}")
        checked = {k: getattr(self, "_check_" + k)(v) for k, v in state.items()}
        changed = [k for k, v in checked.items() if getattr(self, k) != v]
        for k in changed:
            object.__setattr__(self, k, checked[k])
        if changed:
            self._notify("camera")
        return self

    def __repr__(self):
        return "Camera(" + ", ".join(f"{k}={v!r}" for k, v in self.state().items()) + ")"


def interpolate(a: Camera, b: Camera, t: float) -> Camera:
    """The camera a fraction `t` in [0, 1] of the way from `a` to `b`: the azimuth the short way round, the
    distance geometrically (so a zoom looks steady), the rest linearly. Cameras with different up axes have
    angles that do not mix: the way between them is `a` until `t` reaches 1."""
    t = min(max(float(t), 0.0), 1.0)
    if a.up != b.up:
        return Camera(**(b if t >= 1.0 else a).state())
    turn = (b.azimuth - a.azimuth + 180.0) % 360.0 - 180.0
    return Camera(
        target=tuple(np.asarray(a.target) + t * (np.asarray(b.target) - np.asarray(a.target))),
        azimuth=a.azimuth + t * turn,
        elevation=a.elevation + t * (b.elevation - a.elevation),
        distance=a.distance * (b.distance / a.distance) ** t,
        fov=a.fov + t * (b.fov - a.fov),
        orthographic=b.orthographic if t >= 0.5 else a.orthographic,
        up=a.up,
    )


# The patient frames a scene's coordinates may be in: x, y, z toward the patient's Right, Anterior, Superior
# (NIfTI, FreeSurfer, 3D Slicer's world) or Left, Posterior, Superior (DICOM, ITK, Slicer's files).
FRAMES = ("RAS", "LPS")
ANATOMICAL_VIEWS = ("anterior", "posterior", "left", "right", "superior", "inferior")
# in RAS: the side of the patient the eye is on, and the side that is up in the picture (superior, or anterior
# when looking from above or below, as 3D Slicer's view buttons do)
_ANATOMY_RAS = {
    "anterior": ((0, 1, 0), (0, 0, 1)),
    "posterior": ((0, -1, 0), (0, 0, 1)),
    "left": ((-1, 0, 0), (0, 0, 1)),
    "right": ((1, 0, 0), (0, 0, 1)),
    "superior": ((0, 0, 1), (0, 1, 0)),
    "inferior": ((0, 0, -1), (0, 1, 0)),
}


def check_frame(value) -> str:
    if value not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES} (the patient axes of the scene's x, y, z), got {value!r}")
    return value


def anatomical_angles(name: str, frame: str = "RAS") -> tuple[float, float]:
    """(azimuth, elevation) of a z-up `Camera` looking at the patient from side `name` in `frame`."""
    if name not in ANATOMICAL_VIEWS:
        raise ValueError(f"anatomical view must be one of {ANATOMICAL_VIEWS}, got {name!r}")
    flip = np.array([-1.0, -1.0, 1.0]) if check_frame(frame) == "LPS" else np.ones(3)
    eye, up = (flip * np.array(v, float) for v in _ANATOMY_RAS[name])
    elevation = math.degrees(math.asin(eye[2]))
    if abs(eye[2]) < 1.0:  # Camera.direction solved for the azimuth
        azimuth = math.degrees(math.atan2(eye[0], -eye[1]))
    elif eye[2] > 0:  # from above the picture's up is (-sin az, cos az, 0) (Camera.view_matrix at the pole)
        azimuth = math.degrees(math.atan2(-up[0], up[1]))
    else:  # from below, (sin az, -cos az, 0)
        azimuth = math.degrees(math.atan2(up[0], -up[1]))
    return azimuth % 360.0, elevation


def check_view_name(name) -> str:
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a view's name must be a non-empty string, got {name!r}")
    if name in ANATOMICAL_VIEWS:
        raise ValueError(f"{name!r} is an anatomical view (scene.show_view({name!r})); give a bookmark another name")
    if len(name) > 100:
        raise ValueError(f"a view's name must be at most 100 characters, got {name[:40]!r}… ({len(name)})")
    return name


class Views(MutableMapping):
    """A scene's named camera bookmarks: ``scene.views["overview"] = scene.camera`` keeps a copy of the camera's
    state; ``scene.views["overview"]`` is a new `Camera` with it, so ``scene.camera = scene.views["overview"]``
    (or ``scene.show_view("overview")``) restores it and later moves leave the bookmark as it was. A bookmark
    may also be set from a dict of camera fields (`Camera.state()`). Saved in the scene's JSON."""

    def __init__(self, scene: Scene):
        self._scene = scene
        self._states: dict[str, dict] = {}

    @staticmethod
    def _state(name: str, camera) -> dict:
        if isinstance(camera, Camera):
            return camera.state()
        if isinstance(camera, dict):
            try:
                return Camera().set(**camera).state()
            except ValueError as e:
                raise ValueError(f"view {name!r}: {e}") from None
        raise ValueError(f"view {name!r} must be a Camera or a dict of camera fields, got {type(camera).__name__}")

    def __setitem__(self, name, camera) -> None:
        state = self._state(check_view_name(name), camera)
        if self._states.get(name) != state:
            self._states[name] = state
            self._scene._changed(self._scene, "views")

    def update(self, other=(), /, **views) -> None:
        """Set several bookmarks at once, all-or-nothing: one bad name or camera sets none of them."""
        given = {**dict(other), **views}
        states = {name: self._state(check_view_name(name), camera) for name, camera in given.items()}
        changed = {name: state for name, state in states.items() if self._states.get(name) != state}
        if changed:
            self._states.update(changed)
            self._scene._changed(self._scene, "views")

    def __getitem__(self, name) -> Camera:
        if name not in self._states:
            raise KeyError(
                f"no view named {name!r}; the scene's views are {list(self._states)} and the anatomical "
                f"{list(ANATOMICAL_VIEWS)}"
            )
        return Camera(**self._states[name])

    def __delitem__(self, name) -> None:
        self[name]  # the KeyError that names the views there are
        del self._states[name]
        self._scene._changed(self._scene, "views")

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._states))

    def __len__(self) -> int:
        return len(self._states)

    def state(self) -> dict:
        return {name: dict(state) for name, state in self._states.items()}

    def __repr__(self) -> str:
        return f"Views({list(self._states)})"


LABEL_SIZE = 14.0  # px of a 600-pixel-high frame: a label's text height by default (it scales with the frame)
LABEL_REFERENCE_HEIGHT = 600


@dataclass(frozen=True)
class Label:
    """A leader-line label on a structure (`Scene.label`): its `text` (the structure's name by default), the
    colour of the text and its leader line, and the text's `size` in pixels of a 600-pixel-high frame (it
    scales with the frame's height, as the line widths do: 14 px is 11 px in a 480-pixel-high view)."""

    name: str
    text: str
    color: tuple[float, float, float] = (0.1, 0.1, 0.1)
    size: float = LABEL_SIZE

    def state(self) -> dict:
        return {"name": self.name, "text": self.text, "color": to_hex(self.color), "size": self.size}


def check_label_text(text, name: str) -> str:
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"the label of {name!r} needs a non-empty text, got {text!r}")
    if "\n" in text or "\r" in text or len(text) > 200:
        raise ValueError(f"the label of {name!r} must be one line of at most 200 characters, got {text[:40]!r}")
    return text.strip()


def _meshes_of(what) -> list | None:
    """The meshes `what` stands for: the visible structures of a scene (all if none is visible), a structure,
    a group's members or a mesh; None for a (2, 3) box."""
    if isinstance(what, Scene):
        return [s.mesh for s in what if s.visible] or [s.mesh for s in what]
    if isinstance(what, Structure):
        return [what.mesh]
    if isinstance(what, Group):
        return [s.mesh for s in what.members]
    if isinstance(what, Mesh):
        return [what]
    return None


def fit_points(what) -> np.ndarray:
    """(n, 3) the points whose screen box `Camera.fit` frames: the vertices of the visible structures of a
    scene (of all if none is visible), of a structure, a group or a mesh, or a box's eight corners."""
    meshes = _meshes_of(what)
    if meshes is None:
        lo, hi = np.asarray(what, float).reshape(2, 3)
        return np.array([[(lo, hi)[i >> k & 1][k] for k in range(3)] for i in range(8)])
    return np.concatenate([m.vertices for m in meshes]) if meshes else np.zeros((1, 3))


def bounding_sphere(what, tight: bool = False) -> tuple[np.ndarray, float]:
    """Centre and radius of a sphere around `what` (the visible structures of a scene).

    The centre is that of the bounding box; the radius is the box's half-diagonal, or with `tight` the
    farthest vertex (one pass over the vertices: for framing, not for every frame).
    """
    meshes = _meshes_of(what)
    boxes = [np.asarray(what, float).reshape(2, 3)] if meshes is None else [m.bounds for m in meshes]
    if not boxes:
        return np.zeros(3), 1.0
    b = np.stack(boxes)
    lo, hi = b[:, 0].min(axis=0), b[:, 1].max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) / 2
    if tight and meshes:  # None (a box) or empty: the box's sphere
        radius = max(float(np.sqrt(((m.vertices - centre) ** 2).sum(axis=1).max())) for m in meshes)
    return centre, max(radius, 1e-9)


@dataclass
class Light(_Observed):
    """A headlight: it sits at the eye, so the lit side is always the one you see (paper §3: l = v)."""

    ambient: float = 0.22
    diffuse: float = 0.78
    specular: float = 0.25
    shininess: float = 32.0

    _checked_fields = ("ambient", "diffuse", "specular", "shininess")

    def __post_init__(self):
        object.__setattr__(self, "_owner", None)

    def _check_ambient(self, v):
        return unit(v, "light ambient")

    def _check_diffuse(self, v):
        return unit(v, "light diffuse")

    def _check_specular(self, v):
        return unit(v, "light specular")

    def _check_shininess(self, v):
        v = Camera._number(v, "light shininess")
        if not 1.0 <= v <= 512.0:
            raise ValueError(f"light shininess must be in [1, 512], got {v!r}")
        return v

    def state(self) -> dict:
        return {k: getattr(self, k) for k in self._checked_fields}

    def set(self, **state) -> Light:
        """Set several fields at once, all-or-nothing."""
        unknown = set(state) - set(self._checked_fields)
        if unknown:
            raise ValueError(f"light has no fields {sorted(unknown)}; it has {list(self._checked_fields)}")
        checked = {k: getattr(self, "_check_" + k)(v) for k, v in state.items()}
        changed = [k for k, v in checked.items() if getattr(self, k) != v]
        for k in changed:
            object.__setattr__(self, k, checked[k])
        if changed:
            self._notify("light")
        return self


class Scene:
    """Named structures, a camera, a headlight and a background colour.

    >>> scene = Scene()
    >>> parts = scene.add("VH_M_Liver.glb", gamma=2)   # one structure per named node
    >>> scene["VH_M_liver_capsule"].gamma = 0           # a structure
    >>> scene["VH_M_Liver"].opacity = 0.5               # a group: all its members
    """

    _camera: Camera  # set through the properties, which attach them (`_attach`)
    _light: Light

    def __init__(self, background="white"):
        self._structures: dict[str, Structure] = {}
        self._observers: list[Callable] = []
        self._added = 0
        self._fitting = False
        self._background = to_rgb(background, "background")
        self._frame = "RAS"
        self._views = Views(self)
        self._labels: dict[str, Label] = {}  # structure name → its label, in the order labelled
        self.camera = Camera()
        self.light = Light()
        self._auto_camera = True  # fit on every add until someone moves the camera

    # -- observers ------------------------------------------------------------------------------------
    def observe(self, callback: Callable[[Scene, object, str], None]) -> None:
        """`callback(scene, changed_object, what)` after every change."""
        self._observers.append(callback)

    def unobserve(self, callback) -> None:
        if callback in self._observers:
            self._observers.remove(callback)

    def __getstate__(self) -> dict:
        # the observers (a widget's callbacks) belong to this process: a copy sent to a worker has none
        return {**self.__dict__, "_observers": []}

    def _changed(self, obj, what: str) -> None:
        if obj is getattr(self, "_camera", None) and not self._fitting:
            self._auto_camera = False
        for cb in list(self._observers):
            cb(self, obj, what)

    @property
    def camera(self) -> Camera:
        return self._camera

    @camera.setter
    def camera(self, camera: Camera):
        self._attach("camera", camera, Camera)

    @property
    def light(self) -> Light:
        return self._light

    @light.setter
    def light(self, light: Light):
        self._attach("light", light, Light)

    def _attach(self, name: str, part, cls) -> None:
        """Make `part` (the camera or the light) this scene's, reporting its changes here."""
        if not isinstance(part, cls):
            raise ValueError(f"scene.{name} must be a {cls.__name__}, got {type(part).__name__}")
        object.__setattr__(part, "_owner", self)
        setattr(self, f"_{name}", part)
        self._changed(part, name)

    @property
    def background(self) -> tuple[float, float, float]:
        return self._background

    @background.setter
    def background(self, value):
        self._background = to_rgb(value, "background")
        self._changed(self, "background")

    # -- views --------------------------------------------------------------------------------------------
    @property
    def frame(self) -> str:
        """The patient axes of the scene's x, y, z: "RAS" (default; NIfTI, FreeSurfer, label maps as
        `add_labels` places them) or "LPS" (DICOM, ITK). The anatomical views look along them."""
        return self._frame

    @frame.setter
    def frame(self, value):
        value = check_frame(value)
        if value != self._frame:
            self._frame = value
            self._changed(self, "frame")

    @property
    def views(self) -> Views:
        """The named camera bookmarks (`Views`): ``scene.views["overview"] = scene.camera``."""
        return self._views

    def view(self, name: str) -> Camera:
        """A new camera for the named view: a bookmark, or one of the anatomical views (anterior, posterior,
        left, right, superior, inferior), which look at the patient from that side in the scene's `frame`,
        superior up (anterior up from above and below), around the current camera's target and at its
        distance."""
        if name in ANATOMICAL_VIEWS:
            azimuth, elevation = anatomical_angles(name, self._frame)
            return Camera(**{**self.camera.state(), "azimuth": azimuth, "elevation": elevation, "up": "z"})
        if isinstance(name, str) and name in self._views:
            return self._views[name]
        raise ValueError(
            f"no view named {name!r}: the scene's views are {list(self._views)}, the anatomical ones "
            f"{list(ANATOMICAL_VIEWS)}"
        )

    def copy(self) -> Scene:
        """A scene of the same structures (their meshes shared, not copied: drawn from the same GPU buffers),
        styles, camera, light, frame and views, without observers: changing one leaves the other as it is."""
        other = Scene(background=self.background)
        other._frame = self._frame
        other._views._states = self._views.state()
        other._labels = dict(self._labels)
        other.camera.set(**self.camera.state())
        other.light.set(**self.light.state())
        for s in self:
            style = {k: getattr(s, k) for k in Structure._checked_fields}
            twin = Structure(s.name, s.mesh, kind=s.kind, source=s.source, **style)
            object.__setattr__(twin, "_owner", other)
            other._structures[s.name] = twin
        other._added, other._auto_camera = self._added, self._auto_camera
        return other

    def show_view(self, name: str) -> Camera:
        """Set the camera to a named view (see `view`); returns the camera."""
        return self.camera.set(**self.view(name).state())

    # -- labels -----------------------------------------------------------------------------------------
    @property
    def labels(self) -> dict[str, Label]:
        """{structure name: its `Label`} (a copy), in the order labelled; set with `label`, removed with
        `unlabel`. Saved in the scene's JSON; drawn by `render`, `save_png`, `save_svg` and the widget."""
        return dict(self._labels)

    def label(self, name: str, text: str | None = None, color="#1a1a1a", size: float = LABEL_SIZE) -> Scene:
        """Put a leader-line label on a structure — or on every member of a group, each with its own name.

        text : what it says; the structure's name by default.
        color : of the text and its leader line; size : the text's height in pixels of a 600-pixel-high frame.

        Where it goes is decided per frame (`annotations.py`): its anchor is a point of the structure seen in
        that view, the texts stand in columns beside the scene, clear of each other and of the frame's edge,
        and a label whose structure is hidden in the view is not drawn. Labelling a structure again replaces
        its label. Returns the scene."""
        target = self[name]
        members = [target] if isinstance(target, Structure) else target.members
        if text is not None and len(members) > 1:
            raise ValueError(f"{name!r} is a group of {len(members)} structures: label them by their names (no text)")
        rgb = to_rgb(color, f"the label colour of {name!r}")
        size = number(size, f"the label size of {name!r}", 4.0, 200.0)
        labels = {
            s.name: Label(s.name, check_label_text(s.name if text is None else text, s.name), rgb, size)
            for s in members
        }
        if any(self._labels.get(k) != v for k, v in labels.items()):
            self._labels.update(labels)
            self._changed(self, "labels")
        return self

    def unlabel(self, name: str | None = None) -> Scene:
        """Remove the label of a structure, of every member of a group, or with no name every label."""
        if name is None:
            names = list(self._labels)
        else:
            target = self[name]
            names = [s.name for s in ([target] if isinstance(target, Structure) else target.members)]
        gone = [n for n in names if self._labels.pop(n, None) is not None]
        if gone:
            self._changed(self, "labels")
        return self

    # -- structures -----------------------------------------------------------------------------------
    def add(
        self,
        source,
        name: str | None = None,
        gamma=None,
        color=None,
        opacity=1.0,
        group: str | None = None,
        visible: bool = True,
        line_color="#1a1a1a",
        hatching="lines",
        halo=0.6,
        groups: dict | None = None,
        scale: float = 1.0,
        occlusion=0.0,
        **options,
    ) -> list[Structure]:
        """Add every part of `source`; returns the structures added.

        source : a file path (.obj .stl .ply .off .glb .gltf .vtk .vtp .gii, .pdb .ent .cif .mmcif; all but
            .glb also as .gz or .bz2),
            a trimesh.Trimesh or Scene, a pyvista mesh, or a (vertices, faces) pair.
        name : the structure's name when the source has one part (default: the file stem or "structure").
        gamma : Γ in [0, 5]; by default `stages.FILE_GAMMA` (1.2, contours, as `sline-widget demo` draws the
            chains) for a file, 5 (Phong) for a mesh given in memory.
        color : a CSS name, "#rrggbb" or (r, g, b) in 0–1; None picks the next palette colour per structure.
        group : put the parts under this group (in front of the file's own group path).
        groups : a group tree for the parts, ``{"vessels": ["portal_vein", "*artery*"], "bones": {...}}``: each
            key a group, each value the names (or fnmatch patterns) of its members or a dict of subgroups;
            these parts go under `group` / their path instead of the file's own group (see `set_groups`).
        hatching, halo : the hatching style and the halo's stroke value (see `Structure`).
        occlusion : how much the parts hide the lines and fills behind them, 0 to 1 (see `Structure`).
        scale : the vertices times this about the origin: the units of the file to the scene's (1000 from
            metres to millimetres, 0.1 from ångström to nanometres). Adding parts more than 100 times larger
            or smaller than the rest of the scene warns (`UnitsWarning`): their units most likely differ.
        options : for molecules: ``probe`` (Å), ``spacing`` (Å), ``waters``, ``hydrogens``, ``color_by``
            (``"bfactor"`` or ``"hydrophobicity"``: per-vertex colours, see `Structure.vertex_colors`); for label maps
            (.nii .nii.gz .mgz .nrrd, or a 3D array) those of `add_labels`.

        Raises LoadError (a ValueError) naming the file and the problem; the scene is then unchanged.
        """
        from . import io

        from_file = isinstance(source, (str, Path))
        if gamma is None:
            gamma = FILE_GAMMA if from_file else 5.0
        check_gamma(gamma)
        unit(opacity, "opacity")
        if color is not None:
            to_rgb(color)
        to_rgb(line_color, "line_color")
        check_hatching(hatching)
        unit(halo, "halo")
        unit(occlusion, "occlusion")
        scale = number(scale, "scale")
        if not scale > 0:
            raise ValueError(f"scale must be a positive number, got {scale!r}")
        parts = io.load(source, name=None if from_file else name, **options)
        if scale != 1.0:
            parts = [replace(p, mesh=scaled(p.mesh, scale, p.name)) for p in parts]
        file_names = [p.name for p in parts]
        if name is not None and len(parts) == 1:
            parts = [replace(parts[0], name=str(name))]
        structures, taken = [], set(self._structures)
        for i, part in enumerate(parts):
            unique, k = part.name, 2
            while unique in taken:
                unique, k = f"{part.name}_{k}", k + 1
            taken.add(unique)
            g = "/".join(x for x in (group, part.group) if x) or None
            if from_file:
                # the part's name in the file, which `name` may have replaced: what from_json looks up
                ref: dict[str, Any] = {
                    "path": str(Path(source).expanduser().resolve()),
                    "part": file_names[i],
                    "options": {
                        k: str(v) if isinstance(v, Path) else v.item() if isinstance(v, np.generic) else v
                        for k, v in options.items()
                    },
                }
            else:
                ref = {"memory": unique}
            if scale != 1.0:
                ref["scale"] = scale
            structures.append(
                Structure(
                    unique,
                    part.mesh,
                    gamma=gamma,
                    line_color=line_color,
                    opacity=opacity,
                    visible=visible,
                    group=g,
                    hatching=hatching,
                    halo=halo,
                    occlusion=occlusion,
                    color=color if color is not None else part.color or PALETTE[(self._added + i) % len(PALETTE)],
                    kind=part.kind,
                    source=ref,
                    vertex_colors=part.vertex_colors,
                    color_scale=part.color_scale,
                )
            )
        if groups is not None:
            for s, path in group_paths(groups, structures).items():
                object.__setattr__(s, "group", s._check_group("/".join(x for x in (group, path) if x)))
        warn_mixed_units(structures, list(self._structures.values()))
        self._added += len(structures)
        first = not self._structures
        for s in structures:
            object.__setattr__(s, "_owner", self)
            self._structures[s.name] = s
        if self._auto_camera:
            self._fitting = True
            try:
                if first:
                    gltf = isinstance(source, (str, Path)) and str(source).lower().endswith((".glb", ".gltf"))
                    self.camera.set(up="y" if gltf else "z")
                self.camera.fit(self)
            finally:
                self._fitting = False
        self._changed(self, "structures")
        return structures

    def add_labels(
        self,
        volume,
        affine=None,
        spacing=None,
        names=None,
        table=None,
        labels=None,
        space="RAS",
        smoothing: float = 0.5,
        fill_cavities: bool = True,
        **style,
    ) -> list[Structure]:
        """Add one smooth closed surface per label of a label map (a segmentation or an atlas).

        volume : a NIfTI (.nii, .nii.gz) or FreeSurfer (.mgz) file, a NRRD file (3D Slicer's .nrrd /
            .seg.nrrd), a nibabel image, or a 3D integer array indexed ``[i, j, k]``
        affine : for an array, the (4, 4) matrix taking ``(i, j, k, 1)`` to world millimetres; or
        spacing : for an array, the voxel size in mm (one number or three)
        space : the frame of an array's affine, "RAS" or "LPS"; surfaces are placed in RAS (files say
            their own frame: NIfTI is RAS, NRRD's LPS is converted)
        names : {value: name}; table : a FreeSurfer LUT, a 3D Slicer colour table (.ctbl, .txt, .csv) or a
            value/name/colour TSV — names and colours per value
        labels : the values (or names) to surface; default every non-zero value
        smoothing : 0 (the voxel staircase) … 1, 3D Slicer's smoothing factor
        fill_cavities : a label with other labels inside it (a body around its organs) becomes one outer
            shell; False keeps the inner shells around the cavities too
        style : gamma, color (overrides the table's), opacity, group, … as for `add`

        Returns the structures added, one per label, each enclosing its voxels (the volume is kept within a
        few percent). Raises LoadError naming the value or file at fault; the scene is then unchanged.
        """
        given = {"affine": affine, "spacing": spacing, "names": names, "labels": labels}
        options = {k: v for k, v in given.items() if v is not None}
        if table is not None:
            options["table"] = str(table)
        if str(space).upper() != "RAS":
            options["space"] = space
        if smoothing != 0.5:
            options["smoothing"] = smoothing
        if not fill_cavities:
            options["fill_cavities"] = False
        return self.add(volume, **options, **style)

    def add_pocket(self, ligand: str, distance: float = 5.0, source=None, **style) -> Structure:
        """Add the binding pocket of a ligand: the patch of the protein's surface that belongs to the residues
        with an atom within `distance` Å of the ligand's atoms, as its own structure with its own Γ (the
        paper's domain experts asked for cavities apart from the rest of the protein).

        ligand : a ligand structure of this scene (``"1hvr_XK2"``) or its residue name (``"XK2"``)
        source : the structure file, if the ligand's molecule is not in the scene (or to pick one)
        style : gamma, color, opacity, group, … as for `add`

        The residues are `sline_widget.io.molecules.pocket_residues(path, ligand, distance)`.
        Raises LoadError for a ligand that does not exist (naming the ones that do).
        """
        options = {}
        if source is None:
            # (structure, its file source) of the ligands read from files
            ligands = [(s, s.source) for s in self if s.kind == "ligand" and s.source and "path" in s.source]
            exact = [(s, src) for s, src in ligands if ligand in (s.name, src["part"])]
            candidates = exact or [(s, src) for s, src in ligands if f"_{ligand}" in src["part"]] or ligands
            files = list(dict.fromkeys(src["path"] for _, src in candidates))
            if not files:
                raise LoadError(
                    f"no ligand {ligand!r} in the scene (its ligands: "
                    f"{[s.name for s in self if s.kind == 'ligand'] or 'none'}); add the structure "
                    "file first or pass add_pocket(..., source=path)"
                )
            if len(files) > 1:
                raise LoadError(f"ligand {ligand!r} may be in several files {files}; pass source=path")
            source = files[0]
            if exact:
                ligand = exact[0][1]["part"]  # the reader's own name for it
            options = {
                k: v
                for k, v in candidates[0][1].get("options", {}).items()
                if k in ("probe", "spacing", "waters", "hydrogens")
            }
        return self.add(source, pocket=str(ligand), distance=distance, **options, **style)[0]

    def remove(self, name: str) -> None:
        """Remove a structure, or every member of a group."""
        target = self[name]
        for s in [target] if isinstance(target, Structure) else target.members:
            del self._structures[s.name]
            self._labels.pop(s.name, None)
            object.__setattr__(s, "_owner", None)
        self._changed(self, "structures")

    def __delitem__(self, name: str) -> None:
        self.remove(name)

    def __getitem__(self, name: str) -> Structure | Group:
        if name in self._structures:
            return self._structures[name]
        key = "/".join(p for p in str(name).split("/") if p)
        members = [s for s in self if s.group and f"/{key}/" in f"/{s.group}/"]
        if members:
            return Group(key, members)
        raise KeyError(
            f"no structure or group named {name!r}; structures: {self.names[:12]}" + (" …" if len(self) > 12 else "")
        )

    def __contains__(self, name) -> bool:
        try:
            self[name]
            return True
        except KeyError:
            return False

    def __iter__(self) -> Iterator[Structure]:
        return iter(list(self._structures.values()))

    def __len__(self) -> int:
        return len(self._structures)

    @property
    def names(self) -> list[str]:
        return list(self._structures)

    @property
    def groups(self) -> list[str]:
        """Every group path and its ancestors, in the order first seen."""
        seen: dict[str, None] = {}
        for s in self:
            if s.group:
                parts = s.group.split("/")
                for i in range(1, len(parts) + 1):
                    seen.setdefault("/".join(parts[:i]), None)
        return list(seen)

    def set_groups(self, groups: dict) -> Scene:
        """Regroup structures already in the scene by a group tree (as `add`'s ``groups=``), all or nothing:
        ``scene.set_groups({"organs": {"liver": ["VH_M_liver_*"]}, "bones": ["VH_F_*bone*", "VH_F_sacrum"]})``.
        Structures the tree does not name keep their group. Raises ValueError naming an entry that matches no
        structure; the scene is then unchanged."""
        paths = group_paths(groups, list(self))
        changed = {s: path for s, path in paths.items() if s.group != path}
        for s, path in changed.items():
            object.__setattr__(s, "group", s._check_group(path))
        if changed:
            self._changed(self, "structures")
        return self

    def group_tree(self) -> dict:
        """The groups as nested dicts, each holding its subgroups and, under ``"structures"``, its members'
        names; the top level's ``"structures"`` are the ungrouped ones — the tree the widget's panel shows."""
        tree: dict = {"structures": []}
        for s in self:
            node = tree
            for part in s.group.split("/") if s.group else []:
                node = node.setdefault(part, {"structures": []})
            node["structures"].append(s.name)
        return tree

    def __repr__(self):
        return f"Scene({len(self)} structures: {', '.join(self.names[:6])}{' …' if len(self) > 6 else ''})"

    # -- JSON -----------------------------------------------------------------------------------------
    def to_json(self, indent: int | None = 2, relative_to=None, names_only: bool = False) -> str:
        """Everything but the mesh data. File sources are referenced by absolute path; with `relative_to` (a
        folder) by their path from it, as `save` does, so that a folder of files and their scene can move; with
        `names_only` by their file names alone (what a shared figure carries)."""
        folder = None if relative_to is None else Path(relative_to).expanduser().resolve()

        def path_of(path: str) -> str:
            return Path(path).name if names_only else _relative(path, folder) if folder else path

        structures = []
        for s in self:
            d = s.style()
            src = s.source
            d["source"] = {**src, "path": path_of(src["path"])} if src is not None and "path" in src else src
            structures.append(d)
        data = {
            "format": "sline-widget.scene",
            "version": 1,
            "background": to_hex(self.background),
            "frame": self.frame,
            "camera": self.camera.state(),
            "views": self.views.state(),
            "light": self.light.state(),
            "structures": structures,
        }
        if self._labels:
            data["labels"] = [label.state() for label in self._labels.values()]
        return json.dumps(data, indent=indent)

    def save(self, path) -> Path:
        """Write the scene as JSON, its files referenced relative to the scene file's folder."""
        path = Path(path).expanduser()
        if not path.parent.exists():
            raise ValueError(f"{path}: the folder {path.parent} does not exist")
        path.write_text(self.to_json(relative_to=path.parent) + "\n", encoding="utf-8")
        return path

    @classmethod
    def load(cls, path, meshes: dict | None = None) -> Scene:
        """Read a scene written by `save`: relative file paths in it are taken from the scene file's folder."""
        path = Path(path).expanduser()
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise LoadError(f"{path}: cannot be read as a scene file ({type(e).__name__})") from None
        return cls._from_text(text, meshes, path.resolve().parent, str(path))

    @classmethod
    def from_json(cls, text: str, meshes: dict | None = None, folder=None) -> Scene:
        """Rebuild a scene saved by `to_json`, reloading each file once.

        meshes : sources for structures that were added from memory, by structure name.
        folder : where relative file paths in `text` start from (`load` takes the scene file's folder).

        Only the fields `to_json` writes are taken, each checked as its setter checks it: anything else is a
        LoadError naming the field and the value, and no scene is made.
        """
        return cls._from_text(
            text, meshes, None if folder is None else Path(folder).expanduser().resolve(), "scene JSON"
        )

    @classmethod
    def _from_text(cls, text, meshes, folder: Path | None, where: str) -> Scene:
        try:
            data = json.loads(text)
        except (TypeError, json.JSONDecodeError) as e:
            raise LoadError(f"{where}: not valid JSON ({e})") from None
        except RecursionError:
            raise LoadError(f"{where}: nested too deeply to be a scene") from None
        if not isinstance(data, dict) or data.get("format") != "sline-widget.scene":
            raise LoadError(f"{where}: not a sline-widget scene (no 'format': 'sline-widget.scene')")
        try:
            return cls._from_data(data, meshes or {}, folder, where)
        except LoadError:
            raise
        except (KeyError, TypeError, ValueError) as e:
            raise LoadError(f"{where}: {_message(e)}") from None

    @classmethod
    def _from_data(cls, data: dict, meshes: dict, folder: Path | None, where: str) -> Scene:
        from . import io

        _known(data, "the scene", _SCENE_KEYS, required=("format", "structures"))
        if data.get("version", 1) != 1:
            raise ValueError(f"version {data['version']!r} is not one this sline-widget reads (1)")
        entries = data["structures"]
        if not isinstance(entries, list):
            raise ValueError(f"'structures' must be a list, got {type(entries).__name__}")
        for d in entries:
            _known(d, "a structure", _STRUCTURE_KEYS, required=_STRUCTURE_REQUIRED)
            if not isinstance(d["name"], str) or not d["name"]:
                raise ValueError(f"a structure's name must be a non-empty string, got {d['name']!r}")
        names = [d["name"] for d in entries]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"two structures are named {twice[0]!r}; names must be unique")
        # everything that needs no file first, so a bad field fails before any surfacing
        scene = cls(background=data.get("background", "white"))
        camera = data.get("camera", {})
        light = data.get("light", {})
        for what, value in (("camera", camera), ("light", light)):
            if not isinstance(value, dict):
                raise ValueError(f"'{what}' must be an object of {what} fields, got {value!r}")
        scene.camera.set(**camera)
        scene.light.set(**light)
        scene.frame = data.get("frame", "RAS")
        views = data.get("views", {})
        if not isinstance(views, dict):
            raise ValueError(f"'views' must be an object {{name: camera fields}}, got {views!r:.80}")
        for name, state in views.items():
            _known(state, f"view {name!r}", Camera._checked_fields)
            scene.views[name] = state
        sources = [_source(d, folder) for d in entries]
        styles = [_style_of(d) for d in entries]
        loaded: dict[tuple, dict[str, io.Part]] = {}
        built = []
        for d, src, style in zip(entries, sources, styles):
            if "path" in src:
                options = src.get("options", {})
                key = (src["path"], json.dumps(options, sort_keys=True))
                if key not in loaded:
                    loaded[key] = {p.name: p for p in io.load(src["path"], **options)}
                part = loaded[key].get(src["part"])
                if part is None:
                    raise LoadError(
                        f"{src['path']}: has no part {src['part']!r} any more (it has {sorted(loaded[key])[:8]})"
                    )
            elif d["name"] in meshes:
                part = io.load(meshes[d["name"]], name=d["name"])[0]
            else:
                raise LoadError(
                    f"{where}: structure {d['name']!r} was added from memory and its mesh is not "
                    f"saved; pass it as from_json(text, meshes={{{d['name']!r}: ...}})"
                )
            mesh = scaled(part.mesh, src["scale"], d["name"]) if "scale" in src else part.mesh
            built.append(
                Structure(
                    d["name"],
                    mesh,
                    kind=d.get("kind", part.kind),
                    source=src,
                    vertex_colors=part.vertex_colors,
                    color_scale=part.color_scale,
                    **style,
                )
            )
        for s in built:
            object.__setattr__(s, "_owner", scene)
            scene._structures[s.name] = s
        scene._added = len(built)
        scene._auto_camera = False
        labels = data.get("labels", [])
        if not isinstance(labels, list):
            raise ValueError(f"'labels' must be a list of labels, got {labels!r:.80}")
        for d in labels:
            _known(d, "a label", ("name", "text", "color", "size"), required=("name",))
            if d["name"] not in scene._structures:
                raise ValueError(f"a label is on {d['name']!r}, which is not a structure of the scene")
            scene.label(d["name"], d.get("text"), d.get("color", "#1a1a1a"), d.get("size", LABEL_SIZE))
        return scene


_SCENE_KEYS = ("format", "version", "background", "frame", "camera", "views", "light", "structures", "labels")
_STRUCTURE_KEYS = ("name", *Structure._checked_fields, "kind", "source")
_STRUCTURE_REQUIRED = ("name", "gamma", "color", "opacity", "visible")
_KINDS = ("surface", "chain", "ligand", "pocket")


def _message(e: Exception) -> str:
    return str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)


def _known(d, what: str, keys, required=()) -> None:
    """`d` is a JSON object with only `keys`, among them all of `required`."""
    if not isinstance(d, dict):
        raise ValueError(f"{what} must be an object, got {d!r:.80}")
    unknown = sorted(set(d) - set(keys))
    if unknown:
        raise ValueError(f"{what} has unknown fields {unknown}; known are {list(keys)}")
    missing = [k for k in required if k not in d]
    if missing:
        raise ValueError(f"{what} lacks the fields {missing}" + (f" (in {d['name']!r})" if "name" in d else ""))


def _style_of(d: dict) -> dict:
    """A saved structure's style, checked strictly: Γ outside [0, 5] is an error here, not clamped."""
    name = d["name"]
    if d.get("kind", "surface") not in _KINDS:
        raise ValueError(f"kind of {name!r} must be one of {_KINDS}, got {d['kind']!r}")
    style = {
        "gamma": number(d["gamma"], f"gamma of {name!r}", 0.0, 5.0),
        "color": d["color"],
        "line_color": d.get("line_color", "#1a1a1a"),
        "opacity": d["opacity"],
        "visible": d["visible"],
        "group": d.get("group"),
        "hatching": d.get("hatching", "lines"),
        "halo": d.get("halo", 0.6),
        "line_width": d.get("line_width", 1.0),
        "occlusion": d.get("occlusion", 0.0),
    }
    if style["group"] is not None and not isinstance(style["group"], str):
        raise ValueError(f"group of {name!r} must be a string or null, got {style['group']!r}")
    Structure(name, None, **style)  # type: ignore[arg-type]  # every setter's check, without a mesh
    return style


def _source(d: dict, folder: Path | None) -> dict:
    """A saved structure's source: {"path", "part", "options"} (a relative path starts at `folder`) or
    {"memory"}."""
    name, src = d["name"], d.get("source") or {"memory": d["name"]}
    if isinstance(src, dict) and "path" in src:
        _known(src, f"the source of {name!r}", ("path", "part", "options", "scale"), required=("path", "part"))
        if not isinstance(src["path"], str) or not isinstance(src["part"], str):
            raise ValueError(f"the source of {name!r} needs a path and a part that are strings, got {src!r:.120}")
        options = src.get("options", {})
        if not isinstance(options, dict):
            raise ValueError(f"the options of {name!r} must be an object, got {options!r:.80}")
        path = Path(src["path"]).expanduser()
        if not path.is_absolute():
            if folder is None:
                raise ValueError(
                    f"the source of {name!r} is the relative path {src['path']!r}; read the scene "
                    f"with Scene.load(path), or pass from_json(text, folder=...) to say where it "
                    f"starts"
                )
            path = folder / path
        return {"path": str(path), "part": src["part"], "options": options, **_scale_of(src, name)}
    _known(src, f"the source of {name!r}", ("memory", "scale"), required=("memory",))
    return {"memory": name, **_scale_of(src, name)}


def _scale_of(src: dict, name: str) -> dict:
    if "scale" not in src:
        return {}
    scale = number(src["scale"], f"the scale of {name!r}")
    if not scale > 0:
        raise ValueError(f"the scale of {name!r} must be positive, got {scale!r}")
    return {"scale": scale}


def scaled(mesh: Mesh, scale: float, where: str) -> Mesh:
    """`mesh` with its vertices times `scale` (already cleaned: only checked again)."""
    return Mesh.from_arrays(mesh.vertices * scale, mesh.faces, where=where, clean=False)


def extent(structures) -> float:
    """The diagonal of the box around `structures`' meshes."""
    b = np.stack([s.mesh.bounds for s in structures])
    return float(np.linalg.norm(b[:, 1].max(axis=0) - b[:, 0].min(axis=0)))


def warn_mixed_units(added: list, rest: list) -> None:
    """`UnitsWarning` when the parts of one `add` and the structures already there differ in size by more
    than MIXED_UNITS times (compared as sources: parts of one file keep their sizes, a vessel beside an
    organ)."""
    if not added or not rest:
        return
    new, old = extent(added), extent(rest)
    if max(new, old) <= MIXED_UNITS * min(new, old):
        return
    what = f"{added[0].name} is" if len(added) == 1 else f"{added[0].name} and {len(added) - 1} more are"
    factor = old / new
    warnings.warn(
        UnitsWarning(
            f"{what} {new:.3g} across and the rest of the scene {old:.3g}, {max(factor, 1 / factor):.0f} times "
            f"{'smaller' if factor > 1 else 'larger'}: are they in different units (metres, millimetres, "
            f"ångström)? Scene.add(..., scale=) converts a file's units to the scene's"
        ),
        stacklevel=_outside_the_package(),
    )


def _outside_the_package() -> int:
    """The stacklevel of `warnings.warn` called here that names the first caller outside sline_widget (the
    user's add, not add_labels' or the command line's)."""
    frame: Any = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_globals.get("__name__", "").split(".")[0] == "sline_widget":
        frame, level = frame.f_back, level + 1
    return level


def _relative(path: str, folder: Path) -> str:
    """`path` from `folder` with forward slashes (absolute where there is no relative way, as across drives)."""
    import os

    try:
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:
        return path
