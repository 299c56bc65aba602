"""Property-based tests (hypothesis) on random meshes and random scene edits: a mesh is refused with a
LoadError or gives finite fields; rendering never raises; the same input gives the same pixels; a refused edit
changes nothing and an accepted one survives the JSON round trip."""

import json
import math

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sline_widget as sw
from sline_widget.errors import LoadError

FEW = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])

finite = st.floats(-1e3, 1e3, allow_nan=False)
anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10, 10),
    st.text(max_size=4),
    st.none(),
    st.booleans(),
    st.lists(st.floats(0, 1), max_size=4),
)


@st.composite
def bumpy_spheres(draw):
    """An icosphere with its vertices moved at random, scaled and placed anywhere a scene may lie."""
    base = trimesh.creation.icosphere(draw(st.integers(1, 2)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    noise = draw(st.floats(0, 0.3))
    scale = 10.0 ** draw(st.floats(-6, 6))
    offset = np.array([draw(finite) for _ in range(3)]) * 10.0 ** draw(st.floats(0, 6))
    v = base.vertices * (1 + noise * rng.standard_normal((len(base.vertices), 1))) * scale + offset
    return v, base.faces


@st.composite
def soups(draw):
    """Random vertices and random triangles over them: degenerate, non-manifold, anything."""
    n = draw(st.integers(3, 24))
    v = np.array(draw(st.lists(st.tuples(finite, finite, finite), min_size=n, max_size=n)))
    f = np.array(draw(st.lists(st.tuples(*[st.integers(0, n - 1)] * 3), min_size=1, max_size=40)))
    return v, f


def render_twice(scene):
    a = sw.render(scene, 40, 32)
    b = sw.render(scene, 40, 32)
    assert np.array_equal(a, b), "the same scene gave different pixels"
    return a


@FEW
@given(mesh=st.one_of(bumpy_spheres(), soups()), gamma=st.floats(0, 5))
def test_a_random_mesh_is_refused_or_draws_with_finite_fields(mesh, gamma):
    try:
        m = sw.Mesh.from_arrays(*mesh)
    except LoadError as e:
        assert str(e).startswith("arrays")
        return
    fields = m.render_fields(show_progress=False)
    for name in ("normals", "k1", "k2", "e1", "dcurv"):
        assert np.isfinite(getattr(fields, name)).all(), name
    scene = sw.Scene()
    scene.add(m, name="m", gamma=gamma)
    render_twice(scene)


EDITS = ("gamma", "opacity", "color", "line_color", "visible", "hatching", "halo", "group")


@st.composite
def edits(draw):
    kind = draw(st.sampled_from(("style", "camera", "light", "remove", "background", "frame", "bookmark", "view")))
    if kind == "style":
        return (
            kind,
            draw(st.sampled_from(("a", "b", "g", "nobody"))),
            draw(st.sampled_from(EDITS)),
            draw(st.one_of(anything, st.floats(0, 5), st.sampled_from(("lines", "stipple", "red", "#00ff00", "x/y")))),
        )
    if kind == "camera":
        field = draw(st.sampled_from(("azimuth", "elevation", "distance", "fov", "orthographic", "target", "up")))
        return kind, None, field, draw(st.one_of(anything, st.floats(-400, 400), st.sampled_from(("y", "z"))))
    if kind == "light":
        return kind, None, draw(st.sampled_from(("ambient", "diffuse", "specular", "shininess"))), draw(anything)
    if kind == "remove":
        return kind, draw(st.sampled_from(("a", "b", "g", "nobody"))), None, None
    if kind == "frame":
        return kind, None, None, draw(st.one_of(anything, st.sampled_from(("RAS", "LPS"))))
    if kind in ("bookmark", "view"):
        name = draw(st.one_of(st.sampled_from(("overview", "anterior", "superior", "", "nowhere")), anything))
        fields = st.dictionaries(
            st.sampled_from(("azimuth", "elevation", "distance", "fov", "target", "zoom")),
            st.one_of(anything, st.floats(-400, 400)),
            max_size=3,
        )
        return kind, name, None, draw(st.one_of(st.just("camera"), fields, anything))
    return kind, None, None, draw(anything)


def apply(scene, edit):
    kind, name, field, value = edit
    if kind == "style":
        setattr(scene[name], field, value)
    elif kind == "camera":
        scene.camera.set(**{field: value})
    elif kind == "light":
        scene.light.set(**{field: value})
    elif kind == "remove":
        scene.remove(name)
    elif kind == "frame":
        scene.frame = value
    elif kind == "bookmark":
        scene.views[name] = scene.camera if value == "camera" else value
    elif kind == "view":
        scene.show_view(name)
    else:
        scene.background = value


@FEW
@given(st.lists(edits(), min_size=1, max_size=12))
def test_random_edits_apply_whole_or_not_at_all_and_round_trip(sequence):
    scene = sw.Scene()
    meshes = {"a": trimesh.creation.icosphere(2), "b": trimesh.creation.box()}
    scene.add(meshes["a"], name="a", group="g")
    scene.add(meshes["b"], name="b", group="g")
    for edit in sequence:
        before = scene.to_json()
        try:
            apply(scene, edit)
        except (ValueError, KeyError, AttributeError):
            assert scene.to_json() == before, f"{edit} was refused but changed the scene"
    data = json.loads(scene.to_json())
    assert all(math.isfinite(v) for v in data["light"].values())
    again = sw.Scene.from_json(scene.to_json(), meshes={s.name: meshes[s.name] for s in scene})
    assert again.to_json() == scene.to_json()
    if len(scene):
        render_twice(scene)


@pytest.mark.parametrize("seed", range(3))
def test_a_random_soup_in_a_file_loads_or_says_why(tmp_path, seed):
    rng = np.random.default_rng(seed)
    path = tmp_path / "soup.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in rng.normal(size=(12, 3))]
    lines += [f"f {a} {b} {c}" for a, b, c in rng.integers(1, 14, size=(20, 3))]  # some out of range
    path.write_text("\n".join(lines) + "\n")
    try:
        sw.Scene().add(path)
    except LoadError as e:
        assert "soup.obj" in str(e)
