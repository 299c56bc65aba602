"""Views that live on without a kernel: the ring of views `keep_offline` keeps in the widget's state and
`save_html` writes into a page (its views, sizes and argument errors), turned by drags in Chromium — a save_html
page and nbconvert's HTML of a notebook, opened from disk with the network shut off, and the widget in a real
JupyterLab after its kernel is shut down."""

import base64
import io
import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
import traitlets
import trimesh
from PIL import Image
from test_browser import ARGS, CHROMIUM, drag, open_notebook, run_cell, settle, start_lab, stop_lab

import sline_widget as sw
from conftest import DATA, assert_not_blank, needs_data
from sline_widget import offline, progress
from sline_widget.widget import SlineWidget

ORBIT_DEG_PER_PX = 0.4  # js/offline.js: a drag turns as far as in the live view
needs_chromium = pytest.mark.skipif(
    not Path(CHROMIUM).exists(), reason="Debian's chromium is not installed (apt-get install chromium)"
)
# a shown view against the frame it should be: the same decoded WebP, drawn 1:1
SAME_VIEW = 2.0
# the screenshot of a shown view against its picture: resampled when the box sits at a fractional position
ON_SCREEN = 4.0
# against a neighbouring view of the ring: the scene has turned by 20° at least (measured 7.6 and up)
OTHER_VIEW = 5.0


def make_scene():
    """A red ball beside a blue bar: no two views of a turn look alike."""
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(2), name="ball", color="red")
    scene.add(trimesh.creation.box((0.5, 0.5, 2.0)).apply_translation((1.2, 0, 0)), name="bar", color="#4682b4")
    scene.camera.set(azimuth=30, elevation=10)
    scene.camera.fit(scene)
    return scene


def decode(frame: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(frame)) as im:
        assert im.format == "WEBP"
        return np.asarray(im.convert("RGB")).astype(int)


def render_at(scene, width, height, azimuth, elevation) -> np.ndarray:
    copy = scene.copy()
    copy.camera.set(azimuth=azimuth, elevation=elevation)
    return sw.render(copy, width, height)[..., :3].astype(int)


def differ(a, b) -> float:
    return float(np.abs(np.asarray(a, int) - np.asarray(b, int)).mean())


def page_ring(html: str) -> dict:
    """The ring a page carries, its frames decoded from base64."""
    (text,) = re.findall(r'<script type="application/json" class="sline-ring">(.*?)</script>', html, re.S)
    ring = json.loads(text)
    ring["frames"] = [base64.b64decode(f) for f in ring["frames"]]
    return ring


# -- the ring ---------------------------------------------------------------------------------------------------
def test_keep_offline_renders_a_ring_of_views_about_the_camera():
    scene = make_scene()
    w = SlineWidget(scene, width=96, height=80)
    camera, seq = scene.camera.state(), w.frame_seq
    assert w.keep_offline(azimuths=8, elevations=3, elevation_step=25, progress=False) is w
    ring = w.offline
    assert ring["format"] == "webp" and (ring["width"], ring["height"]) == (96, 80)  # the view's size
    assert ring["azimuths"] == pytest.approx([(30 + 45 * i) % 360 for i in range(8)])
    assert ring["elevations"] == pytest.approx([-15, 10, 35])
    assert ring["camera"] == camera
    frames = [decode(f) for f in ring["frames"]]
    assert len(frames) == 24 and all(f.shape == (80, 96, 3) for f in frames)
    # row by row of elevation, each a turn of azimuths, drawn by the view's renderer
    for index, (azimuth, elevation) in {0: (30, -15), 10: (120, 10), 23: (345, 35)}.items():
        expected = render_at(scene, 96, 80, azimuth, elevation)
        assert_not_blank(np.dstack([expected, np.full(expected.shape[:2], 255)]).astype(np.uint8))
        assert differ(frames[index], expected) < SAME_VIEW, f"view {index}"
    assert differ(frames[9], frames[10]) > OTHER_VIEW  # 45° apart
    assert scene.camera.state() == camera and w.frame_seq == seq, "the view and its camera are left as they were"
    assert w.offline_bytes == sum(len(f) for f in ring["frames"]) > 0


def test_the_ring_stays_within_the_poles():
    scene = make_scene()
    scene.camera.set(elevation=85)
    w = SlineWidget(scene, width=64, height=48)
    w.keep_offline(azimuths=4, elevations=3, progress=False)
    assert w.offline["elevations"] == pytest.approx([50, 70, 90])  # 20° apart, moved down whole
    w.keep_offline(azimuths=4, elevations=1, width=40, height=30, progress=False)
    assert w.offline["elevations"] == pytest.approx([85]) and w.offline["width"] == 40
    assert decode(w.offline["frames"][0]).shape == (30, 40, 3)


def test_keep_offline_false_or_no_azimuths_drops_the_views():
    w = SlineWidget(make_scene(), width=64, height=48)
    bundle = w._repr_mimebundle_()
    assert "text/html" not in (bundle[0] if isinstance(bundle, tuple) else bundle), "no ring, no HTML fallback"
    for drop in (False, 0):
        w.keep_offline(azimuths=4, elevations=1, progress=False)
        assert w.offline and w.offline_bytes > 0
        assert w.keep_offline(drop) is w
        assert w.offline == {} and w.offline_bytes == 0
    w.keep_offline(True, elevations=1, progress=False)  # True: the default turn
    assert len(w.offline["azimuths"]) == 24


def test_an_output_shown_with_a_ring_carries_it_as_html_with_its_viewer():
    w = SlineWidget(make_scene(), width=64, height=48).keep_offline(azimuths=6, elevations=3, progress=False)
    bundle = w._repr_mimebundle_()
    data = bundle[0] if isinstance(bundle, tuple) else bundle
    assert {"application/vnd.jupyter.widget-view+json", "image/png", "text/html"} <= set(data)
    html = data["text/html"]
    ring = page_ring(html)
    assert ring["frames"] == w.offline["frames"] and ring["azimuths"] == w.offline["azimuths"]
    assert offline.viewer_script() in html and "http" not in html, "self-contained: no network"
    # the first image is the view nearest to the camera, all that a page stripping scripts shows
    first = re.search(r'<img src="data:image/webp;base64,([^"]+)"', html).group(1)
    middle = offline.nearest_view(w.offline, *(w.offline["camera"][k] for k in ("azimuth", "elevation")))
    assert base64.b64decode(first) == w.offline["frames"][middle] and middle == 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"azimuths": -1}, r"azimuths \(views round the turn\) must be a whole number"),
        ({"azimuths": 2.5}, r"azimuths \(views round the turn\) must be a whole number"),
        ({"azimuths": "24"}, r"azimuths \(views round the turn\) must be a whole number"),
        ({"azimuths": 361}, r"azimuths .* in \[1, 360\] \(0 or False drops the views\)"),
        ({"elevations": 0}, r"elevations \(rows of views\) must be a whole number"),
        ({"elevations": 38}, r"elevations \(rows of views\) must be a whole number"),
        ({"elevations": 3.0}, r"elevations \(rows of views\) must be a whole number"),
        ({"elevation_step": 0}, "elevation_step must be above 0"),
        ({"elevation_step": float("nan")}, "elevation_step must be a finite number"),
        ({"elevations": 3, "elevation_step": 100}, "3 elevations 100° apart do not fit"),
        ({"width": 0}, "width must be a whole number of pixels"),
        ({"height": 1.5}, "height must be a whole number of pixels"),
        ({"width": 4096, "height": 4096, "azimuths": 24}, "past the limit of 150 M"),
        ({"width": 8192, "height": 4096, "azimuths": 1, "elevations": 1}, "larger than the view's frames"),
        ({"quality": 0}, r"quality must be a whole number in \[1, 100\] \(WebP's, 75 by default\)"),
        ({"quality": 75.5}, "quality must be a whole number in"),
    ],
)
def test_bad_arguments_are_refused_and_the_views_kept(kwargs, message):
    w = SlineWidget(make_scene(), width=48, height=40).keep_offline(azimuths=2, elevations=1, progress=False)
    before = w.offline
    with pytest.raises(ValueError, match=message):
        w.keep_offline(**{"progress": False, **kwargs})
    assert w.offline is before


def test_the_offline_trait_takes_only_what_keep_offline_makes():
    w = SlineWidget(make_scene(), width=48, height=40).keep_offline(azimuths=2, elevations=2, progress=False)
    ring = w.offline
    for bad in (
        {"frames": []},
        {**ring, "format": "gif"},
        {**ring, "frames": ring["frames"][:3]},
        {**ring, "azimuths": ["north", 180]},
        {**ring, "frames": ["not bytes"] * 4},
    ):
        with pytest.raises(traitlets.TraitError):
            w.offline = bad
        assert w.offline is ring
    w.offline = {}
    assert w.offline == {}


def test_a_ring_over_a_second_shows_a_bar_counting_its_views(monkeypatch):
    import tqdm.auto

    made = []

    class Bar:
        def __init__(self, **kwargs):
            self.kwargs, self.n, self.closed = kwargs, kwargs.get("initial", 0), False
            made.append(self)

        def update(self, n=1):
            self.n += n

        def close(self):
            self.closed = True

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    monkeypatch.setattr(progress, "DELAY_S", 0.0)  # as if every view took over a second
    SlineWidget(make_scene(), width=32, height=32).keep_offline(azimuths=3, elevations=2)
    (bar,) = made
    assert bar.kwargs["total"] == 6 and bar.n == 6 and bar.closed and "offline" in bar.kwargs["desc"]
    made.clear()
    SlineWidget(make_scene(), width=32, height=32).keep_offline(azimuths=3, elevations=2, progress=False)
    assert made == []


# -- save_html --------------------------------------------------------------------------------------------------
def test_save_html_refuses_bad_input_and_writes_nothing(tmp_path):
    scene = make_scene()
    with pytest.raises(ValueError, match=r"ending in \.html"):
        sw.save_html(scene, tmp_path / "page.png")
    with pytest.raises(ValueError, match="does not exist"):
        sw.save_html(scene, tmp_path / "missing" / "page.html")
    with pytest.raises(ValueError, match="Scene or SlineWidget"):
        sw.save_html("scene.json", tmp_path / "page.html")
    with pytest.raises(ValueError, match="azimuths"):
        sw.save_html(scene, tmp_path / "page.html", azimuths=0)
    with pytest.raises(ValueError, match="title must be a string"):
        sw.save_html(scene, tmp_path / "page.html", title=3)
    assert list(tmp_path.iterdir()) == []


def test_save_html_takes_a_widget_and_carries_the_scene(tmp_path):
    w = SlineWidget(make_scene(), width=64, height=48)
    path = sw.save_html(w, tmp_path / "ball.html", width=40, height=30, azimuths=4, elevations=1, progress=False)
    page = path.read_text()
    assert path == tmp_path / "ball.html" and "<title>ball</title>" in page
    ring = page_ring(page)
    assert (ring["width"], ring["height"], len(ring["frames"])) == (40, 30, 4)
    (scene_json,) = re.findall(r'<script type="application/json" class="sline-scene">(.*?)</script>', page, re.S)
    assert [s["name"] for s in json.loads(scene_json)["structures"]] == ["ball", "bar"]
    assert not re.search(r'(src|href)="https?:', page), "nothing from the network"


@pytest.mark.parametrize("which", ["protease", pytest.param("liver", marks=needs_data)])
def test_72_views_of_512_squared_take_under_2_mb(which, tmp_path):
    """The saved size, stated: 24 × 3 views of 512² (the defaults of save_html) on the embedded protease and the
    HuBMAP liver. Measured: protease 1.0 MB of frames (1.4 MB page), liver 1.56 MB (2.1 MB page)."""
    if which == "protease":
        scene = sw.examples.protease()
    else:
        scene = sw.Scene()
        scene.add(DATA / "organs_hubmap" / "VH_M_Liver.glb")
    path = sw.save_html(scene, tmp_path / f"{which}.html", progress=False)
    ring = page_ring(path.read_text())
    frames = sum(len(f) for f in ring["frames"])
    print(f"{which}: 72 views of 512², {frames / 1e6:.2f} MB of WebP, page {path.stat().st_size / 1e6:.2f} MB")
    assert len(ring["frames"]) == 72 and (ring["width"], ring["height"]) == (512, 512)
    assert frames < 2e6
    # base64, the first view again as the page's <img>, the viewer and the scene's JSON, nothing else
    assert path.stat().st_size < (frames + max(len(f) for f in ring["frames"])) * 4 / 3 + 10_000
    for index in (0, 36, 71):
        assert decode(ring["frames"][index]).std() > 5, "a drawn view, not a blank one"


# -- in Chromium --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def open_offline(browser, path: Path):
    """`path` opened from disk with every request off the disk refused: what a page shows with no network."""
    page = browser.new_page(viewport={"width": 900, "height": 700})
    errors, fetched = [], []
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        if r.request.url.startswith("file:"):
            r.continue_()
        else:
            fetched.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(path.as_uri())
    return page, errors, fetched


def shown(img) -> np.ndarray:
    """The picture an <img> holds now, read back at its own size."""
    width, height, rgba = img.evaluate("""(img) => {
        const c = document.createElement('canvas');
        c.width = img.naturalWidth; c.height = img.naturalHeight;
        const g = c.getContext('2d');
        g.drawImage(img, 0, 0);
        return [c.width, c.height, Array.from(g.getImageData(0, 0, c.width, c.height).data)];
    }""")
    return np.asarray(rgba, int).reshape(height, width, 4)[..., :3]


def on_screen(locator, hint, shape) -> np.ndarray:
    """What the page shows in `locator`'s box (the hint over it hidden for the moment), at `shape`: a box at a
    fractional position takes a pixel more."""
    hint.evaluate("(el) => { el.style.visibility = 'hidden'; }")
    try:
        png = locator.screenshot()
    finally:
        hint.evaluate("(el) => { el.style.visibility = ''; }")
    im = Image.open(io.BytesIO(png)).convert("RGB")
    if im.size != (shape[1], shape[0]):
        im = im.resize((shape[1], shape[0]), Image.BILINEAR)
    return np.asarray(im).astype(int)


def turns_by_drag(page, ring: dict, root: str = ".sline-offline-page"):
    """Drag the page's ring right, then down, checking each time that the view shown is the ring's view at the
    dragged-to angles."""
    view = page.locator(root).first
    view.wait_for()
    page.wait_for_function(f"() => document.querySelector('{root}').dataset.slineAttached === '1'", timeout=10_000)
    img, hint = view.locator("img"), view.locator(".sline-offline-hint")
    camera = ring["camera"]
    azimuth, elevation = camera["azimuth"], camera["elevation"]
    index = offline.nearest_view(ring, azimuth, elevation)
    assert view.get_attribute("data-view") == str(index)
    assert hint.inner_text() == "offline view · drag to turn"
    first = shown(img)
    assert differ(first, decode(ring["frames"][index])) < SAME_VIEW
    for dx, dy in ((75, 0), (0, 50), (-150, -100)):
        drag(page, img, dx, dy)
        azimuth -= dx * ORBIT_DEG_PER_PX
        elevation = min(max(elevation + dy * ORBIT_DEG_PER_PX, min(ring["elevations"])), max(ring["elevations"]))
        expected = offline.nearest_view(ring, azimuth, elevation)
        assert expected != index, "each drag moves to another view"
        page.wait_for_function(
            f"(i) => document.querySelector('{root}').dataset.view === String(i)", arg=expected, timeout=10_000
        )
        page.wait_for_function("(el) => el.complete", arg=img.element_handle(), timeout=10_000)
        now = shown(img)
        assert differ(now, decode(ring["frames"][expected])) < SAME_VIEW, f"view {expected} shown"
        assert differ(now, decode(ring["frames"][index])) > OTHER_VIEW
        assert differ(on_screen(img, hint, now.shape), now) < ON_SCREEN, "and it is what the page shows"
        index = expected


@pytest.fixture(scope="module")
def scene():
    return make_scene()


@needs_chromium
def test_a_save_html_page_turns_when_dragged_from_disk_without_network(browser, scene, tmp_path):
    path = sw.save_html(scene, tmp_path / "ball.html", width=200, height=160, azimuths=12, progress=False)
    ring = page_ring(path.read_text())
    # the view a drag 75 px right shows is the scene turned 30° the other way, as the live view turns
    turned = offline.nearest_view(ring, 30 - 75 * ORBIT_DEG_PER_PX, 10)
    assert differ(decode(ring["frames"][turned]), render_at(scene, 200, 160, 0, 10)) < SAME_VIEW
    page, errors, fetched = open_offline(browser, path)
    try:
        turns_by_drag(page, ring)
    finally:
        page.close()
    assert errors == [] and fetched == []


@needs_chromium
def test_nbconvert_html_of_a_notebook_turns_when_dragged_from_disk(browser, scene, tmp_path):
    """A notebook saved as JupyterLab saves it by default (no widget state): nbconvert shows the output's
    text/html, which turns by itself. (With the widget state saved, nbconvert embeds the widget manager from a
    CDN instead, and the widget turns as it does after a kernel shut down: only with network.)"""
    import nbformat
    from nbconvert import HTMLExporter

    w = SlineWidget(scene, width=200, height=160).keep_offline(azimuths=12, progress=False)
    bundle = w._repr_mimebundle_()
    data = bundle[0] if isinstance(bundle, tuple) else bundle
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("w.keep_offline()", execution_count=1)
    cell.outputs = [nbformat.v4.new_output("execute_result", data=data, execution_count=1)]
    nb.cells = [nbformat.v4.new_markdown_cell("# A turning figure"), cell]
    body, _ = HTMLExporter().from_notebook_node(nb)
    path = tmp_path / "figure.html"
    path.write_text(body)
    page, errors, _ = open_offline(browser, path)  # nbconvert's page asks for its fonts and scripts: refused
    try:
        turns_by_drag(page, w.offline)
    finally:
        page.close()
    assert errors == []


# -- the widget, its kernel shut down --------------------------------------------------------------------------
LAB_CELLS = [
    """import json, sline_widget as sw, trimesh
scene = sw.Scene()
scene.add(trimesh.creation.icosphere(2), name="ball", color="red")
scene.add(trimesh.creation.box((0.5, 0.5, 2.0)).apply_translation((1.2, 0, 0)), name="bar", color="#4682b4")
scene.camera.set(azimuth=30, elevation=10)
scene.camera.fit(scene)
w = sw.SlineWidget(scene, width=240, height=200)
w""",
    """w.keep_offline(azimuths=12, elevations=3, progress=False)
for i, f in enumerate(w.offline["frames"]):
    open(f"ring_{i}.webp", "wb").write(f)
print("RING", json.dumps({k: v for k, v in w.offline.items() if k != "frames"}))""",
    """print("CAMERA", json.dumps(w.scene.camera.state()))""",
]


def printed(out: str, tag: str) -> dict:
    return json.loads(out[out.index(tag) + len(tag) :].strip().splitlines()[0])


@pytest.fixture(scope="module")
def lab(tmp_path_factory, scene):
    """JupyterLab serving offline.ipynb (LAB_CELLS) and two notebooks of a widget with its ring as JupyterLab
    saves them, run before: saved.ipynb with the widget state (Settings › Save Widget State Automatically) and
    trusted, as the user's own notebook is; plain.ipynb without either, as one downloaded from elsewhere."""
    import ipywidgets
    import nbformat
    from nbformat.sign import NotebookNotary

    root = tmp_path_factory.mktemp("lab")
    (root / "data").mkdir()
    w = SlineWidget(scene, width=240, height=200).keep_offline(azimuths=12, progress=False)
    bundle = w._repr_mimebundle_()
    for name, state in (
        ("saved.ipynb", ipywidgets.Widget.get_manager_state(widgets=[w, w.layout])),
        ("plain.ipynb", None),
    ):
        nb = nbformat.v4.new_notebook()
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        cell = nbformat.v4.new_code_cell("w.keep_offline()", execution_count=1)
        data = bundle[0] if isinstance(bundle, tuple) else bundle
        cell.outputs = [nbformat.v4.new_output("execute_result", data=data, execution_count=1)]
        nb.cells = [cell]
        if state is not None:
            nb.metadata["widgets"] = {"application/vnd.jupyter.widget-state+json": state}
            NotebookNotary(data_dir=str(root / "data")).sign(nb)
        nbformat.write(nb, root / name)
    (root / "ring.json").write_text(
        json.dumps({**w.offline, "frames": [base64.b64encode(f).decode() for f in w.offline["frames"]]})
    )
    # the lab's own data folder: its notary (which knows saved.ipynb as signed), not the machine's
    with pytest.MonkeyPatch.context() as env:
        env.setenv("JUPYTER_DATA_DIR", str(root / "data"))
        proc, url = start_lab(root, LAB_CELLS, name="offline.ipynb")
    yield url, root
    stop_lab(proc)


@needs_chromium
def test_the_widget_turns_through_its_ring_once_the_kernel_is_shut_down(browser, lab):
    url, root = lab
    errors = []
    page = open_notebook(browser, url, errors)
    try:
        run_cell(page, 0, timeout=180_000)
        view = page.locator(".sline-widget .sline-view")
        page.locator(".sline-widget img.sline-frame").wait_for(timeout=60_000)
        hint = page.locator(".sline-widget .sline-offline-hint")
        # without a ring, and with one and the kernel live, drags go to the kernel and nothing shows the ring
        settle(page, lambda: drag(page, view, 40, 0))
        out = run_cell(page, 1, timeout=120_000, expect="RING")
        ring = printed(out, "RING")
        ring["frames"] = [(root / f"ring_{i}.webp").read_bytes() for i in range(36)]
        before = printed(run_cell(page, 2, expect="CAMERA"), "CAMERA")
        settle(page, lambda: drag(page, view, 50, 0))
        live = printed(run_cell(page, 2, expect="CAMERA"), "CAMERA")
        assert live["azimuth"] == pytest.approx((before["azimuth"] - 50 * ORBIT_DEG_PER_PX) % 360)
        time.sleep(2.5)  # past NO_ANSWER_MS of js/protocol.js: the live kernel has answered every message
        assert hint.is_hidden() and page.locator(".sline-widget img.sline-offline").is_hidden()
        assert view.get_attribute("data-offline-view") is None

        page.locator(".lm-MenuBar-itemLabel", has_text="Kernel").click()
        page.locator(".lm-Menu-item", has_text="Shut Down Kernel").first.click()
        page.locator(".jp-Toolbar-kernelName", has_text="No Kernel").wait_for(timeout=30_000)
        # a wheel (a zoom nobody answers) finds the kernel gone and turns nothing
        view.hover()
        page.mouse.wheel(0, -40)
        hint.wait_for(state="visible", timeout=10_000)
        assert hint.inner_text() == "offline view · drag to turn"

        azimuth, elevation = live["azimuth"], live["elevation"]
        overlay = page.locator(".sline-widget img.sline-offline")
        previous = None
        for dx, dy in ((75, 0), (0, 50)):
            drag(page, view, dx, dy)
            azimuth -= dx * ORBIT_DEG_PER_PX
            elevation = min(max(elevation + dy * ORBIT_DEG_PER_PX, min(ring["elevations"])), max(ring["elevations"]))
            expected = offline.nearest_view(ring, azimuth, elevation)
            page.wait_for_function(
                "(i) => document.querySelector('.sline-widget .sline-view').dataset.offlineView === String(i)",
                arg=expected,
                timeout=10_000,
            )
            page.wait_for_function("(el) => el.complete && !el.hidden", arg=overlay.element_handle(), timeout=10_000)
            now = shown(overlay)
            assert differ(now, decode(ring["frames"][expected])) < SAME_VIEW, f"view {expected} shown"
            assert differ(on_screen(view, hint, now.shape), now) < ON_SCREEN, "over the last live frame"
            if previous is not None:
                assert differ(now, previous) > OTHER_VIEW
            previous = now
        assert errors == []
    finally:
        page.close()


def reset(url: str, name: str) -> str:
    """The lab's URL of notebook `name` alone: JupyterLab would open the notebooks of its last page again too."""
    return url.replace("offline.ipynb", name) + "&reset"


@needs_chromium
def test_a_notebook_saved_with_its_widget_state_turns_when_opened_later(browser, lab):
    """Reopened (a new kernel, which knows nothing of the widget): JupyterLab makes the widget from the saved
    state, its comm-less model answers nothing, and a drag turns through the ring."""
    url, root = lab
    ring = json.loads((root / "ring.json").read_text())
    ring["frames"] = [base64.b64decode(f) for f in ring["frames"]]
    errors = []
    page = open_notebook(browser, reset(url, "saved.ipynb"), errors)
    try:
        view = page.locator(".sline-widget .sline-view")
        view.wait_for(timeout=60_000)
        # JupyterLab ranks the widget above the HTML that the same output carries for pages without it
        assert page.locator(".jp-OutputArea .sline-offline-page").count() == 0
        hint = page.locator(".sline-widget .sline-offline-hint")
        hint.wait_for(state="visible", timeout=10_000)  # the view's first message went unanswered
        drag(page, view, 75, 0)
        expected = offline.nearest_view(ring, ring["camera"]["azimuth"] - 30, ring["camera"]["elevation"])
        page.wait_for_function(
            "(i) => document.querySelector('.sline-widget .sline-view').dataset.offlineView === String(i)",
            arg=expected,
            timeout=10_000,
        )
        overlay = page.locator(".sline-widget img.sline-offline")
        page.wait_for_function("(el) => el.complete && !el.hidden", arg=overlay.element_handle(), timeout=10_000)
        assert differ(shown(overlay), decode(ring["frames"][expected])) < SAME_VIEW
        assert errors == []
    finally:
        page.close()


@needs_chromium
def test_an_untrusted_notebook_shows_the_still_view_of_its_html(browser, lab):
    """A notebook from elsewhere (not trusted, no widget state): JupyterLab shows the output's HTML without its
    scripts, so the view does not turn, but its picture is there as the PNG was before."""
    url, root = lab
    ring = json.loads((root / "ring.json").read_text())
    errors = []
    page = open_notebook(browser, reset(url, "plain.ipynb"), errors)
    try:
        img = page.locator(".jp-OutputArea .sline-offline-page img")
        img.wait_for(timeout=60_000)
        page.wait_for_function("(el) => el.complete && el.naturalWidth > 0", arg=img.element_handle(), timeout=10_000)
        middle = offline.nearest_view(ring, ring["camera"]["azimuth"], ring["camera"]["elevation"])
        assert differ(shown(img), decode(base64.b64decode(ring["frames"][middle]))) < SAME_VIEW
        assert page.locator(".jp-OutputArea .sline-offline-hint").count() == 0, "its script did not run"
        assert page.locator(".sline-widget").count() == 0
    finally:
        page.close()
