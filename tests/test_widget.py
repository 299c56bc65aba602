import io

import numpy as np
import pytest
import traitlets
import trimesh
from PIL import Image

import sline_widget as sw


def frame_image(w):
    return np.asarray(Image.open(io.BytesIO(w.frame)))


@pytest.fixture
def widget():
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3), name="ball", color="red", group="demo")
    return sw.SlineWidget(scene, width=120, height=90)


def test_widget_shows_the_current_render(widget):
    assert widget.frame_format == "png"
    img = frame_image(widget)
    assert img.shape[:2] == (90, 120)
    assert np.array_equal(img, sw.render(widget.scene, 120, 90)[..., :3])
    assert widget.structures == [widget.scene["ball"].style()]
    assert widget.camera == widget.scene.camera.state()


def test_scene_changes_reach_the_widget(widget):
    seq = widget.frame_seq
    before = frame_image(widget)
    widget.scene["ball"].color = "blue"
    assert widget.frame_seq == seq + 1
    assert widget.structures[0]["color"] == "#0000ff"
    assert not np.array_equal(frame_image(widget), before)
    widget.scene.camera.orbit(30, 0)
    assert widget.camera["azimuth"] == pytest.approx(widget.scene.camera.azimuth)


def test_resizing_renders_at_the_new_size(widget):
    widget.width = 64
    assert frame_image(widget).shape[:2] == (90, 64)
    with pytest.raises(traitlets.TraitError, match="out of range"):
        widget.width = 0
    assert widget.width == 64


def test_notebook_outputs_carry_a_png(widget):
    bundle = widget._repr_mimebundle_()
    data = bundle[0] if isinstance(bundle, tuple) else bundle
    assert "image/png" in data and "application/vnd.jupyter.widget-view+json" in data


def test_widget_export(widget, tmp_path):
    path = widget.save_png(tmp_path / "view.png", scale=2, transparent=True)
    with Image.open(path) as im:
        assert im.size == (240, 180) and im.mode == "RGBA"


def test_widget_needs_a_scene():
    with pytest.raises(ValueError, match="Scene"):
        sw.SlineWidget("liver.glb")


def test_front_end_bundle_is_built():
    from sline_widget.widget import SlineWidget

    js = SlineWidget._esm.read_text() if hasattr(SlineWidget._esm, "read_text") else str(SlineWidget._esm)
    assert "sline-frame" in js
