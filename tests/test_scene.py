import json
import warnings

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from conftest import DATA, needs_data


def two_spheres():
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3), name="a", group="cells/left")
    scene.add(trimesh.creation.icosphere(3).apply_translation((3, 0, 0)), name="b", group="cells/right")
    return scene


def test_add_returns_structures_with_style():
    scene = sw.Scene()
    (s,) = scene.add(trimesh.creation.box(), name="box", gamma=2.5, color="steelblue", opacity=0.5)
    assert s.name == "box" and s.gamma == 2.5 and s.opacity == 0.5 and s.visible
    assert s.color == pytest.approx((70 / 255, 130 / 255, 180 / 255), abs=1e-6)
    assert len(scene) == 1 and list(scene) == [s] and scene["box"] is s


def test_palette_gives_distinct_colours():
    scene = two_spheres()
    assert scene["a"].color != scene["b"].color


@pytest.mark.parametrize("value, expected", [("#ff0000", (1, 0, 0)), ("red", (1, 0, 0)), ((0, 0.5, 1), (0, 0.5, 1))])
def test_colour_forms(value, expected):
    scene = two_spheres()
    scene["a"].color = value
    assert scene["a"].color == pytest.approx(expected, abs=1e-3)


@pytest.mark.parametrize(
    "attr, value",
    [
        ("color", "notacolour"),
        ("color", (2, 0, 0)),
        ("opacity", 1.5),
        ("opacity", "x"),
        ("gamma", float("nan")),
        ("gamma", "high"),
        ("visible", "yes"),
    ],
)
def test_bad_style_is_rejected_and_nothing_changes(attr, value):
    scene = two_spheres()
    before = scene["a"].style()
    with pytest.raises(ValueError, match=attr):
        setattr(scene["a"], attr, value)
    assert scene["a"].style() == before


def test_gamma_is_clamped():
    scene = two_spheres()
    scene["a"].gamma = 7
    scene["b"].gamma = -1
    assert (scene["a"].gamma, scene["b"].gamma) == (5.0, 0.0)


def test_bad_style_in_add_adds_nothing():
    scene = two_spheres()
    with pytest.raises(ValueError):
        scene.add(trimesh.creation.box(), name="box", color="nope")
    assert scene.names == ["a", "b"]


def test_groups_set_all_members_and_validate_first():
    scene = two_spheres()
    assert scene.groups == ["cells", "cells/left", "cells/right"]
    group = scene["cells"]
    assert isinstance(group, sw.Group) and len(group) == 2
    group.gamma = 1.0
    assert scene["a"].gamma == scene["b"].gamma == 1.0 == group.gamma
    scene["left"].opacity = 0.3  # a nested name alone finds its group
    assert scene["a"].opacity == 0.3 and scene["b"].opacity == 1.0 and scene["cells"].opacity is None
    with pytest.raises(ValueError):
        group.opacity = 3
    assert scene["a"].opacity == 0.3


def test_duplicate_names_are_made_unique():
    scene = sw.Scene()
    scene.add(trimesh.creation.box(), name="box")
    (second,) = scene.add(trimesh.creation.box(), name="box")
    assert second.name == "box_2" and len(scene) == 2


def test_remove_and_del():
    scene = two_spheres()
    scene.remove("a")
    assert scene.names == ["b"]
    del scene["cells"]
    assert len(scene) == 0
    with pytest.raises(KeyError, match="nope"):
        scene.remove("nope")


def test_observers_see_changes():
    scene = two_spheres()
    seen = []
    scene.observe(lambda sc, obj, what: seen.append(what))
    scene["a"].gamma = 3
    scene["a"].gamma = 3  # no change, no event
    scene.camera.orbit(10, 0)
    scene.background = "black"
    scene.camera.set(fov=20, distance=4)
    assert seen == ["gamma", "azimuth", "background", "camera"]


def test_camera_fits_the_scene_and_keeps_direction():
    scene = two_spheres()  # spheres of radius 1 at x=0 and x=3
    cam = scene.camera
    # centred on screen: the two spheres' centres project symmetrically about the frame's centre
    (xa, ya), (xb, yb) = cam.project([(0, 0, 0), (3, 0, 0)], 800, 600)
    assert (xa + xb) / 2 == pytest.approx(400, abs=0.5) and ya == pytest.approx(yb, abs=1e-6)
    cam.set(azimuth=40, elevation=10)
    cam.fit(scene["b"])
    assert cam.target == pytest.approx((3, 0, 0), abs=0.05) and cam.azimuth == 40


def off_centre_mesh():
    """A lopsided shape: a long box with a ball on one end, so its screen box is not centred on its 3D box."""
    box = trimesh.creation.box((4.0, 1.0, 0.6))
    ball = trimesh.creation.icosphere(3, radius=1.2).apply_translation((2.5, 0.4, 0.8))
    return trimesh.util.concatenate([box, ball])


@pytest.mark.parametrize("orthographic", [False, True])
@pytest.mark.parametrize("view", [(0, 15), (35, 60), (200, -50), (90, 0)])
def test_camera_fit_spans_nine_tenths_of_the_smaller_side(orthographic, view):
    # before: the enclosing sphere filled the field of view, the screen box 50–80% of the smaller side
    scene = sw.Scene()
    scene.add(off_centre_mesh(), name="m")
    scene.camera.set(azimuth=view[0], elevation=view[1], orthographic=orthographic)
    scene.camera.fit(scene)
    for w, h in ((800, 600), (600, 600), (1200, 500)):
        p = scene.camera.project(scene["m"].mesh.vertices, w, h)
        extent = np.ptp(p, axis=0)
        assert max(extent) / min(w, h) == pytest.approx(0.9, abs=0.005), (w, h, extent)
        assert (p.max(axis=0) + p.min(axis=0)) / 2 == pytest.approx((w / 2, h / 2), abs=0.5)
    portrait = scene.camera.fit(scene, aspect=0.5).project(scene["m"].mesh.vertices, 300, 600)
    assert max(np.ptp(portrait, axis=0)) / 300 == pytest.approx(0.9, abs=0.005)
    assert max(np.ptp(scene.camera.fit(scene, fill=0.5).project(scene["m"].mesh.vertices, 400, 400), axis=0)) == (
        pytest.approx(200, abs=2)
    )


def test_camera_conventions():
    cam = sw.Camera(azimuth=0, elevation=0, distance=5)
    assert cam.eye == pytest.approx((0, -5, 0))  # z up: from the front (−y)
    cam.up = "y"
    assert cam.eye == pytest.approx((0, 0, 5))  # y up (glTF): from +z
    cam.set(up="z", elevation=90)
    view = cam.view_matrix()
    assert np.isfinite(view).all()  # looking straight down is well defined
    assert view[:3, :3] @ view[:3, :3].T == pytest.approx(np.eye(3), abs=1e-12)
    p = view @ np.array([0, 0, 0, 1.0])
    assert p[:3] == pytest.approx((0, 0, -5))


@pytest.mark.parametrize(
    "field, value", [("distance", -1), ("fov", 0), ("target", (1, 2)), ("azimuth", float("nan")), ("up", "x")]
)
def test_bad_camera_values(field, value):
    cam = sw.Camera()
    before = cam.state()
    with pytest.raises(ValueError, match=field):
        cam.set(**{field: value})
    assert cam.state() == before


def test_gltf_scene_is_y_up(tmp_path):
    path = tmp_path / "ball.glb"
    trimesh.creation.icosphere(2).export(path)
    scene = sw.Scene()
    scene.add(path)
    assert scene.camera.up == "y"


def test_json_round_trip_of_files_and_memory(tmp_path):
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(2).export(path)
    scene = sw.Scene(background="#202020")
    scene.add(path, gamma=1.5, color="gold", group="demo")
    scene.add(trimesh.creation.box(), name="box", opacity=0.4)
    scene.camera.set(azimuth=33, elevation=-12, fov=25, orthographic=True)
    scene.light.specular = 0.5
    text = scene.to_json()
    data = json.loads(text)
    assert data["structures"][0]["source"]["path"] == str(path.resolve())

    with pytest.raises(sw.LoadError, match="box"):
        sw.Scene.from_json(text)
    again = sw.Scene.from_json(text, meshes={"box": trimesh.creation.box()})
    assert again.to_json() == text
    assert np.array_equal(again["ball"].mesh.vertices, scene["ball"].mesh.vertices)
    assert again.background == scene.background and again.camera.state() == scene.camera.state()


def test_from_json_errors_name_the_problem(tmp_path):
    with pytest.raises(sw.LoadError, match="not valid JSON"):
        sw.Scene.from_json("{nope")
    with pytest.raises(sw.LoadError, match="not a sline-widget scene"):
        sw.Scene.from_json("{}")
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(2).export(path)
    scene = sw.Scene()
    scene.add(path)
    text = scene.to_json()
    path.unlink()
    with pytest.raises(sw.LoadError, match=r"ball.stl"):
        sw.Scene.from_json(text)


@needs_data
def test_json_round_trip_of_a_glb_atlas():
    scene = sw.Scene()
    scene.add(DATA / "organs_hubmap" / "VH_M_Kidney_L.glb", gamma=2)
    scene[scene.groups[0]].opacity = 0.7
    again = sw.Scene.from_json(scene.to_json())
    assert again.names == scene.names and again.to_json() == scene.to_json()


def test_hatching_style_and_halo():
    scene = two_spheres()
    scene["a"].hatching = "stipple"
    scene["cells"].halo = 0.3
    assert scene["a"].hatching == "stipple" and scene["b"].halo == 0.3
    with pytest.raises(ValueError, match="hatching"):
        scene["a"].hatching = "crosshatch"
    with pytest.raises(ValueError, match="halo"):
        scene["a"].halo = 2
    again = sw.Scene.from_json(
        scene.to_json(), meshes={"a": trimesh.creation.icosphere(3), "b": trimesh.creation.icosphere(3)}
    )
    assert again["a"].hatching == "stipple" and again["b"].halo == 0.3


def test_add_takes_the_hatching_style_and_halo_and_checks_them_before_loading():
    scene = sw.Scene()
    (s,) = scene.add(trimesh.creation.icosphere(2), name="dots", hatching="stipple", halo=0.2)
    assert s.hatching == "stipple" and s.halo == 0.2
    for bad, match in (({"hatching": "crosshatch"}, "hatching"), ({"halo": 1.5}, "halo")):
        with pytest.raises(ValueError, match=match):
            scene.add(trimesh.creation.icosphere(2), name="x", **bad)
    assert scene.names == ["dots"]


def test_a_file_is_drawn_illustrative_by_default_and_a_mesh_in_memory_as_phong(tmp_path):
    # before: Γ 5, plain Phong, for every source
    from sline_widget.stages import FILE_GAMMA

    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(path)
    scene = sw.Scene()
    (from_file,) = scene.add(path)
    (from_str,) = scene.add(str(path), name="again")
    (in_memory,) = scene.add(trimesh.creation.icosphere(2), name="arrays")
    (given,) = scene.add(path, name="given", gamma=5)
    assert from_file.gamma == from_str.gamma == FILE_GAMMA and 0 < FILE_GAMMA < 4
    assert in_memory.gamma == 5.0 and given.gamma == 5.0


def test_structures_a_hundred_times_apart_in_size_warn_and_scale_converts(tmp_path):
    # the README's notebook put a liver in metres (0.33 across) beside a protein in ångström (83): no warning
    ball = trimesh.creation.icosphere(2, radius=0.15)  # an organ in metres
    protein = trimesh.creation.icosphere(2, radius=40.0)  # a protein in ångström
    scene = sw.Scene()
    scene.add(ball, name="organ")
    with pytest.warns(sw.UnitsWarning, match=r"protein is 139 across.*267 times larger.*scale="):
        scene.add(protein, name="protein")
    assert issubclass(sw.UnitsWarning, UserWarning)
    with pytest.warns(sw.UnitsWarning, match="smaller"):
        scene.add(trimesh.creation.icosphere(2, radius=0.1), name="speck")  # against the 80 of the rest

    quiet = sw.Scene()
    quiet.add(ball, name="organ")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet.add(trimesh.creation.icosphere(2, radius=1.0), name="near")  # 6.7 times: the same units
        (scaled,) = quiet.add(protein, name="protein", scale=1e-3)  # 0.14 across beside the 0.5 of the rest
    assert np.ptp(scaled.mesh.bounds, axis=0) == pytest.approx([0.08] * 3, rel=1e-6)
    assert scaled.mesh.vertices == pytest.approx(protein.vertices * 1e-3)

    path = tmp_path / "protein.obj"
    protein.export(path)
    quiet.add(path, name="from_file", scale=0.002)
    again = sw.Scene.from_json(quiet.to_json(), meshes={"organ": ball, "near": ball, "protein": protein})
    assert again["from_file"].mesh.bounds == pytest.approx(quiet["from_file"].mesh.bounds)
    assert again["protein"].mesh.bounds == pytest.approx(scaled.mesh.bounds)
    for bad in (0, -1, float("nan")):
        with pytest.raises(ValueError, match="scale"):
            quiet.add(protein, name="bad", scale=bad)
