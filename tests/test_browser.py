"""End to end: the widget in a real JupyterLab, driven by Playwright with Debian's Chromium.

One JupyterLab and one page for the module; the tests run in file order on the same widget. Python state is
read back through a kernel cell that prints it.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
pytestmark = pytest.mark.skipif(
    not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed (apt-get install chromium)"
)
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TOKEN = "sline-test"

CELLS = [
    """import json, sline_widget as sw, trimesh
scene = sw.Scene()
scene.add(trimesh.creation.icosphere(3), name="ball", color="red", group="demo")
scene.add(trimesh.creation.icosphere(2, radius=0.4).apply_translation((1.3, 0, 0)), name="moon",
          color="#4682b4", group="demo/sky")
w = sw.SlineWidget(scene, width=320, height=240)
w""",
    """print("STATE", json.dumps({"camera": w.scene.camera.state(), "error": w.error, "stats": w.stats,
                           "styles": {s.name: s.style() for s in w.scene}, "selected": w.selected, "quiz": w.quiz}))""",
    """w.scene["ball"].gamma = 0.5""",
    """w.settle_delay = 2.0""",
    """w.settle_delay = 0.3""",
    """w.width = 1600""",
    """w.width = 320""",
    """w.scene.camera.set(azimuth=40, elevation=25)
w.scene.views["overview"] = w.scene.camera""",
    """fit = sw.Camera(**w.scene.camera.state())
fit.fit(w.scene)
print("FIT", json.dumps(fit.state()))""",
    # 9: a third structure and a view straight from the front; 10: where each structure's centre lies in the view
    """scene.add(trimesh.creation.box(extents=(0.8, 0.8, 0.8)).apply_translation((-2, 0, 0)), name="cube",
          color="green", gamma=3.5)
w.scene.camera.set(azimuth=0, elevation=0)
w.scene.camera.fit(w.scene)""",
    """print("CENTRES", json.dumps({s.name: (w.scene.camera.project(s.mesh.vertices.mean(axis=0), 320, 240)[0]
                                      / (320, 240)).tolist() for s in w.scene}))""",
    'w.selected = "cube"',
    """w.scene.label("moon", "the moon", size=30)""",
]


# -- harness (the benchmark uses it too) ------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_lab(root: Path, cells: list[str], name: str = "view.ipynb"):
    """JupyterLab on 127.0.0.1 serving `root`, with a notebook of `cells`; returns (process, notebook url)."""
    settings = root / "settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text(
        json.dumps({"fetchNews": "false", "checkForUpdates": False})
    )
    nb = {
        "cells": [
            {"cell_type": "code", "metadata": {}, "source": c, "outputs": [], "execution_count": None} for c in cells
        ],
        "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
        "nbformat": 4,
        "nbformat_minor": 5,
    }
    (root / name).write_text(json.dumps(nb))
    port = free_port()
    env = dict(os.environ, JUPYTERLAB_SETTINGS_DIR=str(root / "settings"), JUPYTER_CONFIG_DIR=str(root / "config"))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jupyterlab",
            "--no-browser",
            "--allow-root",
            f"--port={port}",
            "--ip=127.0.0.1",
            f"--IdentityProvider.token={TOKEN}",
            f"--ServerApp.root_dir={root}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(120):
        try:
            urllib.request.urlopen(f"{url}/api/status?token={TOKEN}", timeout=1)
            return proc, f"{url}/lab/tree/{name}?token={TOKEN}"
        except OSError:
            time.sleep(0.5)
    stop_lab(proc)
    raise RuntimeError("JupyterLab did not start within 60 s")


def stop_lab(proc) -> None:
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=30)


def open_notebook(browser, url: str, errors: list):
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.locator(".jp-Notebook .jp-Cell .cm-content").first.click(timeout=60_000)
    page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=60_000)
    # on a loaded machine JupyterLab may ask for a kernel although the notebook names one (its kernel specs
    # arrived after the notebook); the dialog would take every key press meant for the cells
    from playwright.sync_api import TimeoutError as NoDialog

    dialog = page.locator(".jp-Dialog", has_text="Select Kernel")
    try:
        dialog.wait_for(state="visible", timeout=3_000)
    except NoDialog:
        return page
    dialog.locator("button", has_text="Select").click()
    dialog.wait_for(state="hidden", timeout=10_000)
    page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=60_000)
    return page


def run_cell(page, index: int, timeout: float = 60_000, expect: str | None = None) -> str:
    """Run one cell (Ctrl+Enter, focus stays) and return its output text once it has finished, and with
    `expect` once that text shows in it: JupyterLab may number the cell before its printed output arrives."""
    cell = page.locator(".jp-Notebook .jp-Cell").nth(index)
    prompt = cell.locator(".jp-InputPrompt")
    before = prompt.inner_text()
    cell.locator(".cm-content").click()
    page.keyboard.press("Control+Enter")
    handle = prompt.element_handle()
    page.wait_for_function(
        "([el, before]) => { const t = el.textContent.trim(); return t !== before.trim() && /\\[\\d+\\]/.test(t); }",
        arg=[handle, before],
        timeout=timeout,
    )
    output = cell.locator(".jp-OutputArea")
    if expect is not None:
        page.wait_for_function(
            "([el, text]) => el.innerText.includes(text)", arg=[output.element_handle(), expect], timeout=timeout
        )
    return output.inner_text()


def wait_settled(page, after_seq: int, timeout: float = 30_000) -> int:
    """Wait for a lossless frame newer than `after_seq`; returns its sequence number."""
    page.wait_for_function(
        "(s) => { const v = document.querySelector('.sline-widget .sline-view');"
        " return v && Number(v.dataset.frameSeq) > s && v.dataset.frameFormat === 'png'; }",
        arg=after_seq,
        timeout=timeout,
    )
    return frame_seq(page)


def settle(page, *actions) -> int:
    """Do `actions` in turn and wait for the lossless frame that follows them; returns its sequence number."""
    seq = frame_seq(page)
    for action in actions:
        action()
    return wait_settled(page, seq)


def frame_seq(page) -> int:
    return int(page.locator(".sline-widget .sline-view").get_attribute("data-frame-seq") or 0)


def drag(page, locator, dx: float, dy: float, steps: int = 12, delay: float = 0.0):
    locator.scroll_into_view_if_needed()
    box = locator.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, steps + 1):
        page.mouse.move(x + dx * i / steps, y + dy * i / steps)
        if delay:
            time.sleep(delay)
    page.mouse.up()


# -- fixtures --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    proc, url = start_lab(tmp_path_factory.mktemp("lab"), CELLS)
    yield url
    stop_lab(proc)


@pytest.fixture(scope="module")
def session(lab):
    from playwright.sync_api import sync_playwright

    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = open_notebook(browser, lab, errors)
        # a kernel's first start on a fresh install compiles and imports the whole stack: once, on a new machine,
        # this cell took over 60 s
        run_cell(page, 0, timeout=180_000)
        page.locator(".sline-widget img.sline-frame").wait_for(timeout=60_000)
        yield page, errors
        browser.close()


def state(page) -> dict:
    out = run_cell(page, 1, expect="STATE")
    return json.loads(out[out.index("STATE") + 5 :].strip())


def shot(page) -> np.ndarray:
    png = page.locator(".sline-widget img.sline-frame").screenshot()
    return np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(int)


# -- tests -----------------------------------------------------------------------------------------------------
def test_widget_shows_its_frame_and_panel(session):
    page, _ = session
    page.wait_for_function(
        "() => { const i = document.querySelector('img.sline-frame');"
        " return i && i.complete && i.naturalWidth === 320 && i.naturalHeight === 240; }",
        timeout=60_000,
    )
    img = shot(page)
    red = (img[..., 0] > 150) & (img[..., 1] < 100) & (img[..., 2] < 100)
    assert red.mean() > 0.05, "the red ball is visible in the browser"
    for name in ("ball", "moon"):
        assert page.locator(f'.sline-widget [data-structure="{name}"] input[type=range]').count() == 1
    assert page.locator('.sline-widget [data-group="demo/sky"]').count() == 1
    assert "silhouette" in page.locator(".sline-widget .sline-scale").inner_text()


def test_drag_orbits_the_python_camera_and_changes_the_picture(session):
    page, _ = session
    before_camera = state(page)["camera"]
    before = shot(page)
    settle(page, lambda: drag(page, page.locator(".sline-widget .sline-view"), 120, 40))
    after_camera = state(page)["camera"]
    assert abs(after_camera["azimuth"] - before_camera["azimuth"]) > 10
    assert after_camera["elevation"] > before_camera["elevation"]
    assert np.abs(shot(page) - before).mean() > 1, "the picture moved"
    # every frame is acknowledged once shown, also those whose acknowledgement waited for the next moves
    for _ in range(5):
        st = state(page)["stats"]
        if st["in_flight"] == 0:
            break
    assert st["acked"] >= 1 and st["in_flight"] == 0


@pytest.mark.parametrize("decoder", ["webcodecs", "blob"])
def test_streamed_frames_show_on_the_canvas_while_dragging(session, decoder):
    page, _ = session
    view = page.locator(".sline-widget .sline-view")
    if decoder == "blob":  # a browser without WebCodecs' ImageDecoder, or a page outside a secure context
        page.evaluate("() => { window.slineSavedDecoder = window.ImageDecoder; delete window.ImageDecoder; }")
    run_cell(page, 3)  # the lossless frame waits 2 s: time to look at the streamed one
    try:
        seq = frame_seq(page)
        drag(page, view, 80, 0)
        page.wait_for_function(
            "(s) => { const v = document.querySelector('.sline-widget .sline-view');"
            " return Number(v.dataset.frameSeq) > s && v.dataset.frameFormat === 'jpeg'; }",
            arg=seq,
            timeout=30_000,
        )
        # the canvas copied into a 2D one: the share of its pixels unlike the background corner
        looked = page.evaluate("""() => {
            const c = document.querySelector('.sline-widget canvas.sline-stream');
            const copy = document.createElement('canvas');
            copy.width = c.width; copy.height = c.height;
            const g = copy.getContext('2d');
            g.drawImage(c, 0, 0);
            const px = g.getImageData(0, 0, c.width, c.height).data;
            let drawn = 0;
            for (let i = 0; i < px.length; i += 4)
                if (Math.abs(px[i] - px[0]) + Math.abs(px[i + 1] - px[1]) + Math.abs(px[i + 2] - px[2]) > 60) drawn++;
            return { hidden: c.hidden, width: c.width, shown: c.parentElement.clientWidth,
                     drawn: drawn / (px.length / 4), decoder: typeof ImageDecoder };
        }""")
    finally:
        page.evaluate("() => { if (window.slineSavedDecoder) window.ImageDecoder = window.slineSavedDecoder; }")
        run_cell(page, 4)
    assert looked["decoder"] == ("function" if decoder == "webcodecs" else "undefined")
    assert not looked["hidden"] and abs(looked["width"] - looked["shown"] / 2) <= 1, looked  # interactive_scale
    assert looked["drawn"] > 0.03, f"the streamed frame is on the canvas: {looked}"
    wait_settled(page, seq)
    assert page.locator(".sline-widget canvas.sline-stream").is_hidden(), "the lossless frame replaces it"


def test_wheel_zooms_shift_drag_pans_double_click_fits(session):
    page, _ = session
    view = page.locator(".sline-widget .sline-view")
    cam = state(page)["camera"]
    seq = frame_seq(page)
    view.scroll_into_view_if_needed()
    box = view.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.wheel(0, -300)
    seq = wait_settled(page, seq)
    zoomed = state(page)["camera"]
    assert zoomed["distance"] < 0.8 * cam["distance"]
    page.keyboard.down("Shift")
    drag(page, view, 60, 0)
    page.keyboard.up("Shift")
    seq = wait_settled(page, seq)
    panned = state(page)["camera"]
    assert panned["target"] != zoomed["target"] and panned["azimuth"] == zoomed["azimuth"]
    # the fit from this direction (the screen box's, so it depends on the direction)
    out = run_cell(page, 8, expect="FIT")
    expected = json.loads(out[out.index("FIT") + 3 :].strip())
    view.dblclick()
    wait_settled(page, seq)
    fitted = state(page)["camera"]
    assert fitted["target"] == pytest.approx(expected["target"])
    assert fitted["distance"] == pytest.approx(expected["distance"])


def test_touch_pinch_zooms_and_one_finger_orbits(session):
    page, _ = session
    view = page.locator(".sline-widget .sline-view")
    view.scroll_into_view_if_needed()
    box = view.bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    cdp = page.context.new_cdp_session(page)
    cdp.send("Emulation.setTouchEmulationEnabled", {"enabled": True, "maxTouchPoints": 2})

    def touch(kind, points):
        cdp.send(
            "Input.dispatchTouchEvent",
            {"type": kind, "touchPoints": [{"x": x, "y": y, "id": i} for i, (x, y) in enumerate(points)]},
        )

    try:
        before = state(page)["camera"]
        seq = frame_seq(page)
        touch("touchStart", [(cx - 20, cy), (cx + 20, cy)])
        for i in range(1, 11):  # the fingers spread from 40 to 160 px apart: 4× closer
            touch("touchMove", [(cx - 20 - 6 * i, cy), (cx + 20 + 6 * i, cy)])
        touch("touchEnd", [])
        seq = wait_settled(page, seq)
        pinched = state(page)["camera"]
        assert pinched["distance"] == pytest.approx(before["distance"] / 4, rel=0.05)
        touch("touchStart", [(cx, cy)])
        for i in range(1, 11):
            touch("touchMove", [(cx + 8 * i, cy)])
        touch("touchEnd", [])
        seq = wait_settled(page, seq)
        assert state(page)["camera"]["azimuth"] == pytest.approx((pinched["azimuth"] - 80 * 0.4) % 360)
    finally:
        cdp.send("Emulation.setTouchEmulationEnabled", {"enabled": False})
        cdp.detach()
    view.dblclick()  # fit again for the tests that follow
    wait_settled(page, seq)


def test_the_frame_follows_the_size_of_the_cell(session):
    page, _ = session
    seq = frame_seq(page)
    page.set_viewport_size({"width": 520, "height": 900})
    try:
        wait_settled(page, seq)
        width = page.evaluate("() => document.querySelector('.sline-widget .sline-view').clientWidth")
        assert width < 320
        page.wait_for_function(
            "(w) => document.querySelector('img.sline-frame').naturalWidth === w", arg=width, timeout=10_000
        )
    finally:
        settle(page, lambda: page.set_viewport_size({"width": 1200, "height": 900}))


def test_the_panel_stays_beside_a_view_wider_than_the_cell(session):
    page, _ = session
    seq = frame_seq(page)
    run_cell(page, 5)  # wider than the cell: the view narrows so that the panel keeps its place beside it
    try:
        seq = wait_settled(page, seq)
        at = page.evaluate("""() => { const box = (q) => document.querySelector(q).getBoundingClientRect();
            const [root, view, panel] = ['.sline-widget', '.sline-widget .sline-view', '.sline-widget .sline-panel']
                .map(box);
            return { root: root.width, view: view.width, viewTop: view.top, panelTop: panel.top,
                     panelLeft: panel.left, viewRight: view.right }; }""")
        assert at["panelTop"] == at["viewTop"] and at["panelLeft"] > at["viewRight"], at
        assert 300 < at["view"] < 1600 and at["view"] + 260 <= at["root"], at
        page.wait_for_function(
            "(w) => document.querySelector('img.sline-frame').naturalWidth === w", arg=round(at["view"]), timeout=10_000
        )
    finally:
        run_cell(page, 6)
        wait_settled(page, seq)


def test_slider_sets_gamma_in_python_and_the_picture(session):
    page, _ = session
    before = shot(page)
    seq = frame_seq(page)
    slider = page.locator('.sline-widget [data-structure="ball"] input[type=range]')
    slider.fill("1")
    wait_settled(page, seq)
    assert state(page)["styles"]["ball"]["gamma"] == 1.0
    assert page.locator('.sline-widget [data-structure="ball"] .sline-stage').inner_text() == "contours"
    assert np.abs(shot(page) - before).mean() > 1, "the ball is drawn as lines now"


def test_python_change_moves_the_slider(session):
    page, _ = session
    seq = frame_seq(page)
    run_cell(page, 2)
    slider = page.locator('.sline-widget [data-structure="ball"] input[type=range]')
    page.wait_for_function("(el) => Number(el.value) === 0.5", arg=slider.element_handle(), timeout=10_000)
    wait_settled(page, seq)


def open_style(page, row: str):
    """Open the style drawer of a row (`data-structure=…` or `data-group=…`) behind its ⋯ button."""
    button = page.locator(f".sline-widget [{row}] .sline-more")
    if button.get_attribute("aria-expanded") != "true":
        button.click()
    page.locator(f".sline-widget [{row}] .sline-style").wait_for(state="visible", timeout=10_000)


def test_stipple_switch_sets_the_hatching_style(session):
    page, _ = session
    open_style(page, 'data-structure="moon"')
    open_style(page, 'data-group="demo"')
    switch = page.locator('.sline-widget [data-structure="moon"] .sline-stipple input')
    settle(page, switch.check)
    assert state(page)["styles"]["moon"]["hatching"] == "stipple"
    group = page.locator('.sline-widget [data-group="demo"] .sline-stipple input')
    page.wait_for_function("(el) => el.indeterminate", arg=group.element_handle(), timeout=10_000)
    settle(page, group.click)  # an indeterminate checkbox turns checked: every member stippled
    styles = state(page)["styles"]
    assert styles["ball"]["hatching"] == styles["moon"]["hatching"] == "stipple"
    settle(page, group.click)
    assert not group.is_checked() and state(page)["styles"]["ball"]["hatching"] == "lines"


def test_style_drawer_sets_line_colour_and_halo_of_a_structure_and_of_a_group(session):
    page, _ = session
    open_style(page, 'data-structure="moon"')
    open_style(page, 'data-group="demo"')
    colour = page.locator('.sline-widget [data-structure="moon"] .sline-line-color input')
    settle(page, lambda: colour.fill("#0000ff"))
    assert state(page)["styles"]["moon"]["line_color"] == "#0000ff"
    box = page.locator('.sline-widget [data-structure="moon"] .sline-halo input')
    assert box.input_value() == "0.6"
    settle(page, lambda: box.fill("0.3"), lambda: box.press("Enter"))
    assert state(page)["styles"]["moon"]["halo"] == 0.3
    group = page.locator('.sline-widget [data-group="demo"] .sline-halo input')
    page.wait_for_function("(el) => el.value === ''", arg=group.element_handle(), timeout=10_000)  # mixed
    settle(page, lambda: group.fill("0.8"), lambda: group.press("Enter"))
    styles = state(page)["styles"]
    assert styles["ball"]["halo"] == styles["moon"]["halo"] == 0.8
    page.wait_for_function("(el) => el.value === '0.8'", arg=box.element_handle(), timeout=10_000)
    box.fill("1.5")  # out of range: said in the view, the box shows the kernel's value again
    box.press("Enter")
    message = page.locator(".sline-widget .sline-message")
    page.wait_for_function(
        "(el) => !el.hidden && el.textContent.includes('halo')", arg=message.element_handle(), timeout=10_000
    )
    page.wait_for_function("(el) => el.value === '0.8'", arg=box.element_handle(), timeout=10_000)
    assert state(page)["styles"]["moon"]["halo"] == 0.8
    message.click()
    message.wait_for(state="hidden", timeout=10_000)


def test_style_drawer_sets_the_line_width_of_a_structure(session):
    page, _ = session
    open_style(page, 'data-structure="ball"')
    box = page.locator('.sline-widget [data-structure="ball"] .sline-line-width input')
    assert box.input_value() == "1"
    settle(page, lambda: box.fill("2.5"), lambda: box.press("Enter"))
    assert state(page)["styles"]["ball"]["line_width"] == 2.5
    settle(page, lambda: box.fill("1"), lambda: box.press("Enter"))
    assert state(page)["styles"]["ball"]["line_width"] == 1.0


def test_occlusion_beside_opacity_sets_a_group_and_a_structure(session):
    page, _ = session
    group = page.locator('.sline-widget [data-group="demo"] input.sline-occlusion')
    one = page.locator('.sline-widget [data-structure="moon"] input.sline-occlusion')
    assert group.input_value() == one.input_value() == "0"
    settle(page, lambda: group.fill("1"), lambda: group.press("Enter"))
    styles = state(page)["styles"]
    assert styles["ball"]["occlusion"] == styles["moon"]["occlusion"] == 1.0
    page.wait_for_function("(el) => el.value === '1'", arg=one.element_handle(), timeout=10_000)
    settle(page, lambda: one.fill("0.5"), lambda: one.press("Enter"))
    styles = state(page)["styles"]
    assert styles["moon"]["occlusion"] == 0.5 and styles["ball"]["occlusion"] == 1.0
    page.wait_for_function("(el) => el.value === ''", arg=group.element_handle(), timeout=10_000)  # mixed
    settle(page, lambda: group.fill("0"), lambda: group.press("Enter"))
    styles = state(page)["styles"]
    assert styles["ball"]["occlusion"] == styles["moon"]["occlusion"] == 0.0


def test_bad_input_is_shown_and_the_kernel_keeps_working(session):
    page, _ = session
    opacity = page.locator('.sline-widget [data-structure="moon"] input.sline-opacity')
    opacity.fill("7")
    opacity.press("Enter")
    message = page.locator(".sline-widget .sline-message")
    # the kernel's word on this edit, not one still shown from before
    page.wait_for_function(
        "(el) => !el.hidden && el.textContent.includes('opacity')", arg=message.element_handle(), timeout=10_000
    )
    page.wait_for_function("(el) => Number(el.value) === 1", arg=opacity.element_handle(), timeout=10_000)
    s = state(page)
    assert s["styles"]["moon"]["opacity"] == 1.0 and "opacity" in s["error"]
    settle(page, lambda: drag(page, page.locator(".sline-widget .sline-view"), -60, 0))
    assert state(page)["error"] == ""


def test_export_button_downloads_a_png(session):
    page, _ = session
    with page.expect_download(timeout=30_000) as info:
        page.locator(".sline-widget .sline-export").click()
    path = info.value.path()
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (640, 480)  # the view at export_scale 2
        assert np.asarray(im.convert("RGB")).std() > 5


def test_view_buttons_move_the_camera_to_the_views(session):
    page, _ = session
    settle(page, lambda: run_cell(page, 7))  # a bookmark "overview" at azimuth 40, elevation 25
    bookmark = page.locator('.sline-widget .sline-views button[value="overview"]')
    bookmark.wait_for(timeout=10_000)
    assert page.locator(".sline-widget .sline-views .sline-anatomical").all_inner_texts() == list("APLRSI")
    before = shot(page)
    settle(page, page.locator('.sline-widget .sline-views button[value="anterior"]').click)
    camera = state(page)["camera"]
    assert (camera["azimuth"], camera["elevation"], camera["up"]) == (180, 0, "z")
    assert np.abs(shot(page) - before).mean() > 1, "the picture shows the front"
    settle(page, bookmark.click)
    camera = state(page)["camera"]
    assert (camera["azimuth"], camera["elevation"]) == (40, 25)
    assert np.abs(shot(page) - before).mean() < 1, "the bookmark's picture again"


# -- picking, labels and the quiz (issue 20) ---------------------------------------------------------------------
def centres(page) -> dict:
    out = run_cell(page, 10, expect="CENTRES")
    return json.loads(out[out.index("CENTRES") + 7 :].strip())


def at(page, fx: float, fy: float) -> tuple[float, float]:
    """The page coordinates of a point of the view, in fractions of its width and height."""
    view = page.locator(".sline-widget .sline-view")
    view.scroll_into_view_if_needed()
    box = view.bounding_box()
    return box["x"] + fx * box["width"], box["y"] + fy * box["height"]


def frame_shot(page) -> np.ndarray:
    """`shot` without the overlays over the frame (the quiz's name card, the tooltip)."""
    hide = "(v) => document.querySelectorAll('.sline-card, .sline-tooltip').forEach((e) => (e.style.visibility = v))"
    page.evaluate(hide, "hidden")
    try:
        return shot(page)
    finally:
        page.evaluate(hide, "")


def selected_row(page, name: str):
    return page.locator(f'.sline-widget [data-structure="{name}"].sline-selected')


def test_a_click_on_each_structure_selects_it_and_empty_space_clears_it(session):
    page, _ = session
    settle(page, lambda: run_cell(page, 9))
    where = centres(page)
    assert sorted(where) == ["ball", "cube", "moon"]
    page.locator('.sline-widget [data-structure="cube"]').wait_for(timeout=10_000)
    camera = state(page)["camera"]
    for name, (fx, fy) in where.items():
        page.mouse.click(*at(page, fx, fy))
        selected_row(page, name).wait_for(timeout=10_000)
        assert page.locator(".sline-widget .sline-row.sline-selected").count() == 1
        assert state(page)["selected"] == name
    page.mouse.click(*at(page, 0.02, 0.03))
    page.wait_for_function("() => !document.querySelector('.sline-widget .sline-selected')", timeout=10_000)
    s = state(page)
    assert s["selected"] is None
    assert s["camera"] == camera, "a click is not a drag: the camera stayed"


def test_hovering_shows_the_name_and_python_selects_a_row(session):
    page, _ = session
    where = centres(page)
    tooltip = page.locator(".sline-widget .sline-tooltip")
    page.mouse.move(*at(page, *where["moon"]))
    page.mouse.move(*at(page, where["moon"][0] + 0.005, where["moon"][1]))
    tooltip.wait_for(state="visible", timeout=10_000)
    assert tooltip.inner_text() == "moon"
    page.mouse.move(*at(page, 0.02, 0.03))
    tooltip.wait_for(state="hidden", timeout=10_000)
    run_cell(page, 11)  # w.selected = "cube"
    selected_row(page, "cube").wait_for(timeout=10_000)
    page.locator('.sline-widget [data-structure="ball"] .sline-name').click()  # a name in the panel selects too
    selected_row(page, "ball").wait_for(timeout=10_000)
    assert state(page)["selected"] == "ball"


def test_a_label_shows_in_the_view_and_the_quiz_hides_the_names_until_a_click(session):
    page, _ = session
    where = centres(page)
    wait_settled(page, frame_seq(page) - 1)
    plain = shot(page)
    settle(page, lambda: run_cell(page, 12))  # a label on the moon
    labelled = shot(page)
    assert np.abs(labelled - plain).mean() > 0.3, "the label is drawn into the frame"
    quiz = page.locator(".sline-widget .sline-quiz-button")
    settle(page, quiz.click)
    assert state(page)["quiz"] is True and quiz.get_attribute("aria-pressed") == "true"
    wait_settled(page, frame_seq(page) - 1)
    assert np.abs(frame_shot(page) - plain).mean() < 0.05, "no label in the quiz"
    names = page.locator(".sline-widget .sline-row .sline-name").all_inner_texts()
    assert names and set(names) == {"?"}, names
    card = page.locator(".sline-widget .sline-card")
    assert card.is_visible() and "click" in card.inner_text()
    page.mouse.move(*at(page, *where["cube"]))
    page.mouse.move(*at(page, where["cube"][0] + 0.005, where["cube"][1]))
    time.sleep(0.5)
    assert page.locator(".sline-widget .sline-tooltip").is_hidden(), "no hover names in the quiz"
    settle(page, lambda: page.mouse.click(*at(page, *where["moon"])))
    page.wait_for_function(
        "() => document.querySelector('.sline-widget .sline-card').textContent === 'moon'", timeout=10_000
    )
    assert page.locator('.sline-widget [data-structure="moon"] .sline-name').inner_text() == "moon"
    assert page.locator('.sline-widget [data-structure="cube"] .sline-name').inner_text() == "?"
    assert np.abs(frame_shot(page) - labelled).mean() < 0.05, "the revealed structure's label"
    settle(page, quiz.click)
    assert state(page)["quiz"] is False and card.is_hidden()
    assert page.locator('.sline-widget [data-structure="cube"] .sline-name').inner_text() == "cube"


def test_no_errors_in_the_browser_console(session):
    _, errors = session
    assert errors == []
