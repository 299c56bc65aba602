"""Defects that a sweep of bad inputs found (issue 18): each test here failed before its fix."""

import json

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from sline_widget.errors import LoadError


def ball_file(tmp_path, name="good.obj", subdivisions=2):
    path = tmp_path / name
    trimesh.creation.icosphere(subdivisions).export(path)
    return path


def glb_with_two_nodes(path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.icosphere(2), node_name="left", geom_name="left")
    scene.add_geometry(
        trimesh.creation.box(),
        node_name="right",
        geom_name="right",
        transform=trimesh.transformations.translation_matrix([3, 0, 0]),
    )
    scene.export(path)
    return path


# -- 1: a saved scene reloads ------------------------------------------------------------------------------
def test_a_file_added_under_its_own_name_reloads(tmp_path):
    scene = sw.Scene()
    scene.add(ball_file(tmp_path), name="ball", gamma=2)
    again = sw.Scene.from_json(scene.to_json())
    assert again.names == ["ball"] and again["ball"].gamma == 2
    assert np.array_equal(again["ball"].mesh.vertices, scene["ball"].mesh.vertices)


def test_every_kind_of_source_round_trips(tmp_path):
    scene = sw.Scene()
    scene.add(ball_file(tmp_path), name="ball", group="organs/left")
    scene.add(ball_file(tmp_path), name="ball")  # the same file again: "ball_2"
    scene.add(glb_with_two_nodes(tmp_path / "pair.glb"), group="pairs", opacity=0.5)
    scene.add(sw.examples.data_path("1hvr.pdb"), probe=1.2, spacing=0.9)
    scene.add((np.eye(3), [[0, 1, 2]]), name="sheet")
    text = scene.to_json()
    with pytest.raises(LoadError, match="'sheet' was added from memory and its mesh is not saved"):
        sw.Scene.from_json(text)
    again = sw.Scene.from_json(text, meshes={"sheet": (np.eye(3), [[0, 1, 2]])})
    assert again.to_json() == text
    for s in scene:
        assert np.array_equal(again[s.name].mesh.faces, s.mesh.faces), s.name


# -- 5: scene files are read strictly ----------------------------------------------------------------------
def saved(tmp_path):
    scene = sw.Scene()
    scene.add(ball_file(tmp_path), name="ball")
    return json.loads(scene.to_json())


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda d: d["light"].update({"_fields": [], "shininess": -1e308}), r"light has no fields \['_fields'\]"),
        (lambda d: d["light"].update(shininess=-1e308), "shininess"),
        (lambda d: d.update(colour="red"), r"unknown fields \['colour'\]"),
        (lambda d: d["structures"][0].update(mesh="x"), r"unknown fields \['mesh'\]"),
        (lambda d: d["structures"][0]["source"].update(extra=1), r"unknown fields \['extra'\]"),
        (lambda d: d["structures"][0].pop("gamma"), r"lacks the fields \['gamma'\]"),
        (lambda d: d.pop("structures"), r"lacks the fields \['structures'\]"),
        (lambda d: d["structures"][0].update(gamma=1e308), "gamma of 'ball' must be in"),
        (lambda d: d["structures"][0].update(gamma=float("nan")), "gamma of 'ball' must be a finite number"),
        (lambda d: d["structures"][0].update(gamma="2"), "gamma of 'ball' must be a number"),
        (lambda d: d["structures"][0].update(visible="yes"), "visible of 'ball'"),
        (lambda d: d["structures"][0].update(kind="blob"), "kind of 'ball'"),
        (lambda d: d["structures"].append(dict(d["structures"][0])), "two structures are named 'ball'"),
        (lambda d: d.update(structures={"ball": 1}), "'structures' must be a list"),
        (lambda d: d["structures"].append(3), "a structure must be an object"),
        (lambda d: d.update(camera=[1, 2]), "'camera' must be an object"),
        (lambda d: d["camera"].update(orthographic="no"), "orthographic must be True or False"),
        (lambda d: d["camera"].update(distance=1e308), "camera distance"),
        (lambda d: d["camera"].update(target=[0, 0, None]), "camera target"),
        (lambda d: d.update(background=[2, 0, 0]), "background"),
        (lambda d: d.update(version=7), "version 7"),
    ],
)
def test_a_bad_scene_file_is_a_load_error_naming_the_field(tmp_path, edit, match):
    data = saved(tmp_path)
    edit(data)
    with pytest.raises(LoadError, match=match):
        sw.Scene.from_json(json.dumps(data))


def test_deep_nesting_is_a_load_error():
    with pytest.raises(LoadError, match="nested too deeply"):
        sw.Scene.from_json("[" * 100_000 + "]" * 100_000)


def test_light_set_is_all_or_nothing():
    light = sw.Scene().light
    with pytest.raises(ValueError, match="shininess"):
        light.set(specular=0.9, shininess=0)
    assert light.specular == 0.25


# -- 7: messages say what is wrong ---------------------------------------------------------------------------
def test_a_broken_gltf_says_it_is_not_json(tmp_path):
    path = tmp_path / "model.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "meshes": [')
    with pytest.raises(LoadError, match=r"model.gltf: not a glTF file: not valid JSON \(.*line 1"):
        sw.Scene().add(path)


def test_broken_stl_files_say_what_is_wrong(tmp_path):
    good = ball_file(tmp_path, "good.stl")
    raw = good.read_bytes()
    (tmp_path / "cut.stl").write_bytes(raw[:-700])
    with pytest.raises(
        LoadError,
        match=r"cut.stl: binary STL ends early: its header declares 320 triangles "
        r"\(16084 bytes\) but the file has 15384 bytes, 306 triangles",
    ):
        sw.Scene().add(tmp_path / "cut.stl")
    (tmp_path / "tiny.stl").write_bytes(b"\0" * 20)
    with pytest.raises(LoadError, match=r"tiny.stl: not an STL file: 20 bytes"):
        sw.Scene().add(tmp_path / "tiny.stl")
    text = trimesh.exchange.stl.export_stl_ascii(trimesh.creation.icosphere(1))
    (tmp_path / "cut_ascii.stl").write_text(text[: len(text) // 2])
    with pytest.raises(LoadError, match=r"cut_ascii.stl: ASCII STL ends early: \d+ complete facets"):
        sw.Scene().add(tmp_path / "cut_ascii.stl")


def test_nan_atoms_are_a_load_error_naming_the_file(tmp_path):
    lines = sw.examples.data_path("1hvr.pdb").read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("ATOM"))
    lines[i] = lines[i][:30] + "     nan     nan     nan" + lines[i][54:]
    path = tmp_path / "nan.pdb"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LoadError, match=r"nan.pdb: nan_A: 1 of its \d+ atoms have coordinates that are NaN"):
        sw.Scene().add(path)


def test_huge_coordinates_are_not_called_degenerate():
    with pytest.raises(LoadError, match=r"coordinates reach 1e\+308"):
        sw.Scene().add((np.array([[0, 0, 0], [1e308, 0, 0], [0, 1e308, 0]]), [[0, 1, 2]]))


def test_camera_inputs_are_checked():
    camera = sw.Camera()
    with pytest.raises(ValueError, match="zoom factor must be positive"):
        camera.zoom(0)
    with pytest.raises(ValueError, match="orthographic must be True or False, got 'no'"):
        camera.orthographic = "no"
    for bad in (1e308, 1e-300):
        with pytest.raises(ValueError, match="camera distance must be in"):
            camera.distance = bad
    with pytest.raises(ValueError, match="camera distance"):
        camera.zoom(1e-300)
    assert camera.distance == 1.0 and camera.orthographic is False


def test_widget_save_png_refuses_a_zero_width(tmp_path):
    widget = sw.SlineWidget(sw.Scene(), width=64, height=48)
    for bad in ({"width": 0}, {"height": 0}, {"width": -5, "height": 10}, {"width": 2.5}):
        with pytest.raises(ValueError, match="pixels"):
            widget.save_png(tmp_path / "x.png", **bad)
    assert not (tmp_path / "x.png").exists()


# -- 3: a file that ends early is an error ------------------------------------------------------------------
def cut_at_line(raw: bytes, fraction: float, partial: bool) -> bytes:
    """`raw` cut after the line break nearest `fraction` of it, or a few bytes into the next line."""
    end = raw.index(b"\n", int(len(raw) * fraction)) + 1
    return raw[: end + 3] if partial else raw[:end]


@pytest.mark.parametrize(
    "export, name, found",
    [
        (
            lambda m, p: m.export(p, encoding="ascii"),
            "ball.ply",
            "ASCII PLY ends early: its header declares 162 vertices and 320 faces, but the file holds 162 vertices and",
        ),
        (
            lambda m, p: m.export(p),
            "ball.off",
            "OFF ends early: its header declares 162 vertices and 320 faces, but the file holds 162 vertices and",
        ),
    ],
)
@pytest.mark.parametrize("partial", [False, True])
def test_a_cut_ply_or_off_says_how_much_was_declared_and_found(tmp_path, export, name, found, partial):
    path = tmp_path / name
    export(trimesh.creation.icosphere(2), path)
    path.write_bytes(cut_at_line(path.read_bytes(), 0.9, partial))
    with pytest.raises(LoadError, match=rf"{name}: {found} \d+ faces"):
        sw.Scene().add(path)


def test_a_cut_last_face_shows_even_at_the_very_end(tmp_path):
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(2).export(path, encoding="ascii")
    raw = path.read_bytes().rstrip()
    path.write_bytes(raw[: raw.rindex(b" ")])  # "3 a b c" → "3 a b"
    with pytest.raises(LoadError, match="holds 162 vertices and 319 faces"):
        sw.Scene().add(path)


@pytest.mark.parametrize(
    "name, old, new",
    [
        ("claims.ply", b"element face 320", b"element face 1000000000"),
        ("claims.off", b"162 320 0", b"162 1000000000 0"),
    ],
)
def test_a_header_claiming_more_faces_than_there_are_is_an_error(tmp_path, name, old, new):
    path = tmp_path / name
    trimesh.creation.icosphere(2).export(path, **({"encoding": "ascii"} if name.endswith("ply") else {}))
    path.write_bytes(path.read_bytes().replace(old, new))
    with pytest.raises(
        LoadError,
        match=f"{name}: .* declares 162 vertices and 1000000000 faces, but the file holds 162 vertices and 320 faces",
    ):
        sw.Scene().add(path)


def test_an_obj_whose_last_face_is_cut_is_an_error(tmp_path):
    path = ball_file(tmp_path, "ball.obj")
    raw = path.read_bytes().rstrip()
    path.write_bytes(raw[: raw.rindex(b" ")])  # "f 1 2 3" → "f 1 2"
    with pytest.raises(LoadError, match=r"ball.obj: OBJ ends early: its last line, 'f' with 2 values, is cut short"):
        sw.Scene().add(path)


def test_a_pdb_cut_in_half_is_an_error(tmp_path):
    raw = sw.examples.data_path("1hvr.pdb").read_bytes()
    path = tmp_path / "half.pdb"
    path.write_bytes(cut_at_line(raw, 0.5, False))
    with pytest.raises(LoadError, match=r"half.pdb: PDB ends early: no END record after its \d+ ATOM/HETATM"):
        sw.Scene().add(path)


def test_complete_text_files_still_load(tmp_path):
    mesh = trimesh.creation.icosphere(2)
    for name, kw in (("a.ply", {"encoding": "ascii"}), ("b.off", {}), ("c.obj", {})):
        mesh.export(tmp_path / name, **kw)
        raw = (tmp_path / name).read_bytes()
        (tmp_path / name).write_bytes(raw.rstrip())  # no line break at the end is fine when nothing is cut
        (s,) = sw.Scene().add(tmp_path / name)
        assert len(s.mesh.faces) == 320, name


# -- 4: the widget checks what its front end sends -----------------------------------------------------------
def small_widget(**kwargs):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(2), name="ball")
    w = sw.SlineWidget(scene, width=40, height=30, **kwargs)
    w.sent = []
    w.send = lambda content, buffers=None: w.sent.append((content, buffers))
    return w


def front_end(w, type_, **content):
    w._handle_custom_msg({"type": type_, "id": 1, "view": "test", **content}, [])


@pytest.mark.parametrize(
    "trait, bad",
    [
        ("max_unacked", 0),
        ("max_unacked", -3),
        ("pixel_ratio", float("nan")),
        ("pixel_ratio", 0.0),
        ("pixel_ratio", 1e9),
        ("jpeg_quality", 0),
        ("jpeg_quality", 1000),
        ("interactive_scale", float("inf")),
        ("interactive_scale", 0.0),
        ("interactive_fps", -1.0),
        ("interactive_fps", float("nan")),
        ("settle_delay", -1.0),
        ("export_scale", 0.0),
        ("export_scale", 1e6),
    ],
)
def test_every_synced_setting_is_checked(trait, bad):
    import traitlets

    w = small_widget()
    before = getattr(w, trait)
    with pytest.raises(traitlets.TraitError, match=trait):
        setattr(w, trait, bad)
    assert getattr(w, trait) == before
    w._render()  # still draws
    assert w.error == ""


def test_a_huge_view_streams_frames_of_at_most_the_cap(monkeypatch):
    from sline_widget import widget as widget_module

    monkeypatch.setattr(widget_module, "MAX_STREAM_PIXELS", 120 * 90)
    w = small_widget()
    front_end(w, "resize", width=8192, height=6144, pixel_ratio=4)
    assert w.error == ""
    w._render()
    info = w.frame_info
    assert info["width"] * info["height"] <= 120 * 90 and info["width"] == 120 and info["height"] == 90


def test_a_huge_export_from_the_front_end_is_refused(monkeypatch):
    from sline_widget import widget as widget_module

    monkeypatch.setattr(widget_module, "MAX_EXPORT_PIXELS", 100 * 100)
    w = small_widget()
    front_end(w, "export", scale=16)
    reply, buffers = w.sent[-1]
    assert reply["type"] == "error" and "past the panel's limit" in reply["message"] and not buffers


# -- 9: nothing of the file's text or the author's disk leaks ------------------------------------------------
def test_a_bad_pdb_line_is_not_quoted_in_the_error(tmp_path):
    lines = sw.examples.data_path("1hvr.pdb").read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("ATOM"))
    lines[i] = "ATOM      1  N   PRO A   1  PATIENT SMITH"
    path = tmp_path / "bad.pdb"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LoadError, match=rf"bad.pdb: not a valid PDB file \(RuntimeError: Problem in line {i + 1}") as e:
        sw.Scene().add(path)
    assert "SMITH" not in str(e.value)


def test_a_bad_mmcif_value_is_not_quoted(tmp_path):
    path = tmp_path / "bad.cif"
    path.write_text('data_x\n_struct.title "PATIENT SMITH\nloop_\n_atom_site.id\n')
    with pytest.raises(LoadError, match=r"bad.cif: not a valid mmCIF file \(ValueError: line 2") as e:
        sw.Scene().add(path)
    assert "SMITH" not in str(e.value)


def png_scene(path) -> dict:
    from PIL import Image

    with Image.open(path) as im:
        return json.loads(im.text["sline-widget-scene"])


def test_save_png_names_files_from_the_png_not_from_the_root(tmp_path):
    data = tmp_path / "private" / "data"
    data.mkdir(parents=True)
    (tmp_path / "figures").mkdir()
    scene = sw.Scene()
    scene.add(ball_file(data), name="ball")
    sw.save_png(scene, tmp_path / "figures" / "fig.png", 32, 24)
    (source,) = [s["source"] for s in png_scene(tmp_path / "figures" / "fig.png")["structures"]]
    assert source["path"] == "../private/data/good.obj"


def test_the_panels_export_names_files_only(tmp_path):
    w = small_widget()
    w.scene.add(ball_file(tmp_path), name="file ball")
    front_end(w, "export")
    _reply, (png,) = w.sent[-1]
    (tmp_path / "out.png").write_bytes(png)
    sources = [s["source"] for s in png_scene(tmp_path / "out.png")["structures"]]
    assert {"memory": "ball"} in sources and {"path": "good.obj", "part": "good", "options": {}} in sources
    assert str(tmp_path) not in png.decode("latin-1")


def test_scene_files_resolve_paths_from_their_own_folder(tmp_path, monkeypatch):
    project = tmp_path / "project"
    (project / "meshes").mkdir(parents=True)
    scene = sw.Scene()
    scene.add(ball_file(project / "meshes"), name="ball", gamma=3)
    scene.save(project / "scene.json")
    assert json.loads((project / "scene.json").read_text())["structures"][0]["source"]["path"] == "meshes/good.obj"
    moved = tmp_path / "moved"
    project.rename(moved)
    monkeypatch.chdir(tmp_path)  # not the scene's folder
    again = sw.Scene.load(moved / "scene.json")
    assert again["ball"].gamma == 3 and again["ball"].source["path"] == str(moved / "meshes" / "good.obj")
    text = (moved / "scene.json").read_text()
    with pytest.raises(LoadError, match=r"relative path 'meshes/good.obj'.*Scene.load"):
        sw.Scene.from_json(text)
    assert sw.Scene.from_json(text, folder=moved).names == ["ball"]


# -- 8: resource limits ---------------------------------------------------------------------------------------
def test_a_gzip_bomb_is_refused_before_it_inflates(tmp_path, monkeypatch):
    import gzip

    from sline_widget import io

    monkeypatch.setattr(io, "MAX_DECOMPRESSED_BYTES", 1 << 20)
    for name in ("bomb.gii.gz", "bomb.pdb.gz"):
        path = tmp_path / name
        path.write_bytes(gzip.compress(b"\0" * (2 << 20)))
        with pytest.raises(LoadError, match=rf"{name}: inflates to more than 1 MiB"):
            sw.Scene().add(path)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"probe": 20}, r"probe must be in \[0, 10\] Å"),
        ({"probe": -1}, r"probe must be in \[0, 10\] Å"),
        ({"probe": 10, "spacing": 0.25}, r"atom × voxel steps \(limit 6e\+08\); use a larger spacing"),
    ],
)
def test_surfacing_options_are_bounded(options, match):
    scene = sw.Scene()
    with pytest.raises(LoadError, match=match):
        scene.add(sw.examples.data_path("1hvr.pdb"), **options)
    assert len(scene) == 0


# -- 6: far and tiny geometry ------------------------------------------------------------------------------------
def ball_image(offset, gamma, scale=1.0):
    m = trimesh.creation.icosphere(3)
    scene = sw.Scene()
    scene.add((m.vertices * scale + offset, m.faces), name="ball", gamma=gamma)
    scene.camera.set(azimuth=30, elevation=20)
    scene.camera.fit(scene)
    return sw.render(scene, 96, 96).astype(int)


@pytest.mark.parametrize("gamma", [1.0, 5.0])
def test_a_mesh_far_from_the_origin_draws_like_one_at_it(gamma):
    at_origin = ball_image(0.0, gamma)
    for offset in (1e6, np.array([3.3e6, -7.7e6, 1.1e7])):
        far = ball_image(offset, gamma)
        assert np.abs(far - at_origin).max() <= 2, offset


def test_hatching_far_from_the_origin_draws_like_at_it():
    def torus(offset):
        m = trimesh.creation.torus(1.0, 0.4, major_sections=96, minor_sections=48)
        scene = sw.Scene()
        scene.add((m.vertices + offset, m.faces), name="torus", gamma=3.2, halo=0.3)
        scene.camera.set(azimuth=30, elevation=40)
        scene.camera.fit(scene)
        return sw.render(scene, 160, 160).astype(int)

    at_origin = torus(0.0)
    assert at_origin.std() > 5 and np.abs(at_origin - torus(np.array([3.3e6, 0, 0]))).max() <= 2


def test_what_cannot_be_drawn_is_refused():
    m = trimesh.creation.icosphere(1)
    scene = sw.Scene()
    with pytest.raises(
        LoadError, match=r"speck.: the mesh is 3.46e-30 across; sline-widget draws meshes at least 1e-09"
    ):
        scene.add((m.vertices * 1e-30, m.faces), name="speck")
    with pytest.raises(LoadError, match="coordinates reach 1e\\+13"):
        scene.add((m.vertices + 1e13, m.faces), name="far")
    assert len(scene) == 0
