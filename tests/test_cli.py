import subprocess
import sys

import numpy as np
import pytest
import trimesh
from PIL import Image

from conftest import DATA, needs_data
from sline_widget.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "sline_widget", *args], capture_output=True, text=True, timeout=300)


def test_help_explains_the_commands():
    out = run("--help").stdout
    for word in ("demo", "render", "info", "examples:"):
        assert word in out
    render_help = run("render", "--help").stdout
    for flag in ("--size", "--gamma", "--view", "NAME=VALUE", "AZ,EL", "--transparent"):
        assert flag in render_help


def test_demo_writes_the_protease(tmp_path):
    out = tmp_path / "demo.png"
    result = run("demo", "-o", str(out), "--size", "320x240")
    assert result.returncode == 0, result.stderr
    img = np.asarray(Image.open(out))
    assert img.shape == (240, 320, 3)
    red = (img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] < 90)
    assert red.sum() > 50, "the inhibitor XK2 (red) shows through the protease"
    assert (img.std(axis=(0, 1)) > 10).all()


def test_render_files_with_gamma_view_and_size(tmp_path):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(3).export(mesh)
    out = tmp_path / "ball.png"
    assert main([ "render", str(mesh), "-o", str(out), "--size", "100x80", "--gamma", "ball=2",
                  "--view", "30,10", "--transparent", "--color", "*=gold"]) == 0
    with Image.open(out) as im:
        assert im.size == (100, 80) and im.mode == "RGBA"
        assert "gamma" in im.text["sline-widget-scene"]


@pytest.mark.parametrize("args, message", [
    (["render", "missing.obj", "-o", "x.png"], "missing.obj: no such file"),
    (["render", "{mesh}", "-o", "x.png", "--gamma", "nobody=2"], "no structure or group named 'nobody'"),
    (["render", "{mesh}", "-o", "x.png", "--gamma", "ball=high"], "'high' is not a number"),
    (["render", "{mesh}", "-o", "x.jpg"], "PNG"),
])
def test_bad_input_is_a_message_not_a_traceback(tmp_path, args, message):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(mesh)
    args = [a.replace("{mesh}", str(mesh)) for a in args]
    result = run(*args)
    assert result.returncode == 1 and message in result.stderr and "Traceback" not in result.stderr


def test_bad_flags_are_usage_errors():
    for args in (["render", "x.obj", "-o", "x.png", "--size", "big"], ["render", "x.obj", "--view", "north"]):
        result = run(*args)
        assert result.returncode == 2 and "usage" in result.stderr


@needs_data
def test_list_shows_structure_names():
    result = run("render", str(DATA / "organs_hubmap" / "VH_M_Urinary_Bladder.glb"), "--list")
    assert result.returncode == 0 and "VH_M" in result.stdout and len(result.stdout.splitlines()) > 1
