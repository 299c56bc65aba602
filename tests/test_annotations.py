"""Leader-line labels (issue 20, item 2): `Scene.label`, their placement (no two overlap, inside the frame, a
hidden anchor hides its label), in PNG, SVG and the widget, and the widget's quiz (item 2's toggle)."""

import io
import itertools
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh
from PIL import Image

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.annotations import anchors, layout, scene_layout
from sline_widget.errors import LoadError
from sline_widget.picking import pick_image

SVG = "{http://www.w3.org/2000/svg}"
W, H = 320, 240


def grid(n=30, gamma=5.0):
    """n small spheres in a grid in the x–z plane, seen from −y: a crowd of labels."""
    scene = sw.Scene()
    side = math.ceil(math.sqrt(n))
    for i in range(n):
        x, z = i % side, i // side
        sphere = trimesh.creation.icosphere(2, radius=0.35).apply_translation((x, 0, -z))
        scene.add(sphere, name=f"structure {i:02d}", gamma=gamma)
    scene.camera.set(azimuth=0, elevation=0)
    scene.camera.fit(scene)
    return scene


def assert_apart_and_inside(placed, width, height):
    for p in placed:
        x0, y0, x1, y1 = p.box
        assert 0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height, p
    for a, b in itertools.combinations(placed, 2):
        overlap = a.box[0] < b.box[2] and b.box[0] < a.box[2] and a.box[1] < b.box[3] and b.box[1] < a.box[3]
        assert not overlap, (a.text, a.box, b.text, b.box)


def assert_anchored(scene, placed, width, height):
    """Each label's anchor lies on its structure: a click there picks it."""
    image = pick_image(scene, width, height)
    for p in placed:
        assert image.at(*p.anchor) == p.name, p


# -- the scene's labels --------------------------------------------------------------------------------------------
def test_label_and_unlabel():
    scene = grid(4)
    changes = []
    scene.observe(lambda sc, obj, what: changes.append(what))
    assert scene.label("structure 00") is scene
    scene.label("structure 01", "the second", color="red", size=20)
    assert list(scene.labels) == ["structure 00", "structure 01"]
    first, second = scene.labels.values()
    assert (first.text, first.size, second.text, second.color, second.size) == (
        "structure 00",
        sw.scene.LABEL_SIZE,
        "the second",
        (1.0, 0.0, 0.0),
        20.0,
    )
    scene.label("structure 01", "the second", color="red", size=20)  # unchanged: no change reported
    assert changes == ["labels", "labels"]
    scene.unlabel("structure 00")
    assert list(scene.labels) == ["structure 01"]
    scene.unlabel("structure 00")  # not labelled: nothing to do
    scene.unlabel()
    assert scene.labels == {} and changes == ["labels"] * 4


def test_a_group_labels_each_member_by_its_name():
    scene = grid(3)
    for s in scene:
        s.group = "all"
    scene.label("all")
    assert [label.text for label in scene.labels.values()] == scene.names
    with pytest.raises(ValueError, match="group of 3"):
        scene.label("all", "one text")
    scene.unlabel("all")
    assert scene.labels == {}


@pytest.mark.parametrize(
    "args, message",
    [
        (("nothing",), "no structure or group"),
        (("structure 00", ""), "non-empty text"),
        (("structure 00", "two\nlines"), "one line"),
        (("structure 00", 7), "non-empty text"),
        (("structure 00", None, "no colour"), "colour"),
        (("structure 00", None, "red", 1), "size"),
    ],
)
def test_bad_labels_are_refused(args, message):
    scene = grid(2)
    with pytest.raises((ValueError, KeyError), match=message):
        scene.label(*args)
    assert scene.labels == {}


def test_labels_go_with_the_json_the_copy_and_their_structure():
    scene = grid(3)
    scene.label("structure 00")
    scene.label("structure 02", "last", color="#123456", size=11)
    meshes = {s.name: s.mesh for s in scene}
    again = sw.Scene.from_json(scene.to_json(), meshes=meshes)
    assert again.labels == scene.labels
    assert scene.copy().labels == scene.labels
    data = json.loads(scene.to_json())
    assert data["labels"][1] == {"name": "structure 02", "text": "last", "color": "#123456", "size": 11.0}
    data["labels"].append({"name": "elsewhere"})
    with pytest.raises(LoadError, match="not a structure"):
        sw.Scene.from_json(json.dumps(data), meshes=meshes)
    data["labels"] = [{"name": "structure 00", "font": "Comic"}]
    with pytest.raises(LoadError, match="unknown fields"):
        sw.Scene.from_json(json.dumps(data), meshes=meshes)
    assert "labels" not in json.loads(grid(1).to_json()), "a scene without labels writes none"
    scene.remove("structure 00")
    assert list(scene.labels) == ["structure 02"]


# -- placement ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("gamma", [5.0, 1.0])
def test_crowded_labels_never_overlap_stay_inside_and_point_at_their_structure(gl, gamma):
    scene = grid(30, gamma)
    for s in scene:
        scene.label(s.name)
    placed = scene_layout(scene, W, H)
    assert len(placed) >= 20, f"most of the 30 fit in a {W}x{H} frame ({len(placed)})"
    assert_apart_and_inside(placed, W, H)
    assert_anchored(scene, placed, W, H)
    # in a column the texts run in the order of their anchors: no two leaders cross there
    for side in (lambda p: p.box[0] < W / 2, lambda p: p.box[0] >= W / 2):
        column = sorted((p for p in placed if side(p)), key=lambda p: p.box[1])
        ys = [p.anchor[1] for p in column]
        assert ys == sorted(ys)


def test_a_hidden_anchor_hides_its_label(gl):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3, radius=1.0), name="front", gamma=5.0)
    scene.add(trimesh.creation.icosphere(2, radius=0.3).apply_translation((0, 2, 0)), name="behind", gamma=5.0)
    scene.label("front")
    scene.label("behind")
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=8)
    assert [p.name for p in scene_layout(scene, W, H)] == ["front"]
    scene.camera.set(azimuth=180)  # from the other side it is in front
    assert sorted(p.name for p in scene_layout(scene, W, H)) == ["behind", "front"]
    scene.camera.set(azimuth=0)
    scene["front"].gamma = 1.0  # an outline: what lies behind it shows, and is labelled
    assert sorted(p.name for p in scene_layout(scene, W, H)) == ["behind", "front"]
    scene["behind"].visible = False
    assert [p.name for p in scene_layout(scene, W, H)] == ["front"]


def test_a_frame_too_small_for_its_labels_drops_what_does_not_fit(gl):
    scene = grid(12)
    for s in scene:
        scene.label(s.name, f"{s.name} with a long name that is wider than the frame itself")
    scene.label("structure 00", "short")
    placed = scene_layout(scene, 160, 60)
    assert_apart_and_inside(placed, 160, 60)
    assert [p.text for p in placed] == ["short"]


def test_the_same_labels_at_any_size_are_placed_alike(gl):
    scene = grid(6)
    for s in scene:
        scene.label(s.name)
    small = {p.name: p for p in scene_layout(scene, 480, 360)}
    large = {p.name: p for p in scene_layout(scene, 1440, 1080)}
    assert sorted(small) == sorted(large) == scene.names
    for name, a in small.items():
        assert np.allclose(np.array(large[name].box) / 3, a.box, atol=3), (a, large[name])


# -- in PNG, SVG and the widget ----------------------------------------------------------------------------------------
def test_labels_are_drawn_into_the_render_and_the_png(gl, tmp_path):
    scene = grid(4)
    plain = sw.render(scene, W, H)
    scene.label("structure 00", "first", color="#ff0000", size=40)
    placed = scene_layout(scene, W, H)
    drawn = sw.render(scene, W, H)
    x0, y0, x1, y1 = (round(v) for v in placed[0].box)
    text = drawn[y0:y1, x0:x1, :3].astype(int)
    assert ((text[..., 0] > 200) & (text[..., 1] < 80)).sum() > 20, "the red text is there"
    changed = np.abs(drawn.astype(int) - plain).sum(axis=2) > 0
    assert changed.any() and changed.mean() < 0.1, "the label, not the picture, changed"
    image, layers = sw.render(scene, W, H, layers=True)
    assert np.array_equal(image, drawn) and layers["shading"][y0:y1, x0:x1].max() == 0, "not in the layers"
    clear = sw.render(scene, W, H, transparent=True)
    assert clear[y0:y1, x0:x1, 3].max() == 255, "a transparent figure carries the label opaque"
    path = sw.save_png(scene, tmp_path / "fig.png", W, H)
    assert np.array_equal(np.asarray(Image.open(path))[..., :3], drawn[..., :3])


def test_labels_are_svg_text_and_polylines_in_their_own_layer(gl, tmp_path):
    scene = grid(6, gamma=1.0)
    for s in scene:
        scene.label(s.name, f"{s.name} & co")
    root = ET.parse(sw.save_svg(scene, tmp_path / "fig.svg", W, H)).getroot()
    layer = root.find(f"{SVG}g[@id='labels']")
    assert layer is not None and list(root)[-1] is layer, "over the lines"
    groups = layer.findall(f"{SVG}g")
    placed = scene_layout(scene, W, H, svg=True)
    assert [g.get("data-structure") for g in groups] == [p.name for p in placed] and len(placed) == 6
    scale = W / float(root.get("viewBox").split()[2])
    for g, p in zip(groups, placed):
        texts = g.findall(f"{SVG}text")
        assert [t.text for t in texts] == [p.text] * 2 and p.text.endswith("& co")
        x, y = float(texts[-1].get("x")) * scale, float(texts[-1].get("y")) * scale
        assert 0 <= x < W and 0 < y <= H
        leader = np.array([[float(v) for v in xy.split(",")] for xy in g.find(f"{SVG}polyline").get("points").split()])
        assert np.allclose(leader[-1] * scale, p.anchor, atol=0.02)
        assert g.find(f"{SVG}circle") is not None


def frame_of(w):
    return np.asarray(Image.open(io.BytesIO(w.frame)))


def test_the_widget_draws_the_labels_and_redraws_them_without_a_render(gl, monkeypatch):
    scene = grid(4)
    w = sw.SlineWidget(scene, width=W, height=H)
    plain = frame_of(w)
    renders = []
    frame = type(sw.rendering.get_renderer()).frame
    monkeypatch.setattr(type(sw.rendering.get_renderer()), "frame", lambda *a, **k: renders.append(1) or frame(*a, **k))
    seq = w.frame_seq
    scene.label("structure 01")
    assert w.frame_seq == seq + 1 and renders == [], "a label change is drawn over the frame kept"
    labelled = frame_of(w)
    assert np.array_equal(labelled, sw.render(scene, W, H)[..., :3])
    renders.clear()
    # the label's text picks its structure
    box = scene_layout(scene, W, H)[0].box
    w.send = lambda content, buffers=None: None
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    w._handle_custom_msg({"type": "pick", "id": 1, "view": "t", "x": cx / W, "y": cy / H, "seq": w.frame_seq}, [])
    assert w.selected == "structure 01"
    w.selected = None
    scene.unlabel()
    assert np.array_equal(frame_of(w), plain) and renders == []


def test_the_quiz_hides_the_labels_and_a_click_reveals_one(gl):
    scene = grid(4)
    for s in scene:
        scene.label(s.name)
    w = sw.SlineWidget(scene, width=W, height=H)
    w.send = lambda content, buffers=None: None
    labelled = frame_of(w)
    w.quiz = True
    bare = frame_of(w)
    scene.unlabel()
    assert np.array_equal(bare, sw.render(scene, W, H)[..., :3]), "no label in the quiz"
    scene.label("structure 02", "a name")
    x, y = scene.camera.project(scene["structure 02"].mesh.vertices.mean(axis=0), W, H)[0]
    w._handle_custom_msg({"type": "pick", "id": 1, "view": "t", "x": x / W, "y": y / H, "seq": w.frame_seq}, [])
    assert w.selected == "structure 02"
    revealed = frame_of(w)
    assert np.array_equal(revealed, sw.render(scene, W, H)[..., :3]), "its label alone"
    w.selected = "structure 00"  # not labelled: its name
    only = w._frame_labels()
    assert [(label.name, label.text) for label in only] == [("structure 00", "structure 00")]
    w.quiz = False
    assert [label.name for label in w._frame_labels()] == ["structure 02"]
    assert not np.array_equal(labelled, bare)


# -- real atlases ---------------------------------------------------------------------------------------------------
def liver():
    scene = sw.Scene()
    scene.add(DATA / "organs_hubmap" / "VH_M_Liver.glb")
    return scene


def spl_atlas():
    atlas = DATA / "brain_atlas_spl_subcortical"
    scene = sw.Scene()
    for path in sorted(atlas.glob("Model_*.vtk")):
        scene.add(path, table=atlas / "brain-atlas-labels-with-metadata.tsv", gamma=4.0)
    return scene


@needs_data
@pytest.mark.parametrize("atlas", [liver, spl_atlas], ids=["liver", "spl"])
def test_an_atlas_all_labelled_never_overlaps(gl, atlas):
    scene = atlas()
    assert len(scene) in (26, 17)
    for s in scene:
        scene.label(s.name)
    width, height = 800, 600
    drawn = 0
    for azimuth in (0, 90, 200, 290):
        scene.camera.set(azimuth=azimuth, elevation=15)
        scene.camera.fit(scene)
        image = pick_image(scene, width, height)
        placed = layout(scene, image, width, height)
        assert_apart_and_inside(placed, width, height)
        for p in placed:
            assert image.at(*p.anchor) == p.name
        # every structure seen (a click somewhere picks it, over more than a sliver) has its label, and no other
        seen = {n for n, (_, _, depth) in anchors(image, scene.names).items() if depth >= 0.004 * height}
        assert {p.name for p in placed} == seen, azimuth
        drawn += len(placed)
    assert drawn >= 1.5 * len(scene), drawn
