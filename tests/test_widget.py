"""The widget's logic without a browser: messages as the front end sends them (through ipywidgets'
`_handle_custom_msg`), trait sync, rejected input, and the streaming rules (newest state only, at most
`max_unacked` frames in flight, a lossless frame after the interaction settles)."""

import asyncio
import io
import json
import math
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import traitlets
import trimesh
from PIL import Image

import sline_widget as sw
from sline_widget import streaming
from sline_widget import widget as widget_module
from sline_widget.rendering import detail
from sline_widget.streaming import FrameBudget

ROOT = Path(__file__).resolve().parents[1]


def frame_image(w):
    return np.asarray(Image.open(io.BytesIO(w.frame)))


def make_scene():
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3), name="ball", color="red", group="demo")
    scene.add(
        trimesh.creation.icosphere(2, radius=0.4).apply_translation((1.3, 0, 0)),
        name="moon",
        color="steelblue",
        group="demo/sky",
    )
    return scene


def fine_ball() -> sw.Scene:
    """One finely tessellated ball (20,480 faces) at Γ 1.5: decimated while streaming."""
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(5), name="ball", gamma=1.5)
    return scene


def streamed_faces(w) -> list:
    """The face counts of the frames `w` streams from now on, as they come."""
    faces: list = []
    w.observe(lambda c: faces.append(c.new["faces"]) if c.new.get("format") == "jpeg" else None, "frame_info")
    return faces


@pytest.fixture
def widget():
    w = sw.SlineWidget(make_scene(), width=120, height=90)
    w.sent = []
    w.send = lambda content, buffers=None: w.sent.append((content, buffers))
    return w


def msg(w, type_, **content):
    """A custom message as the front end sends it."""
    msg.id = getattr(msg, "id", 0) + 1
    w._handle_custom_msg({"type": type_, "id": msg.id, "view": "test", **content}, [])
    return msg.id


def in_loop(test):
    """Run `test(loop)` as a coroutine on a running event loop, as the widget runs in a kernel."""
    return asyncio.run(test())


async def until(condition, timeout=5.0):
    for _ in range(int(timeout / 0.005)):
        if condition():
            return
        await asyncio.sleep(0.005)
    raise AssertionError("condition not met in time")


# -- frames, traits, figures ------------------------------------------------------------------------------------
def test_widget_shows_the_current_render(widget):
    assert widget.frame_format == "png"
    img = frame_image(widget)
    assert img.shape[:2] == (90, 120)
    assert np.array_equal(img, sw.render(widget.scene, 120, 90)[..., :3])
    assert widget.structures == [s.style() for s in widget.scene]
    assert widget.camera == widget.scene.camera.state()
    assert widget.stage_names == ("silhouette", "contours", "suggestive", "hatching", "shaded")
    assert widget.frame_info["seq"] == widget.frame_seq and widget.frame_info["width"] == 120


def test_scene_changes_reach_the_widget(widget):
    seq = widget.frame_seq
    before = frame_image(widget)
    widget.scene["ball"].color = "blue"
    assert widget.frame_seq == seq + 1
    assert widget.structures[0]["color"] == "#0000ff"
    assert not np.array_equal(frame_image(widget), before)
    widget.scene.camera.orbit(30, 0)
    assert widget.camera["azimuth"] == pytest.approx(widget.scene.camera.azimuth)
    widget.scene["demo"].gamma = 2  # a group: every member, one trait value
    assert [s["gamma"] for s in widget.structures] == [2.0, 2.0]


def test_python_trait_assignments_reach_the_scene(widget):
    widget.camera = {**widget.camera, "azimuth": 400, "elevation": 20}
    assert widget.scene.camera.azimuth == 40 and widget.camera["azimuth"] == 40  # normalised back
    with pytest.raises(traitlets.TraitError, match="elevation"):
        widget.camera = {**widget.camera, "elevation": "high"}
    assert widget.scene.camera.elevation == 20
    styles = [dict(s) for s in widget.structures]
    styles[1]["gamma"], styles[1]["visible"] = 1.5, False
    widget.structures = styles
    assert widget.scene["moon"].gamma == 1.5 and widget.scene["moon"].visible is False
    styles[0]["opacity"] = 3
    with pytest.raises(traitlets.TraitError, match="opacity"):
        widget.structures = styles
    assert widget.scene["ball"].opacity == 1.0


def test_resizing_renders_at_the_new_size(widget):
    widget.width = 64
    assert frame_image(widget).shape[:2] == (90, 64)
    with pytest.raises(traitlets.TraitError, match="out of range"):
        widget.width = 0
    assert widget.width == 64


def test_the_view_reports_the_size_it_shows(widget):
    msg(widget, "resize", width=100, height=80, pixel_ratio=2)
    assert frame_image(widget).shape[:2] == (160, 200) and widget.pixel_ratio == 2
    seq = widget.frame_seq
    msg(widget, "resize", width=100, height=80, pixel_ratio=2)
    assert widget.frame_seq == seq, "the same size again renders nothing"
    msg(widget, "resize", width=-5, height=80)
    assert "view width" in widget.error and frame_image(widget).shape[:2] == (160, 200)


def test_notebook_outputs_carry_a_png(widget):
    bundle = widget._repr_mimebundle_()
    data = bundle[0] if isinstance(bundle, tuple) else bundle
    assert "image/png" in data and "application/vnd.jupyter.widget-view+json" in data


def test_widget_export(widget, tmp_path):
    path = widget.save_png(tmp_path / "view.png", scale=2, transparent=True)
    with Image.open(path) as im:
        assert im.size == (240, 180) and im.mode == "RGBA"
    with Image.open(widget.save_png(tmp_path / "w.png", width=300)) as im:
        assert im.size == (300, 225), "the other side follows the view's aspect"
    with Image.open(widget.save_png(tmp_path / "exact.png", width=50, height=70)) as im:
        assert im.size == (50, 70)
    small = np.asarray(Image.open(widget.save_png(tmp_path / "same.png")).convert("RGB"))
    assert np.array_equal(small, sw.render(widget.scene, 120, 90)[..., :3]), "exactly what the view shows"


def test_export_message_replies_with_a_full_resolution_png(widget):
    request = msg(widget, "export")
    content, buffers = widget.sent[-1]
    assert content["type"] == "export" and content["id"] == request and content["view"] == "test"
    with Image.open(io.BytesIO(buffers[0])) as im:
        assert im.format == "PNG" and im.size == (240, 180)  # export_scale 2
        assert "sline-widget-scene" in im.info


def test_widget_needs_a_scene():
    with pytest.raises(ValueError, match="Scene"):
        sw.SlineWidget("liver.glb")


def test_front_end_bundle_is_built():
    js = sw.SlineWidget._esm.read_text() if hasattr(sw.SlineWidget._esm, "read_text") else str(sw.SlineWidget._esm)
    for hook in ("sline-widget", "sline-frame", "dataset.structure", "msg:custom", "ResizeObserver"):
        assert hook in js


def test_message_types_are_one_list_shared_with_the_front_end():
    text = (ROOT / "js" / "protocol.js").read_text()
    listed = re.search(r"export const MESSAGES = (\[.*?\]);", text, re.S).group(1)
    js = json.loads(re.sub(r",\s*\]$", "]", listed))  # Biome's trailing comma
    assert tuple(js) == widget_module.MESSAGES


# -- input from the front end -----------------------------------------------------------------------------------
def test_pointer_messages_move_the_camera(widget):
    cam = widget.scene.camera
    az, el, dist = cam.azimuth, cam.elevation, cam.distance
    seq = widget.frame_seq
    last = msg(widget, "orbit", d_azimuth=-30, d_elevation=10)
    assert (cam.azimuth, cam.elevation) == pytest.approx(((az - 30) % 360, el + 10))
    assert widget.camera["azimuth"] == pytest.approx(cam.azimuth)
    assert widget.frame_seq == seq + 1 and widget.frame_info["input"] == {"view": "test", "id": last}
    msg(widget, "zoom", factor=2)
    assert cam.distance == pytest.approx(dist / 2)
    # pan by a tenth of the view height to the right: the old target shows 9 px right of the centre
    target = np.array(cam.target)
    msg(widget, "pan", dx=0.1, dy=0)
    x, y = cam.project(target, 120, 90)[0]
    assert (x, y) == pytest.approx((60 + 9, 45), abs=1e-6)
    msg(widget, "fit")
    assert np.allclose(cam.target, sw.Camera(**cam.state()).fit(widget.scene).target)
    msg(widget, "camera", camera={"azimuth": 10, "elevation": 5})
    assert (cam.azimuth, cam.elevation) == (10, 5)
    assert widget.error == ""


def test_panel_messages_set_the_scene(widget):
    msg(widget, "style", name="ball", field="gamma", value=1.5)
    assert widget.scene["ball"].gamma == 1.5 and widget.structures[0]["gamma"] == 1.5
    msg(widget, "style", name="demo", field="gamma", value=0.5)  # a group's slider sets all its members
    assert [s.gamma for s in widget.scene] == [0.5, 0.5]
    msg(widget, "style", name="demo/sky", field="visible", value=False)
    assert widget.scene["moon"].visible is False and widget.scene["ball"].visible is True
    msg(widget, "style", name="moon", field="color", value="#00ff00")
    assert widget.structures[1]["color"] == "#00ff00"
    msg(widget, "style", name="moon", field="opacity", value=0.25)
    assert widget.scene["moon"].opacity == 0.25
    assert widget.error == ""


def test_view_buttons_move_the_camera_to_the_view(widget):
    assert widget.anatomical_views == ("anterior", "posterior", "left", "right", "superior", "inferior")
    assert widget.view_names == []
    widget.scene.camera.set(azimuth=70, elevation=20)
    widget.scene.views["overview"] = widget.scene.camera
    assert widget.view_names == ["overview"], "a bookmark gets its button"
    seq = widget.frame_seq
    msg(widget, "view", name="anterior")
    assert widget.error == "" and widget.frame_seq == seq + 1
    assert widget.camera == widget.scene.view("anterior").state() == widget.scene.camera.state()
    msg(widget, "view", name="overview")
    assert (widget.camera["azimuth"], widget.camera["elevation"]) == (70, 20)
    del widget.scene.views["overview"]
    assert widget.view_names == []


def test_a_move_to_a_view_is_a_few_streamed_frames_and_the_exact_view_at_the_end():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60, settle_delay=0.05, max_unacked=64)
        await until(lambda: w.frame_format == "png")
        w.scene.camera.set(azimuth=30, elevation=10)
        await until(lambda: w.frame_format == "png" and w.camera["azimuth"] == 30)
        cameras, formats = [], []
        w.observe(lambda change: cameras.append(change["new"]), names=["camera"])
        w.observe(lambda change: formats.append(w.frame_format), names=["frame_seq"])
        start = time.monotonic()
        w.show_view("posterior", duration=0.4)  # azimuth 30 → 0, elevation 10 → 0
        await until(lambda: w.camera == w.scene.view("posterior").state() and w.frame_format == "png", timeout=10)
        assert time.monotonic() - start >= 0.35
        azimuths = [c["azimuth"] for c in cameras]
        assert len(cameras) >= 3, "steps on the way"
        assert all(0 < a < 30 for a in azimuths[:-1]) and azimuths == sorted(azimuths, reverse=True)
        assert "jpeg" in formats and formats[-1] == "png"

        # from a y-up camera (glTF) there is no way to show to a z-up view: it goes there at once
        w.scene.camera.set(up="y")
        w.show_view("left")
        assert w.scene.camera.state() == w.scene.view("left").state()

        # a drag during a move takes the camera: the move stops where it was
        w.show_view("superior", duration=1.0)
        await asyncio.sleep(0.2)
        msg(w, "orbit", d_azimuth=5, interacting=True)
        held = w.scene.camera.state()
        await asyncio.sleep(1.0)
        assert w.scene.camera.state() == held and w.scene.camera.elevation < 90

    in_loop(test)


BAD = [
    ("style", {"name": "liver", "field": "gamma", "value": 1}, "unknown structure"),
    ("style", {"name": "ball", "field": "gamma", "value": 7}, "Γ of 'ball' must be in [0, 5]"),
    ("style", {"name": "ball", "field": "gamma", "value": -0.5}, "must be in [0, 5]"),
    ("style", {"name": "ball", "field": "gamma", "value": math.nan}, "finite"),
    ("style", {"name": "ball", "field": "gamma", "value": None}, "must be a number"),
    ("style", {"name": "ball", "field": "gamma", "value": "2"}, "must be a number"),
    ("style", {"name": "ball", "field": "gamma", "value": True}, "must be a number"),
    ("style", {"name": "ball", "field": "mesh", "value": 1}, "style field"),
    ("style", {"name": "ball", "field": "color", "value": "notacolour"}, "colour"),
    ("style", {"name": "ball", "field": "opacity", "value": 2}, "opacity"),
    ("camera", {"camera": "front"}, "camera must be an object"),
    ("camera", {"camera": {"azimuth": "left"}}, "azimuth"),
    ("camera", {"camera": {"distance": -1}}, "distance"),
    ("camera", {"camera": {"zoom": 2}}, "no fields"),
    ("orbit", {"d_azimuth": math.inf}, "finite"),
    ("zoom", {"factor": 0}, "zoom factor"),
    ("pan", {"dx": "a"}, "pan dx"),
    ("explode", {}, "'explode' is not a message"),
    ("view", {"name": "sideways"}, "no view named 'sideways'"),
    ("view", {"name": ["anterior"]}, "no view named ['anterior']"),
]


@pytest.mark.parametrize("kind, content, expected", BAD, ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(BAD)])
def test_bad_input_is_rejected_and_the_widget_keeps_working(widget, kind, content, expected):
    before = (widget.scene.to_json(), widget.frame_seq)
    request = msg(widget, kind, **content)
    assert expected in widget.error, widget.error
    assert (widget.scene.to_json(), widget.frame_seq) == before, "nothing changed"
    reply, _ = widget.sent[-1]
    assert reply == {"id": request, "view": "test", "type": "error", "request": kind, "message": widget.error}
    msg(widget, "orbit", d_azimuth=5)
    assert widget.frame_seq == before[1] + 1 and widget.error == ""


def test_malformed_messages_are_rejected():
    w = sw.SlineWidget(make_scene(), width=40, height=30)
    w._handle_custom_msg(["not", "a", "dict"], [])
    assert "not a message" in w.error


# -- streaming --------------------------------------------------------------------------------------------------
def test_a_burst_of_input_gives_one_frame_of_the_newest_state():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        az, seq = w.scene.camera.azimuth, w.frame_seq
        for _ in range(10):
            last = msg(w, "orbit", d_azimuth=2, interacting=True)
        assert w.frame_seq == seq, "nothing is rendered while messages are being handled"
        await until(lambda: w.frame_seq > seq)
        await asyncio.sleep(0.02)
        assert w.frame_seq == seq + 1, "stale states were dropped"
        assert w.frame_info["input"]["id"] == last and w.frame_format == "jpeg"
        assert w.camera["azimuth"] == pytest.approx((az + 20) % 360)
        assert w.stats["inputs"] == 10 and w.stats["frames"] == 2

    in_loop(test)


def test_a_batch_applies_its_parts_in_order_and_rejects_what_is_malformed():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        az, seq = w.scene.camera.azimuth, w.frame_seq
        msg(w, "orbit", d_azimuth=5, interacting=True)
        await until(lambda: w.frame_seq > seq)
        last = msg(
            w,
            "batch",
            parts=[
                {"type": "ack", "seq": w.frame_seq, "format": "jpeg", "latencies": [40.0]},
                {"type": "orbit", "d_azimuth": 3, "interacting": True},
                {"type": "zoom", "factor": 0.5, "interacting": True},
            ],
        )
        await until(lambda: w.frame_info["input"]["id"] == last)
        assert w.camera["azimuth"] == pytest.approx((az + 8) % 360)
        st = w.stats
        assert st["acked"] == 1 and st["inputs"] == 3 and st["messages"] == 2 and st["latency_ms"] == 40.0
        distance = w.camera["distance"]
        msg(w, "batch", parts=[{"type": "zoom", "factor": 0.5}, {"type": "orbit", "d_azimuth": "a lot"}])
        assert "orbit d_azimuth must be a number" in w.error and w.camera["distance"] == pytest.approx(distance / 0.5)
        for parts in ("orbit", [{"type": "batch", "parts": []}], [["zoom"]]):
            w.error = ""
            msg(w, "batch", parts=parts)
            assert "not a message the kernel takes" in w.error, parts
        assert w.camera["distance"] == pytest.approx(distance / 0.5)

    in_loop(test)


def test_a_message_updates_the_camera_trait_once_however_much_it_moves():
    # every trait update is a message to the browser, on the thread that shows the frames
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        updates = []
        w.observe(lambda c: updates.append(c.new), "camera")
        az, el = w.camera["azimuth"], w.camera["elevation"]
        msg(w, "orbit", d_azimuth=4, d_elevation=2)
        assert len(updates) == 1 and updates[0]["azimuth"] == pytest.approx(az + 4)
        assert updates[0]["elevation"] == pytest.approx(el + 2)
        msg(
            w,
            "batch",
            parts=[
                {"type": "orbit", "d_azimuth": 1, "d_elevation": 1},
                {"type": "zoom", "factor": 2},
                {"type": "pan", "dx": 0.1, "dy": 0},
            ],
        )
        assert len(updates) == 2 and updates[1] == w.scene.camera.state()
        msg(w, "batch", parts=[{"type": "zoom", "factor": 2}, {"type": "orbit", "d_azimuth": "a lot"}])
        assert "a lot" in w.error and len(updates) == 3, "what was applied before the bad part is synced"
        assert updates[2] == w.scene.camera.state()
        w.scene.camera.azimuth = 10  # from Python: synced at once, as before
        assert len(updates) == 4 and w.camera["azimuth"] == pytest.approx(10)

    in_loop(test)


def test_at_most_two_frames_are_unacknowledged():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        seqs = []
        for _ in range(3):
            msg(w, "orbit", d_azimuth=3, interacting=True)
            await asyncio.sleep(0.05)
            seqs.append(w.frame_seq)
        first = seqs[0] - 1
        assert seqs == [first + 1, first + 2, first + 2], "the third frame waits for an acknowledgement"
        assert w.stats["in_flight"] == 2 and w.stats["waits"] >= 1
        msg(w, "ack", seq=first + 1, format="jpeg", latencies=[50.0], shown_ms=1000.0)
        await until(lambda: w.frame_seq == first + 3)
        assert w.frame_info["input"]["id"] == msg.id - 1  # the frame shows the newest input
        assert w.stats["acked"] == 1 and w.stats["latency_ms"] == 50.0

    in_loop(test)


def test_unacknowledged_frames_are_given_up_on(monkeypatch):
    from sline_widget import streaming

    monkeypatch.setattr(streaming, "ACK_TIMEOUT", 0.05)

    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        for _ in range(4):  # nobody acknowledges: a view that was closed
            msg(w, "orbit", d_azimuth=3, interacting=True)
            await asyncio.sleep(0.08)
        assert w.stats["frames"] >= 4

    in_loop(test)


def test_a_lossless_frame_follows_the_interaction():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60, settle_delay=0.1, interactive_scale=0.5)
        msg(w, "resize", width=80, height=60, pixel_ratio=2)
        await until(lambda: w.frame_format == "png" and w.frame_info["width"] == 160)
        msg(w, "orbit", d_azimuth=10, interacting=True)
        await until(lambda: w.frame_format == "jpeg")
        assert (w.frame_info["width"], w.frame_info["height"]) == (80, 60), "reduced size while interacting"
        assert frame_image(w).shape == (60, 80, 3)
        msg(w, "ack", seq=w.frame_seq)
        await until(lambda: w.frame_format == "png", timeout=2)
        assert frame_image(w).shape[:2] == (120, 160) and w.frame_info["format"] == "png"
        assert np.array_equal(frame_image(w), sw.render(w.scene, 160, 120)[..., :3])

    in_loop(test)


def test_frames_slower_than_the_settle_delay_keep_streaming(monkeypatch):
    # a view answers each streamed frame with its next moves; when a frame takes longer than settle_delay (a
    # large scene), the lossless frame must not come between them, in the middle of the drag
    from sline_widget.rendering import renderer as renderer_module

    frame = renderer_module.Renderer.frame

    def slow_frame(self, *args, **kwargs):
        time.sleep(0.15)
        return frame(self, *args, **kwargs)

    monkeypatch.setattr(renderer_module.Renderer, "frame", slow_frame)

    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60, settle_delay=0.1)
        formats = []
        w.observe(lambda c: formats.append(w.frame_format), "frame_seq")
        for _ in range(4):
            seq = w.frame_seq
            msg(w, "orbit", d_azimuth=3, interacting=True)
            await until(lambda seq=seq: w.frame_seq > seq, timeout=5)
            msg(w, "ack", seq=w.frame_seq)  # the frame arrived: acknowledged with the next moves
        assert formats[-4:] == ["jpeg"] * 4
        await until(lambda: w.frame_format == "png", timeout=5)

    in_loop(test)


def slow_streamed_frames(monkeypatch, pause=0.2, pixels=80 * 60):
    """Make every streamed (single-sampled) frame take longer with its pixels: `pause` seconds (3/15) more at
    `pixels`, within 1/15 s at a quarter of them."""
    from sline_widget.rendering import renderer as renderer_module

    frame = renderer_module.Renderer.frame

    def slow_frame(self, scene, width, height, *args, **kwargs):
        if kwargs.get("samples") == 1:  # busy, not asleep: the frame budget compares sizes by CPU time
            end = time.perf_counter() + pause * width * height / pixels
            while time.perf_counter() < end:
                pass
        return frame(self, scene, width, height, *args, **kwargs)

    monkeypatch.setattr(renderer_module.Renderer, "frame", slow_frame)


async def drag(w, moves):
    """`moves` moves of a drag, each answered by a streamed frame that the view acknowledges; their widths."""
    widths = []
    for _ in range(moves):
        seq = w.frame_seq
        msg(w, "orbit", d_azimuth=3, interacting=True)
        await until(lambda seq=seq: w.frame_seq > seq and w.frame_format == "jpeg", timeout=5)
        widths.append(w.frame_info["width"])
        msg(w, "ack", seq=w.frame_seq)
    return widths


def test_streamed_frames_slower_than_interactive_fps_are_drawn_smaller_and_the_png_stays_full_size(monkeypatch):
    slow_streamed_frames(monkeypatch)

    async def test():
        w = sw.SlineWidget(make_scene(), width=160, height=120, settle_delay=0.1)
        assert w.interactive_fps == 15 and w.interactive_scale == 0.5
        widths = await drag(w, 4)
        assert widths[0] == 80 and widths[-1] == 40, widths  # half of interactive_scale across at the least
        await until(lambda: w.frame_format == "png", timeout=5)
        assert w.frame_info["width"] == 160
        assert (await drag(w, 1)) == [40], "the next drag starts at the size the last one ended at"
        assert w.stats["streamed_width"] is not None
        w.interactive_fps = 0  # held at interactive_scale
        assert (await drag(w, 3)) == [80] * 3

    in_loop(test)


def test_smaller_streamed_frames_draw_coarser_copies(monkeypatch):
    slow_streamed_frames(monkeypatch)

    async def test():
        scene = fine_ball()
        w = sw.SlineWidget(scene, width=160, height=120, settle_delay=0.1, interactive_faces=5000)
        faces = streamed_faces(w)
        detail.prepare(scene, 5000, wait=True)
        await drag(w, 2)
        # at the floor, a quarter of the pixels: a quarter of the faces, once their copy is made
        cut = round(5000 * FrameBudget.FLOOR**2)
        assert w._interactive_max_faces() in (cut, 5000)
        detail.prepare(scene, cut, wait=True)
        await drag(w, 1)
        assert 2000 <= faces[0] <= 5000 and faces[-1] <= cut, faces

    in_loop(test)


def slow_steps(monkeypatch, pause=0.1):
    """Make every step of a frame drawn in steps take `pause` seconds longer (a large scene's), and draw
    translucent layers by depth peeling, a step per layer (sorted, a frame of two structures has two steps)."""
    from sline_widget.rendering import renderer as renderer_module

    monkeypatch.setattr(renderer_module.get_renderer(), "sorted", False)

    steps_of = renderer_module.Renderer.frame_steps

    def slow(self, *args, **kwargs):
        inner = steps_of(self, *args, **kwargs)
        while True:
            time.sleep(pause)
            try:
                next(inner)
            except StopIteration as done:
                return done.value
            yield

    monkeypatch.setattr(renderer_module.Renderer, "frame_steps", slow)


def hatched_scene():
    scene = make_scene()
    for s in scene:
        s.gamma = 3.5  # hatched and translucent: a step per structure and per layer of depth peeling
    return scene


def test_a_drag_begun_while_the_lossless_frame_is_drawn_drops_it(monkeypatch):
    # the lossless frame is drawn in steps from the loop; moves that come meanwhile are answered by a streamed
    # frame at once, and the lossless frame that follows shows where they led
    slow_steps(monkeypatch)

    async def test():
        w = sw.SlineWidget(hatched_scene(), width=80, height=60, settle_delay=0.05)
        formats = []
        w.observe(lambda c: formats.append(w.frame_format), "frame_seq")
        msg(w, "orbit", d_azimuth=10, interacting=True)
        await until(lambda: w.frame_format == "jpeg")
        msg(w, "ack", seq=w.frame_seq)
        await until(lambda: w._stream.still is not None)  # the interaction settled: the lossless frame is under way
        seq = w.frame_seq
        msg(w, "orbit", d_azimuth=20, interacting=True)
        await until(lambda: w.frame_seq > seq, timeout=2)
        assert w.frame_format == "jpeg", "the moves were answered before the lossless frame was done"
        msg(w, "ack", seq=w.frame_seq)
        await until(lambda: w.frame_format == "png", timeout=5)
        assert formats == ["jpeg", "jpeg", "png"]
        assert np.array_equal(frame_image(w), sw.render(w.scene, 80, 60)[..., :3])

    in_loop(test)


def test_a_lossless_frame_whose_renderer_drew_another_in_a_pause_is_drawn_again(monkeypatch):
    slow_steps(monkeypatch)

    async def test():
        w = sw.SlineWidget(hatched_scene(), width=80, height=60, settle_delay=0.05)
        msg(w, "orbit", d_azimuth=10, interacting=True)
        await until(lambda: w.frame_format == "jpeg")
        msg(w, "ack", seq=w.frame_seq)
        await until(lambda: w._stream.still is not None)
        other = hatched_scene()  # a cell's render of the same size, say, between two steps: the same targets
        other.camera.orbit(90)
        assert not np.array_equal(sw.render(other, 80, 60), sw.render(w.scene, 80, 60))
        await until(lambda: w.frame_format == "png", timeout=5)
        assert np.array_equal(frame_image(w), sw.render(w.scene, 80, 60)[..., :3])

    in_loop(test)


def test_panel_edits_stream_too():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60, settle_delay=0.5)
        for g in (4.5, 4.0, 3.5):
            msg(w, "style", name="ball", field="gamma", value=g, interacting=True)
        await until(lambda: w.frame_format == "jpeg")
        assert w.scene["ball"].gamma == 3.5
        msg(w, "ack", seq=w.frame_seq)
        await until(lambda: w.frame_format == "png")

    in_loop(test)


def test_messages_from_another_thread_are_handled_on_the_kernel_loop():
    # JupyterLab may deliver comm messages on a kernel subshell's thread; GL and the comm stay on the loop
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        threads = []
        render = w._render
        w._render = lambda **kw: (threads.append(threading.get_ident()), render(**kw))
        seq = w.frame_seq
        t = threading.Thread(target=lambda: msg(w, "orbit", d_azimuth=15, interacting=True))
        t.start()
        t.join()
        await until(lambda: w.frame_seq > seq)
        assert threads == [threading.get_ident()]

    in_loop(test)


def test_frame_statistics():
    async def test():
        w = sw.SlineWidget(make_scene(), width=80, height=60)
        w.reset_stats()
        shown = 0.0
        for i in range(5):
            msg(w, "orbit", d_azimuth=2, interacting=True)
            await until(lambda i=i: w.stats["frames"] == i + 1)
            shown += 100.0  # the browser shows one every 100 ms
            # three pointer events merged into the move this frame answers, the oldest 100 ms before it showed
            msg(
                w,
                "batch",
                parts=[
                    {
                        "type": "ack",
                        "seq": w.frame_seq,
                        "format": "jpeg",
                        "latencies": [100.0 + i, 80.0 + i, 60.0 + i],
                        "oldest_latencies": [100.0 + i],
                        "shown_ms": shown,
                    }
                ],
            )
        st = w.stats
        assert st["frames"] == st["acked"] == 5 and st["in_flight"] == 0
        assert st["fps"] == pytest.approx(10.0) and st["latency_ms"] == 82.0 and st["oldest_latency_ms"] == 102.0
        assert st["latency_p90_ms"] == 102.0
        assert st["render_ms"] > 0 and st["frame_kb"] > 0

    in_loop(test)


def test_streamed_frames_use_the_level_of_detail_and_the_png_the_full_meshes():
    async def test():
        scene = fine_ball()
        w = sw.SlineWidget(scene, width=80, height=60, settle_delay=0.1, interactive_faces=5000)
        frames = [(w.frame_info["format"], w.frame_info["faces"])]  # the first frame comes with the widget
        w.observe(lambda c: frames.append((c.new.get("format"), c.new.get("faces"))), "frame_info")
        detail.prepare(scene, 5000, wait=True)  # made in the background since the first frame
        msg(w, "orbit", d_azimuth=10, interacting=True)
        await until(lambda: len(frames) >= 3)
        (png, n_full), (jpeg, n_streamed), (png2, n_after) = frames[:3]
        assert (png, jpeg, png2) == ("png", "jpeg", "png")
        assert n_full == n_after == 20480 and 2000 <= n_streamed <= 5000
        w.interactive_faces = 0  # never decimate
        for seq in range(1, w.frame_seq + 1):
            msg(w, "ack", seq=seq)
        msg(w, "orbit", d_azimuth=10, interacting=True)
        await until(lambda: any(f[0] == "jpeg" for f in frames[3:]))
        assert next(f for f in frames[3:] if f[0] == "jpeg") == ("jpeg", 20480), frames

    in_loop(test)


def test_the_first_streamed_frame_is_drawn_unseen_while_the_view_shows_the_lossless_one(monkeypatch):
    # its shader variants compiled and its buffers uploaded before the drag, once per state and size
    from sline_widget.rendering.renderer import Renderer

    async def test():
        drawn = []
        frame = Renderer.frame

        def recorded(self, scene, width, height, transparent=False, samples=4, layers=False, max_faces=None):
            drawn.append((width, height, samples))
            return frame(self, scene, width, height, transparent, samples, layers, max_faces)

        monkeypatch.setattr(Renderer, "frame", recorded)
        scene = make_scene()
        w = sw.SlineWidget(scene, width=120, height=90, interactive_faces=0)
        seq = w.frame_seq
        await until(lambda: len(drawn) == 2, timeout=10)
        assert drawn == [(120, 90, 4), (*w._streamed()[:2], 1)] and w.frame_seq == seq  # nothing sent
        await asyncio.sleep(0.5)
        w.sent = []
        w.send = lambda content, buffers=None: w.sent.append(content)
        msg(w, "ack", seq=seq)
        w._relabel()  # the same frame sent again: the same state, no warm-up
        await asyncio.sleep(3 * streaming.WARM_DELAY)
        assert len(drawn) == 2
        scene["ball"].gamma = 3.5  # a new state: its lossless frame (drawn in steps), then its warm-up
        await until(lambda: len(drawn) == 3, timeout=10)
        assert drawn[2][2] == 1 and w.frame_format == "png"

    in_loop(test)


def test_the_copies_for_streaming_are_made_before_the_first_drag():
    async def test():
        scene = fine_ball()
        assert not detail.ready(scene, 4321)
        sw.SlineWidget(scene, width=80, height=60, interactive_faces=4321)  # its first frame, no drag
        await until(lambda: detail.ready(scene, 4321), timeout=30)

    in_loop(test)


def test_frames_stream_from_the_full_meshes_until_the_copies_are_made(monkeypatch):
    made = threading.Event()
    make = detail._make
    monkeypatch.setattr(detail, "_make", lambda mesh, faces: made.wait(30) and make(mesh, faces))

    async def test():
        scene = fine_ball()
        w = sw.SlineWidget(scene, width=80, height=60, settle_delay=5.0, interactive_faces=3210)
        streamed = streamed_faces(w)
        msg(w, "orbit", d_azimuth=5, interacting=True)
        await until(lambda: streamed)
        assert streamed == [20480], "the copy is still being made: the full mesh, not a wait"
        made.set()
        await until(lambda: detail.ready(scene, 3210), timeout=30)
        msg(w, "ack", seq=w.frame_seq)
        msg(w, "orbit", d_azimuth=5, interacting=True)
        await until(lambda: len(streamed) > 1)
        assert streamed[1] <= 3210, streamed

    try:
        in_loop(test)
    finally:
        made.set()


def test_interactive_faces_must_be_none_zero_or_a_count():
    w = sw.SlineWidget(make_scene(), width=40, height=30)
    with pytest.raises(traitlets.TraitError, match="interactive_faces"):
        w.interactive_faces = -5
    assert w.interactive_faces is None
    w.interactive_faces = 0


def test_a_failing_decimation_keeps_the_full_meshes(monkeypatch):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(5), name="ball")
    calls = []

    def broken(mesh, faces):
        calls.append(faces)
        raise RuntimeError("decimation failed")

    monkeypatch.setattr(sw.Mesh, "decimated", broken)
    assert not detail.prepare(scene, 5000)
    with pytest.raises(RuntimeError):
        detail.prepare(scene, 5000, wait=True)
    assert not detail.prepare(scene, 5000) and len(calls) == 1, "a failed job is not started again"


def test_the_level_of_detail_job_makes_the_fields_the_frames_draw_with(monkeypatch):
    from sline_widget import geometry as geo
    from sline_widget.rendering import get_renderer

    scene = sw.Scene()
    # a mesh no other test draws: the renderer keeps GPU buffers (and their fields) per mesh content
    scene.add(trimesh.creation.icosphere(5).apply_scale(1.2345), name="ball", gamma=2.5)
    detail.prepare(scene, 5000, wait=True)
    (reduced,) = detail.reduced_meshes(scene, 5000).values()

    def recompute(*args):
        raise AssertionError("the frame computed the decimated mesh's fields itself")

    monkeypatch.setattr(geo.fields, "_compute", recompute)
    geo.clear_cache()  # the copy keeps its own, whatever the shared cache holds
    get_renderer().frame(scene, 40, 30, samples=1, max_faces=5000)
    assert get_renderer().detail["ball"] is reduced
