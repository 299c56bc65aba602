import json
import warnings

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.scene import interpolate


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


def test_line_width_factor_is_checked_set_on_groups_and_saved():
    scene = two_spheres()
    assert scene["a"].line_width == 1.0
    scene["cells"].line_width = 2.5
    assert scene["a"].line_width == scene["b"].line_width == 2.5
    for bad in (0, -1, 11, float("nan"), "thick", None):
        with pytest.raises(ValueError, match="line_width"):
            scene["a"].line_width = bad
    scene["b"].line_width = 0.5
    again = sw.Scene.from_json(
        scene.to_json(), meshes={"a": trimesh.creation.icosphere(3), "b": trimesh.creation.icosphere(3)}
    )
    assert again["a"].line_width == 2.5 and again["b"].line_width == 0.5


def test_add_takes_the_hatching_style_and_halo_and_checks_them_before_loading():
    scene = sw.Scene()
    (s,) = scene.add(trimesh.creation.icosphere(2), name="dots", hatching="stipple", halo=0.2)
    assert s.hatching == "stipple" and s.halo == 0.2
    for bad, match in (({"hatching": "crosshatch"}, "hatching"), ({"halo": 1.5}, "halo")):
        with pytest.raises(ValueError, match=match):
            scene.add(trimesh.creation.icosphere(2), name="x", **bad)
    assert scene.names == ["dots"]


# -- views ------------------------------------------------------------------------------------------------------
# (side the eye is on, side up in the picture) of each anatomical view, as patient directions
ANATOMY = {
    "anterior": ("A", "S"),
    "posterior": ("P", "S"),
    "left": ("L", "S"),
    "right": ("R", "S"),
    "superior": ("S", "A"),
    "inferior": ("I", "A"),
}
# where each patient direction points in world coordinates, per frame
AXES = {
    "RAS": {"R": (1, 0, 0), "L": (-1, 0, 0), "A": (0, 1, 0), "P": (0, -1, 0), "S": (0, 0, 1), "I": (0, 0, -1)},
    "LPS": {"R": (-1, 0, 0), "L": (1, 0, 0), "A": (0, -1, 0), "P": (0, 1, 0), "S": (0, 0, 1), "I": (0, 0, -1)},
}


@pytest.mark.parametrize("frame", ["RAS", "LPS"])
@pytest.mark.parametrize("name", list(ANATOMY))
def test_every_anatomical_view_looks_along_its_axis(frame, name):
    scene = two_spheres()
    scene.camera.set(up="y", azimuth=12, elevation=-40)  # a view from elsewhere, even another up axis
    scene.frame = frame
    scene.show_view(name)
    camera = scene.camera
    eye_side, up_side = (np.array(AXES[frame][d], float) for d in ANATOMY[name])
    assert np.allclose(camera.direction, eye_side, atol=1e-9), "the eye sits on that side of the patient"
    # a point on that side of the target is drawn at the centre and nearer than the target; the up side above it
    target = np.asarray(camera.target)
    (cx, cy), (ux, uy) = camera.project([target + eye_side, target + up_side], 100, 100)
    assert (cx, cy) == pytest.approx((50, 50), abs=1e-6)
    assert np.linalg.norm(target + eye_side - camera.eye) < camera.distance
    assert ux == pytest.approx(50, abs=1e-6) and uy < 50 - 1
    # the patient's right is on the left of the picture from the front and from below, as a patient facing
    # the viewer (or lying feet first toward them) shows it; on the right from behind and from above
    rx = camera.project([target + np.array(AXES[frame]["R"], float)], 100, 100)[0, 0]
    if name in ("anterior", "inferior"):
        assert rx < 50 - 1
    elif name in ("posterior", "superior"):
        assert rx > 50 + 1


def test_an_anatomical_view_keeps_the_target_distance_and_lens():
    scene = two_spheres()
    scene.camera.set(target=(1, 2, 3), distance=7, fov=20, orthographic=True)
    scene.show_view("left")
    c = scene.camera
    assert (c.target, c.distance, c.fov, c.orthographic, c.up) == ((1, 2, 3), 7, 20, True, "z")


def test_bookmarks_keep_a_copy_of_the_camera():
    scene = two_spheres()
    scene.camera.set(azimuth=40, elevation=10)
    scene.views["overview"] = scene.camera
    scene.camera.orbit(30, 20)
    assert scene.views["overview"].azimuth == 40, "moving the camera leaves the bookmark"
    bookmark = scene.views["overview"]
    bookmark.azimuth = 99
    assert scene.views["overview"].azimuth == 40, "what views[...] gives is a copy"
    scene.camera = scene.views["overview"]
    assert (scene.camera.azimuth, scene.camera.elevation) == (40, 10)
    scene.camera.orbit(5)
    scene.show_view("overview")
    assert scene.camera.azimuth == 40
    assert list(scene.views) == ["overview"] and "overview" in scene.views
    del scene.views["overview"]
    assert len(scene.views) == 0


def test_bookmarks_and_the_frame_tell_the_observers():
    scene = two_spheres()
    seen = []
    scene.observe(lambda sc, obj, what: seen.append(what))
    scene.views["a"] = scene.camera
    scene.views["a"] = scene.camera  # the same state: no change
    scene.frame = "LPS"
    scene.frame = "LPS"
    del scene.views["a"]
    assert seen == ["views", "frame", "views"]


def test_bad_view_names_and_frames_are_errors_naming_the_value():
    scene = two_spheres()
    before = scene.camera.state()
    with pytest.raises(ValueError, match="'sideways'"):
        scene.show_view("sideways")
    with pytest.raises(KeyError, match="'nowhere'"):
        scene.views["nowhere"]
    with pytest.raises(KeyError, match="'nowhere'"):
        del scene.views["nowhere"]
    with pytest.raises(ValueError, match="'anterior' is an anatomical view"):
        scene.views["anterior"] = scene.camera
    with pytest.raises(ValueError, match="non-empty string, got ''"):
        scene.views[""] = scene.camera
    with pytest.raises(ValueError, match="non-empty string, got 3"):
        scene.views[3] = scene.camera
    with pytest.raises(ValueError, match="view 'x' must be a Camera or a dict"):
        scene.views["x"] = (1, 2, 3)
    with pytest.raises(ValueError, match="view 'x': camera fov must be in"):
        scene.views["x"] = {"fov": 500}
    with pytest.raises(ValueError, match="'ras'"):
        scene.frame = "ras"
    assert scene.frame == "RAS" and len(scene.views) == 0 and scene.camera.state() == before


def test_views_and_the_frame_round_trip_through_json():
    scene = two_spheres()
    scene.frame = "LPS"
    scene.camera.set(azimuth=33, elevation=-12, distance=9)
    scene.views["overview"] = scene.camera
    scene.views["close"] = {"azimuth": 200, "elevation": 30, "distance": 2, "orthographic": True}
    scene.camera.orbit(10)
    meshes = {s.name: s.mesh for s in scene}
    text = scene.to_json()
    again = sw.Scene.from_json(text, meshes=meshes)
    assert again.to_json() == text
    assert again.frame == "LPS" and list(again.views) == ["overview", "close"]
    assert again.views["close"].state() == scene.views["close"].state()
    assert again.views["overview"].azimuth == 33 and again.camera.azimuth == 43
    # a scene written before views and frames existed still reads, in RAS without bookmarks
    old = json.loads(text)
    del old["views"], old["frame"]
    older = sw.Scene.from_json(json.dumps(old), meshes=meshes)
    assert older.frame == "RAS" and len(older.views) == 0


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"frame": "XYZ"}, "frame must be one of .*'XYZ'"),
        ({"views": []}, "'views' must be an object"),
        ({"views": {"anterior": {}}}, "'anterior' is an anatomical view"),
        ({"views": {"a": {"azimuth": 1, "zoom": 2}}}, r"view 'a' has unknown fields \['zoom'\]"),
        ({"views": {"a": {"distance": -1}}}, "camera distance must be in"),
        ({"views": {"a": "front"}}, "view 'a' must be an object"),
    ],
)
def test_bad_views_in_json_are_errors_naming_the_field(change, expected):
    scene = two_spheres()
    data = {**json.loads(scene.to_json()), **change}
    with pytest.raises(sw.LoadError, match=expected):
        sw.Scene.from_json(json.dumps(data), meshes={s.name: s.mesh for s in scene})


def test_interpolated_cameras_go_the_short_way_round():
    a = sw.Camera(target=(0, 0, 0), azimuth=350, elevation=0, distance=1, fov=30)
    b = sw.Camera(target=(2, 0, 0), azimuth=20, elevation=60, distance=100, fov=40, orthographic=True)
    mid = interpolate(a, b, 0.5)
    assert mid.azimuth == pytest.approx(5) and mid.elevation == pytest.approx(30)
    assert mid.target == pytest.approx((1, 0, 0)) and mid.distance == pytest.approx(10) and mid.fov == 35
    assert interpolate(a, b, 0).state() == a.state() and interpolate(a, b, 1).state() == b.state()
    other = sw.Camera(up="y", azimuth=90)
    assert interpolate(a, other, 0.9).state() == a.state() and interpolate(a, other, 1).state() == other.state()


def test_a_copy_shares_the_meshes_and_nothing_else():
    scene = two_spheres()
    scene.frame = "LPS"
    scene.views["overview"] = scene.camera
    scene["a"].gamma = 2
    seen = []
    scene.observe(lambda *args: seen.append(args))
    copy = scene.copy()
    assert copy.to_json() == scene.to_json() and copy.groups == scene.groups
    assert all(c.mesh is s.mesh and c is not s for c, s in zip(copy, scene))
    copy["a"].gamma = 4
    copy["cells"].opacity = 0.5
    copy.camera.orbit(30)
    copy.views["other"] = copy.camera
    copy.frame = "RAS"
    assert scene["a"].gamma == 2 and scene["b"].opacity == 1 and list(scene.views) == ["overview"]
    assert scene.frame == "LPS" and scene.camera.azimuth != copy.camera.azimuth and seen == []


def test_an_azimuth_a_hair_below_zero_is_zero_not_360():
    camera = sw.Camera(azimuth=-1e-58)
    assert camera.azimuth == 0.0 and sw.Camera(**camera.state()).state() == camera.state()


def test_several_bookmarks_are_set_all_or_nothing():
    scene = two_spheres()
    seen = []
    scene.observe(lambda sc, obj, what: seen.append(what))
    with pytest.raises(ValueError, match="'anterior' is an anatomical view"):
        scene.views.update({"one": scene.camera, "anterior": scene.camera})
    with pytest.raises(ValueError, match="view 'two': camera fov"):
        scene.views.update(one=scene.camera, two={"fov": 0})
    assert len(scene.views) == 0 and seen == []
    scene.views.update({"one": scene.camera}, two={"azimuth": 90})
    assert list(scene.views) == ["one", "two"] and scene.views["two"].azimuth == 90 and seen == ["views"]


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
