"""Figure export: the print resolution recorded in the PNG."""

import pytest
import trimesh
from PIL import Image

import sline_widget as sw


def test_save_png_records_the_print_resolution(tmp_path):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(2), name="ball")
    path = sw.save_png(scene, tmp_path / "fig.png", width=90, height=60, transparent=True, dpi=300)
    image = Image.open(path)
    assert image.mode == "RGBA" and image.size == (90, 60)
    assert [round(d) for d in image.info["dpi"]] == [300, 300]
    assert "dpi" not in Image.open(sw.save_png(scene, tmp_path / "plain.png", width=90, height=60)).info
    with pytest.raises(ValueError, match="dpi must be a number"):
        sw.save_png(scene, tmp_path / "bad.png", width=90, height=60, dpi=0)
