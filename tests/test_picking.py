"""Picking (issue 20, item 1): the structure-id image (`Renderer.ids`, `sw.pick`) and the widget's `selected`,
answered from the id image kept with the frame shown."""

import asyncio
import math

import numpy as np
import pytest
import traitlets
import trimesh

import sline_widget as sw
from sline_widget.picking import PickImage, pick_image

W, H = 240, 180


def ring(n=6, gammas=None):
    """n spheres in a ring in the x–z plane, seen from −y: each apart on screen."""
    scene = sw.Scene()
    for i in range(n):
        a = 2 * math.pi * i / n
        sphere = trimesh.creation.icosphere(3, radius=0.5).apply_translation((2 * math.cos(a), 0, 2 * math.sin(a)))
        scene.add(sphere, name=f"s{i}", gamma=gammas[i] if gammas else 5.0)
    scene.camera.set(azimuth=0, elevation=0)
    scene.camera.fit(scene)
    return scene


def centre_of(scene, name, width=W, height=H):
    return scene.camera.project(scene[name].mesh.vertices.mean(axis=0), width, height)[0]


def nested(outer_gamma, outer_opacity=1.0, inner_gamma=5.0):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(4, radius=1.0), name="capsule", gamma=outer_gamma, opacity=outer_opacity)
    scene.add(trimesh.creation.icosphere(3, radius=0.4), name="core", gamma=inner_gamma)
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=5)
    return scene


def test_the_pick_at_each_structures_projected_centre_is_that_structure(gl):
    # every stage: lines only, hatching, translucent and opaque fills
    scene = ring(6, gammas=[0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    scene["s4"].opacity = 0.4
    image = pick_image(scene, W, H)
    assert image.size == (W, H) and image.shown() == scene.names
    for s in scene:
        x, y = centre_of(scene, s.name)
        assert image.at(x, y) == s.name == sw.pick(scene, x, y, W, H)
        assert image.at_fraction(x / W, y / H) == s.name
    for corner in ((0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1)):
        assert image.at(*corner) is None, "empty space picks nothing"
    assert image.at(-1, 5) is None and image.at(W, 5) is None, "outside the frame"


def test_the_pick_image_covers_what_the_frame_draws(gl):
    scene = ring(5)  # opaque: the frame covers exactly the structures' footprints
    covered = sw.render(scene, W, H, transparent=True)[..., 3] > 127
    picked = pick_image(scene, W, H).ids >= 0
    assert (covered & picked).sum() / (covered | picked).sum() > 0.98


@pytest.mark.parametrize(
    "outer, expected_centre",
    [
        ((0.5, 1.0), "core"),  # an outlined context: the structure inside it
        ((5.0, 0.3), "core"),  # a translucent fill: the same
        ((3.0, 1.0), "core"),  # hatching alone is see-through
        ((5.0, 1.0), "capsule"),  # an opaque capsule hides what is inside
        ((4.0, 0.6), "capsule"),  # opacity × (Γ − 3) ≥ 0.5: opaque-looking
    ],
)
def test_a_click_through_a_see_through_context_picks_what_lies_inside(gl, outer, expected_centre):
    scene = nested(*outer)
    image = pick_image(scene, W, H)
    cx, cy = scene.camera.project([(0, 0, 0)], W, H)[0]
    rim_x = scene.camera.project([(0.75, 0, 0)], W, H)[0][0]
    assert image.at(cx, cy) == expected_centre
    assert image.at(rim_x, cy) == "capsule", "outside the core, the capsule itself"


def test_an_occluding_outline_is_picked_as_it_hides_what_is_inside(gl):
    # occlusion (issue 17 defect 2): the capsule's outline hides the core, so a click there picks the capsule
    scene = nested(0.5)
    cx, cy = scene.camera.project([(0, 0, 0)], W, H)[0]
    scene["capsule"].occlusion = 1.0
    assert sw.pick(scene, cx, cy, W, H) == "capsule"
    scene["capsule"].occlusion = 0.25  # what lies inside still shows: picked through
    assert sw.pick(scene, cx, cy, W, H) == "core"


def test_nested_outlines_pick_the_innermost(gl):
    scene = nested(0.5, inner_gamma=1.0)  # both lines only: the first surface the line of sight leaves
    cx, cy = scene.camera.project([(0, 0, 0)], W, H)[0]
    assert sw.pick(scene, cx, cy, W, H) == "core"


def test_an_opaque_structure_is_picked_through_an_outline_in_front_of_it(gl):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3, radius=0.5).apply_translation((0, -1.5, 0)), name="front", gamma=1.0)
    scene.add(trimesh.creation.icosphere(3, radius=1.0), name="back", gamma=5.0)
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=6)
    cx, cy = scene.camera.project([(0, 0, 0)], W, H)[0]
    assert sw.pick(scene, cx, cy, W, H) == "back"
    scene["back"].gamma = 1.0  # both outlines: the nearer one
    assert sw.pick(scene, cx, cy, W, H) == "front"


def test_an_open_surface_is_picked_from_either_side(gl):
    scene = sw.Scene()
    sheet = trimesh.Trimesh([(-1, 0, -1), (1, 0, -1), (1, 0, 1), (-1, 0, 1)], [(0, 1, 2), (0, 2, 3)])
    scene.add(sheet, name="sheet", gamma=1.0)
    for azimuth in (0, 180):
        scene.camera.set(azimuth=azimuth, elevation=10, target=(0, 0, 0), distance=5)
        assert sw.pick(scene, W / 2, H / 2, W, H) == "sheet"


def test_hidden_and_clear_structures_are_not_picked(gl):
    scene = ring(3)
    scene["s0"].visible = False
    scene["s1"].opacity = 0.0
    image = pick_image(scene, W, H)
    assert image.shown() == ["s2"]
    assert image.at(*centre_of(scene, "s0")) is None


def test_pick_checks_its_arguments(gl):
    scene = ring(2)
    with pytest.raises(ValueError, match="Scene"):
        sw.pick("scene", 1, 1)
    with pytest.raises(ValueError, match="width"):
        sw.pick(scene, 1, 1, width=0)
    with pytest.raises(ValueError, match="x must be a number"):
        sw.pick(scene, "left", 1, W, H)
    ids = np.full((2, 3), -1, np.int32)
    ids[1, 2] = 0
    assert PickImage(ids, ("a",)).at(2.5, 1.9) == "a"


# -- the widget ----------------------------------------------------------------------------------------------------
def make_widget(scene=None, **kwargs):
    w = sw.SlineWidget(scene or ring(3), width=W, height=H, **kwargs)
    w.sent = []
    w.send = lambda content, buffers=None: w.sent.append(content)
    return w


def click(w, x, y, kind="pick", seq=None):
    w._handle_custom_msg(
        {
            "type": kind,
            "id": len(w.sent) + 1,
            "view": "t",
            "x": x / W,
            "y": y / H,
            "seq": w.frame_seq if seq is None else seq,
        },
        [],
    )
    return w.sent[-1] if w.sent else None


def test_a_click_selects_the_structure_under_it_and_empty_space_clears_it(gl, monkeypatch):
    w = make_widget()
    renders = []
    frame = type(sw.rendering.get_renderer()).frame
    monkeypatch.setattr(type(sw.rendering.get_renderer()), "frame", lambda *a, **k: renders.append(1) or frame(*a, **k))
    seq = w.frame_seq
    for s in w.scene:
        assert click(w, *centre_of(w.scene, s.name)) == {"id": len(w.sent), "view": "t", "type": "pick", "name": s.name}
        assert w.selected == s.name
    click(w, 1, 1)
    assert w.selected is None
    assert renders == [] and w.frame_seq == seq, "answered from the frame's id image: no render"


def test_hovering_names_the_structure_under_the_pointer(gl):
    w = make_widget()
    x, y = centre_of(w.scene, "s1")
    assert click(w, x, y, "hover")["name"] == "s1"
    assert click(w, 1, 1, "hover")["name"] is None
    assert click(w, x, y, "hover", seq=w.frame_seq - 1)["name"] is None, "not from another frame's image"
    assert w.selected is None, "hovering selects nothing"
    w.quiz = True
    assert click(w, x, y, "hover")["name"] is None, "the quiz gives no names away"


def test_selected_is_a_structure_of_the_scene_or_none(gl):
    w = make_widget()
    w.selected = "s2"
    with pytest.raises(traitlets.TraitError, match="structure of the scene"):
        w.selected = "nothing"
    with pytest.raises(traitlets.TraitError):
        w.selected = 3
    assert w.selected == "s2"
    changes = []
    w.observe(lambda c: changes.append(c.new), "selected")
    w.scene.remove("s2")
    assert w.selected is None and changes == [None], "a removed structure is no longer selected"
    assert make_widget(selected="s1").selected == "s1"
    with pytest.raises(traitlets.TraitError):
        make_widget(selected="s9")


def test_bad_clicks_are_refused(gl):
    w = make_widget()
    for content in ({"x": "left", "y": 0.5}, {"x": 1.5, "y": 0.5}, {"y": 0.5}):
        w.error = ""
        w._handle_custom_msg({"type": "pick", "id": 1, "view": "t", **content}, [])
        assert "pick x" in w.error, content
    assert w.sent[-1]["type"] == "error"


def test_a_click_on_a_streamed_frame_is_answered_by_the_lossless_frame_after_it(gl):
    async def test():
        w = make_widget(settle_delay=0.05)
        w._handle_custom_msg({"type": "orbit", "id": 1, "view": "t", "d_azimuth": 30, "interacting": True}, [])
        for _ in range(400):
            if w.frame_format == "jpeg":
                break
            await asyncio.sleep(0.005)
        streamed = w.frame_seq
        x, y = centre_of(w.scene, "s0")  # the view after the orbit (what the lossless frame shows)
        w._handle_custom_msg({"type": "pick", "id": 2, "view": "t", "x": x / W, "y": y / H, "seq": streamed}, [])
        assert w.selected is None, "not from the frame before the drag"
        for _ in range(1000):
            if w.selected is not None:
                break
            await asyncio.sleep(0.005)
        assert w.frame_format == "png" and w.frame_seq > streamed
        assert w.selected == "s0" and w.sent[-1]["name"] == "s0"

    asyncio.run(test())
