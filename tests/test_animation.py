"""sw.save_animation: frames and sizes read back from the files, the camera and Γ of every frame, and bad
arguments refused before anything is rendered. Animations here are a few frames of 64 × 48."""

import imageio_ffmpeg
import numpy as np
import pytest
import trimesh
from PIL import Image

import sline_widget as sw
from sline_widget import animation


def make_scene():
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(2), name="ball", color="tomato", gamma=5)
    scene.add(trimesh.creation.box((0.6, 0.6, 1.6)).apply_translation((1.4, 0, 0)), name="box", gamma=0)
    scene.camera.set(azimuth=20, elevation=10)
    return scene


@pytest.fixture
def recorded(monkeypatch):
    """What each frame is rendered from: (camera state, {structure: Γ}); frames are blank images."""
    states = []

    def render(scene, width, height):
        states.append((scene.camera.state(), {s.name: s.gamma for s in scene}))
        return np.zeros((height, width, 4), np.uint8)

    monkeypatch.setattr(animation, "render", render)
    return states


def test_an_mp4_has_the_frames_size_and_rate_asked_for_and_shows_the_scene(tmp_path):
    scene = make_scene()
    before = scene.to_json()
    path = sw.save_animation(scene, tmp_path / "turn.mp4", frames=6, width=64, height=48, fps=12)
    assert path == tmp_path / "turn.mp4"
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(48, 64, 3) for f in reader]
    assert meta["size"] == (64, 48) and meta["fps"] == 12 and len(frames) == 6
    # the first frame is the scene as sw.render draws it (within H.264's loss); the next one has turned
    first = sw.render(scene, 64, 48)[..., :3].astype(float)
    assert np.abs(frames[0] - first).mean() < 4 < np.abs(frames[1] - first).mean()
    assert scene.to_json() == before, "the scene is left as it was"
    assert list(tmp_path.iterdir()) == [path], "no partial file left beside it"


@pytest.mark.parametrize("suffix", [".gif", ".webp", ".GIF"])
def test_a_gif_or_webp_has_the_frames_and_size_asked_for(tmp_path, suffix):
    scene = make_scene()
    path = sw.save_animation(scene, tmp_path / f"turn{suffix}", frames=6, width=64, height=48, fps=10)
    with Image.open(path) as im:
        assert im.format == suffix[1:].upper() and im.size == (64, 48) and im.n_frames == 6
        assert getattr(im, "is_animated", False)
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            im.load()  # WebP gives a frame's duration once it is decoded
            durations.append(im.info["duration"])
        im.seek(0)
        first = np.asarray(im.convert("RGB"), float)
    assert durations == [100] * 6
    assert np.abs(first - sw.render(scene, 64, 48)[..., :3]).mean() < 4


def test_a_turntable_is_a_full_turn_about_the_up_axis_that_loops(recorded, tmp_path):
    scene = make_scene()
    sw.save_animation(scene, tmp_path / "t.gif", frames=8, width=8, height=6)
    azimuths = [camera["azimuth"] for camera, _ in recorded]
    assert azimuths == pytest.approx([(20 + 45 * i) % 360 for i in range(8)])
    assert all(camera["elevation"] == 10 and camera["up"] == "z" for camera, _ in recorded)
    recorded.clear()
    sw.save_animation(scene, tmp_path / "t.gif", frames=4, width=8, height=6, degrees=-90)
    assert [c["azimuth"] for c, _ in recorded] == pytest.approx([20, 357.5, 335, 312.5])


def test_a_camera_path_rests_at_each_view_in_order(recorded, tmp_path):
    scene = make_scene()
    scene.views["close"] = {**scene.camera.state(), "distance": 2.0, "azimuth": 300}
    sw.save_animation(scene, tmp_path / "p.webp", frames=9, width=8, height=6, views=["anterior", "left", "close"])
    cameras = [c for c, _ in recorded]
    assert len(cameras) == 9
    for i, name in ((0, "anterior"), (4, "left"), (8, "close")):
        assert cameras[i] == pytest.approx(scene.view(name).state()), name
    # between them the camera turns the short way from anterior (azimuth 180) to left (270) and on to 300
    azimuths = [c["azimuth"] for c in cameras]
    assert azimuths == sorted(azimuths) and 180 < azimuths[2] < 270 < azimuths[6] < 300
    assert scene.camera.azimuth == 20, "the scene's own camera did not move"


def test_gamma_keyframes_move_a_structure_from_context_to_focus(recorded, tmp_path):
    scene = make_scene()
    sw.save_animation(scene, tmp_path / "g.gif", frames=5, width=8, height=6, gamma={"box": [(0.25, 0.0), (0.75, 5.0)]})
    assert [g["box"] for _, g in recorded] == pytest.approx([0, 0, 2.5, 5, 5])
    assert [g["ball"] for _, g in recorded] == [5] * 5, "structures without keyframes keep their Γ"
    assert len({str(c) for c, _ in recorded}) == 1, "with only keyframes the camera stands still"
    assert scene["box"].gamma == 0, "the scene's own Γ is as it was"
    recorded.clear()
    scene.set_groups({"shapes": ["ball", "box"]})
    sw.save_animation(
        scene, tmp_path / "g.gif", frames=3, width=8, height=6, kind="turntable", gamma={"shapes": [(0, 1), (1, 3)]}
    )
    assert [g for _, g in recorded] == [{"ball": 1, "box": 1}, {"ball": 2, "box": 2}, {"ball": 3, "box": 3}]
    assert len({c["azimuth"] for c, _ in recorded}) == 3, "a group's keyframes on a turntable"


BAD = [
    ({"path": "a.avi"}, r"a\.avi: an animation is written as MP4, GIF or WebP"),
    ({"path": "a"}, "ending in"),
    ({"path": "missing/a.gif"}, "the folder .*missing does not exist"),
    ({"frames": 0}, "frames must be a whole number in .*got 0"),
    ({"frames": 2.5}, "got 2.5"),
    ({"frames": True}, "got True"),
    ({"fps": 0}, "fps must be above 0, got 0"),
    ({"fps": -3}, r"fps must be in \[0, 240\], got -3"),
    ({"fps": "24"}, "fps must be a number, got '24'"),
    ({"fps": float("nan")}, "fps must be a finite number"),
    ({"width": 0}, "width must be a whole number of pixels"),
    ({"path": "a.mp4", "width": 65}, "MP4 .* needs an even width and height, got 65×48"),
    ({"kind": "spin"}, "kind must be one of .*'spin'"),
    ({"kind": "path"}, "a camera path needs views="),
    ({"views": "anterior"}, "a camera path needs views="),
    ({"views": ["anterior"]}, "at least two views"),
    ({"views": ["anterior", "sideways"]}, "no view named 'sideways'"),
    ({"views": ["anterior", "left"], "kind": "turntable"}, "give kind='path'"),
    ({"degrees": float("inf")}, "degrees must be a finite number"),
    ({"gamma": [("box", 1)]}, "gamma must be a dict"),
    ({"gamma": {"liver": [(0, 1)]}}, "gamma keyframes for 'liver': the scene has no structure"),
    ({"gamma": {"box": []}}, "gamma keyframes for 'box' must be a list of"),
    ({"gamma": {"box": [(0, 1, 2)]}}, "must be a list of"),
    ({"gamma": {"box": 3}}, "must be a list of"),
    ({"gamma": {"box": [(1.5, 1)]}}, r"keyframe time of 'box' must be in \[0, 1\], got 1.5"),
    ({"gamma": {"box": [(0, 6)]}}, r"keyframe Γ of 'box' must be in \[0, 5\], got 6"),
    ({"gamma": {"box": [(0.5, 1), (0.5, 2)]}}, r"keyframe times of 'box' must rise, got \[0.5, 0.5\]"),
]


@pytest.mark.parametrize("change, expected", BAD, ids=[f"{i}-{next(iter(c))}" for i, (c, _) in enumerate(BAD)])
def test_bad_arguments_are_refused_before_anything_is_rendered(monkeypatch, tmp_path, change, expected):
    def render(*args, **kwargs):
        raise AssertionError("rendered before the arguments were checked")

    monkeypatch.setattr(animation, "render", render)
    args = {"frames": 6, "width": 64, "height": 48, **change}
    path = tmp_path / args.pop("path", "a.gif")
    with pytest.raises(ValueError, match=expected):
        sw.save_animation(make_scene(), path, **args)
    assert list(tmp_path.iterdir()) == []


def test_a_failed_animation_leaves_no_file_and_keeps_the_one_there(monkeypatch, tmp_path):
    calls = []

    def render(scene, width, height):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("out of memory")
        return np.zeros((height, width, 4), np.uint8)

    monkeypatch.setattr(animation, "render", render)
    for suffix in (".mp4", ".gif"):
        calls.clear()
        path = tmp_path / f"old{suffix}"
        path.write_bytes(b"the earlier animation")
        with pytest.raises(RuntimeError, match="out of memory"):
            sw.save_animation(make_scene(), path, frames=6, width=64, height=48)
        assert path.read_bytes() == b"the earlier animation"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.gif", "old.mp4"]
