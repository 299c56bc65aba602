import subprocess
import sys
from pathlib import Path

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
    assert "drawn at Γ = 1.2" in render_help and "default 1.2" in render_help


def test_a_file_rendered_without_gamma_is_an_illustration_not_plain_phong(tmp_path):
    # before: Γ 5, a grey shaded ball; now the default Γ (1.2) draws its outline on the white background
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(3).export(mesh)
    out = tmp_path / "ball.png"
    assert main(["render", str(mesh), "-o", str(out), "--size", "160x120"]) == 0
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    centre = img[50:70, 70:90]
    assert (centre >= 250).all(), "no Phong fill inside the outline"
    assert (img.min(axis=2) < 200).sum() > 150, "the outline is drawn"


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
    assert (
        main(
            [
                "render",
                str(mesh),
                "-o",
                str(out),
                "--size",
                "100x80",
                "--gamma",
                "ball=2",
                "--view",
                "30,10",
                "--transparent",
                "--color",
                "*=gold",
            ]
        )
        == 0
    )
    with Image.open(out) as im:
        assert im.size == (100, 80) and im.mode == "RGBA"
        assert "gamma" in im.text["sline-widget-scene"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["render", "missing.obj", "-o", "x.png"], "missing.obj: no such file"),
        (["render", "{mesh}", "-o", "x.png", "--gamma", "nobody=2"], "no structure or group named 'nobody'"),
        (["render", "{mesh}", "-o", "x.png", "--gamma", "ball=high"], "'high' is not a number"),
        (["render", "{mesh}", "-o", "x.jpg"], "PNG"),
    ],
)
def test_bad_input_is_a_message_not_a_traceback(tmp_path, args, message):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(mesh)
    args = [a.replace("{mesh}", str(mesh)) for a in args]
    result = run(*args)
    assert result.returncode == 1 and message in result.stderr and "Traceback" not in result.stderr


def test_render_an_animation(tmp_path, capsys):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(mesh)
    out = tmp_path / "ball.gif"
    assert main(["render", str(mesh), "-o", str(out), "--size", "64x48", "--frames", "4", "--fps", "10"]) == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.size == (64, 48) and im.n_frames == 4 and im.info["duration"] == 100


def test_bad_flags_are_usage_errors():
    for args in (["render", "x.obj", "-o", "x.png", "--size", "big"], ["render", "x.obj", "--view", "north"]):
        result = run(*args)
        assert result.returncode == 2 and "usage" in result.stderr


@needs_data
def test_list_shows_structure_names():
    result = run("render", str(DATA / "organs_hubmap" / "VH_M_Urinary_Bladder.glb"), "--list")
    assert result.returncode == 0 and "VH_M" in result.stdout and len(result.stdout.splitlines()) > 1


BUNDLED_1HVR = Path(__file__).resolve().parents[1] / "src" / "sline_widget" / "examples" / "data" / "1hvr.pdb"


@pytest.mark.parametrize(
    "flag, value", [("--gamma", "7"), ("--gamma", "-1"), ("--opacity", "1.5"), ("--occlusion", "2")]
)
def test_out_of_range_values_are_refused_alike(tmp_path, flag, value):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(mesh)
    result = run("render", str(mesh), "-o", str(tmp_path / "ball.png"), flag, f"ball={value}")
    assert result.returncode == 1 and f"{flag} ball must be in" in result.stderr and value in result.stderr
    assert not (tmp_path / "ball.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["-o", "x.jpg"], "PNG"),
        (["-o", "{tmp}/no/such/folder/x.png"], "does not exist"),
        (["-o", "x.png", "--color", "ball=blurple"], "'blurple' is not a CSS colour"),
        (["-o", "x.png", "--background", "#12"], "--background '#12'"),
        (["-o", "x.png", "--gamma", "ball=9"], "--gamma ball must be in [0, 5]"),
        (["-o", "x.png", "--frames", "10"], "--frames and --fps are for an animation"),
        (["-o", "{tmp}/x.gif", "--frames", "0"], "frames must be a whole number in [1, 100000], got 0"),
        (["-o", "{tmp}/x.gif", "--fps", "0"], "fps must be above 0"),
        (["-o", "{tmp}/x.mp4", "--size", "65x48"], "needs an even width and height, got 65×48"),
        (["-o", "{tmp}/x.webp", "--transparent"], "--transparent is for PNG figures"),
        (["-o", "{tmp}/no/x.mp4"], "does not exist"),
    ],
)
def test_argument_errors_come_before_any_loading(tmp_path, monkeypatch, capsys, args, message):
    import sline_widget.io

    def load(*a, **k):
        raise AssertionError("a file was loaded before the arguments were checked")

    monkeypatch.setattr(sline_widget.io, "load", load)
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(1).export(mesh)
    assert main(["render", str(mesh), *[a.replace("{tmp}", str(tmp_path)) for a in args]]) == 1
    assert message in capsys.readouterr().err


def test_list_names_a_protein_without_surfacing_it(monkeypatch, capsys):
    from sline_widget.io import molecules

    def ses(*a, **k):
        raise AssertionError("--list surfaced a chain")

    monkeypatch.setattr(molecules, "ses", ses)
    assert main(["render", str(BUNDLED_1HVR), str(BUNDLED_1HVR), "--list"]) == 0
    rows = [line.split("\t") for line in capsys.readouterr().out.splitlines()]
    # the names a scene gives them, the second file's renamed as Scene.add renames them
    assert [r[0] for r in rows] == ["1hvr_A", "1hvr_B", "1hvr_XK2", "1hvr_A_2", "1hvr_B_2", "1hvr_XK2_2"]
    assert rows[0][1] == "1hvr" and rows[0][2] == "chain, 757 atoms" and rows[2][2].startswith("ligand")


def test_list_into_a_closed_pipe_ends_without_a_traceback(tmp_path):
    mesh = tmp_path / "ball.obj"
    trimesh.creation.icosphere(1).export(mesh)
    # a reader that is gone before the first line, as `head` is after its lines
    p = subprocess.Popen(
        [sys.executable, "-m", "sline_widget", "render", str(mesh), "--list"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=300) == 1
    assert "BrokenPipeError" not in err and "Traceback" not in err and "Exception ignored" not in err


def test_occlusion_draws_hidden_lines(tmp_path):
    """Two overlapping balls as outlines: with --occlusion the back one's outline behind the front one goes."""
    trimesh.creation.icosphere(3, radius=1.0).export(tmp_path / "back.obj")
    trimesh.creation.icosphere(3, radius=0.6).apply_translation((0.8, -2.0, 0.0)).export(tmp_path / "front.obj")
    files = [str(tmp_path / "back.obj"), str(tmp_path / "front.obj")]
    ink = {}
    for occlusion in ("0", "1"):
        out = tmp_path / f"two_{occlusion}.png"
        args = ["render", *files, "-o", str(out), "--size", "200x200", "--gamma", "*=1", "--view", "0,0"]
        assert main([*args, "--occlusion", f"*={occlusion}"]) == 0
        ink[occlusion] = (255 - np.asarray(Image.open(out).convert("L")).astype(int)).sum()
    assert ink["1"] < 0.95 * ink["0"]
