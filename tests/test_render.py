import math

import numpy as np
import pytest
import trimesh
from PIL import Image

import sline_widget as sw
from conftest import DATA, assert_not_blank, needs_data
from sline_widget.rendering import Renderer


def ball_scene(**style):
    scene = sw.Scene(background="white")
    scene.add(trimesh.creation.icosphere(subdivisions=5, radius=1.0), name="ball", **style)
    scene.camera.set(target=(0, 0, 0), azimuth=0, elevation=0, distance=5, fov=30)
    return scene


def disc_radius(img, background=255):
    """Radius in pixels of the drawn disc, from its area."""
    covered = np.abs(img[..., :3].astype(int) - background).sum(axis=2) > 30
    return math.sqrt(covered.sum() / math.pi), covered


def test_frame_shape_type_and_orientation(gl):
    scene = ball_scene(color="red")
    scene.add(trimesh.creation.icosphere(3, radius=0.3).apply_translation((0, 0, 1.2)), name="top", color="blue")
    img = sw.render(scene, 160, 120)
    assert img.shape == (120, 160, 4) and img.dtype == np.uint8
    assert_not_blank(img)
    blue = (img[..., 2] > 150) & (img[..., 0] < 100)
    rows = np.flatnonzero(blue.any(axis=1))
    assert rows.max() < 60, "the structure above the centre must appear in the upper rows (row 0 = top)"
    assert (img[..., 3] == 255).all()


def test_same_scene_same_pixels(gl):
    scene = ball_scene()
    assert np.array_equal(sw.render(scene, 200, 150), sw.render(scene, 200, 150))


@pytest.mark.parametrize("orthographic", [False, True])
def test_sphere_has_the_predicted_size(gl, orthographic):
    scene = ball_scene(color="black")
    scene.camera.orthographic = orthographic
    h = 400
    img = sw.render(scene, h, h)
    half = math.tan(math.radians(15))
    if orthographic:  # the view's half-height at the target is distance · tan(fov/2)
        expected = 1.0 / (5 * half) * h / 2
    else:  # the silhouette cone has half-angle asin(r/d)
        expected = math.tan(math.asin(1 / 5)) / half * h / 2
    r, _ = disc_radius(img)
    assert r == pytest.approx(expected, rel=0.01)


def test_headlight_phong_is_brightest_in_the_middle(gl):
    img = sw.render(ball_scene(color=(0.5, 0.5, 0.5)), 200, 200).astype(float)
    centre = img[100, 100, 0]
    rim = img[100, 100 + 40, 0]
    assert centre > rim > 30  # diffuse falls off as <n,l>; the ambient term keeps the rim visible
    # the specular highlight of a headlight sits in the middle
    assert centre > 0.5 * 255 * (0.22 + 0.78) + 20


def test_background_and_transparent_background(gl):
    scene = ball_scene(color="red")
    scene.background = "black"
    opaque = sw.render(scene, 100, 100)
    assert tuple(opaque[0, 0]) == (0, 0, 0, 255)
    clear = sw.render(scene, 100, 100, transparent=True)
    assert clear[0, 0, 3] == 0 and clear[50, 50, 3] == 255
    # straight (not premultiplied) colour, equal to the opaque frame where the surface covers the pixel
    assert np.abs(clear[50, 50, :3].astype(int) - opaque[50, 50, :3]).max() <= 1
    edge = (clear[..., 3] > 0) & (clear[..., 3] < 255)
    assert edge.any(), "antialiasing leaves partial coverage on the rim"


def test_translucent_structure_shows_what_is_behind(gl):
    scene = ball_scene(color="white", opacity=0.5)
    scene.add(trimesh.creation.box((0.5, 0.5, 0.5)).apply_translation((0, 3, 0)), name="behind", color="blue")
    scene.camera.set(target=(0, 0, 0), distance=8)
    img = sw.render(scene, 200, 200).astype(int)
    r, _, b = img[100, 100, :3]
    assert b > r + 40, "the blue box behind the half-transparent ball shows through"
    scene["ball"].opacity = 1.0
    r, _g, b = sw.render(scene, 200, 200)[100, 100, :3].astype(int)
    assert abs(b - r) < 10, "an opaque ball hides it"


def focus_in_front_of_a_red_ball(gamma, opacity=1.0):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(4, radius=1.0), name="focus", gamma=gamma, color="white", opacity=opacity)
    scene.add(trimesh.creation.icosphere(3, radius=0.4).apply_translation((0, 2.5, 0)), name="behind", color="red")
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=8)
    centre = sw.render(scene, 200, 200)[85:115, 85:115, :3].astype(int)
    return int((centre[..., 0] - centre[..., 1]).max())  # how red what is behind shows through


@pytest.mark.parametrize("gamma", [4.0, 4.3, 4.5, 4.9])
def test_an_opaque_focus_from_gamma_four_on_hides_what_is_behind(gl, gamma):
    # Eq. 12 alone left 0.5 + 0.5·O_p at Γ 4.5: the ball behind showed at half its strength (redness 241 at
    # Γ 4, 120 at 4.5, 24 at 4.9)
    assert focus_in_front_of_a_red_ball(gamma) == 0


def test_below_gamma_four_and_below_opacity_one_the_focus_stays_see_through(gl):
    assert focus_in_front_of_a_red_ball(3.0) > 200  # no Phong yet: hatching and lines only
    assert 0 < focus_in_front_of_a_red_ball(3.9) < focus_in_front_of_a_red_ball(3.5) < 200
    assert focus_in_front_of_a_red_ball(4.5, opacity=0.6) > 50


def test_hidden_and_zero_opacity_draw_nothing(gl):
    scene = ball_scene()
    scene["ball"].visible = False
    assert (sw.render(scene, 64, 64)[..., :3] == 255).all()
    scene["ball"].visible = True
    scene["ball"].opacity = 0.0
    assert (sw.render(scene, 64, 64)[..., :3] == 255).all()


def test_open_surface_is_lit_from_inside(gl):
    ball = trimesh.creation.icosphere(4)
    keep = ball.vertices[ball.faces].mean(axis=1)[:, 1] > 0  # open toward −y, the eye
    scene = sw.Scene()
    scene.add((ball.vertices, ball.faces[keep]), name="cup", color="white")
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=5)
    img = sw.render(scene, 100, 100)
    assert img[50, 50, 0] > 200, "the inside of an open surface faces the headlight and must be lit"


def test_tiles_join_without_seams(gl):
    scene = ball_scene(color="teal")
    whole = Renderer(tile=4096).frame(scene, 300, 200)
    tiled = Renderer(tile=64).frame(scene, 300, 200)
    diff = np.abs(whole.astype(int) - tiled.astype(int))
    assert diff.mean() < 0.05 and diff.max() <= 8


def test_export_8192_square_png(gl, tmp_path):
    path = sw.save_png(ball_scene(color="orange"), tmp_path / "big.png", 8192, 8192, transparent=True)
    with Image.open(path) as im:
        assert im.size == (8192, 8192) and im.mode == "RGBA"
        small = np.asarray(im.reduce(64))
    r, _ = disc_radius(small[..., :3] * (small[..., 3:] > 0) + 255 * (small[..., 3:] == 0))
    assert r == pytest.approx(math.tan(math.asin(1 / 5)) / math.tan(math.radians(15)) * 64, rel=0.03)


@pytest.mark.parametrize("w, h", [(0, 10), (10, -1), (10.5, 10), (40000, 10), ("100", 10)])
def test_bad_sizes(gl, w, h):
    with pytest.raises(ValueError, match=r"width|height"):
        sw.render(ball_scene(), w, h)


def test_save_png_checks_the_path(tmp_path):
    with pytest.raises(ValueError, match="png"):
        sw.save_png(ball_scene(), tmp_path / "x.jpg", 10, 10)
    with pytest.raises(ValueError, match="does not exist"):
        sw.save_png(ball_scene(), tmp_path / "no" / "x.png", 10, 10)


def test_gl_info_names_the_renderer():
    info = sw.gl_info()
    assert info["backend"] == "egl" and info["renderer"] and info["glsl"] >= 450
    assert info["max_renderbuffer_size"] >= 4096


def test_missing_egl_says_which_packages(monkeypatch):
    import moderngl

    from sline_widget.rendering import context

    def no_egl(**kwargs):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(context, "_context", None)
    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    with pytest.raises(sw.GLUnavailableError, match="libegl1 libegl-mesa0 libgl1-mesa-dri"):
        context.get_context()


@needs_data
def test_shared_atlas_renders_every_structure(gl):
    import glob

    scene = sw.Scene()
    for f in sorted(glob.glob(str(DATA / "brain_atlas_spl_subcortical" / "*.vtk"))):
        scene.add(f)
    img = sw.render(scene, 320, 240)
    assert_not_blank(img)
    # each structure has its own palette colour; most must be visible from the default view
    colours = {tuple(round(c * 255) for c in s.color) for s in scene}
    seen = {c for c in colours if (np.abs(img[..., :3].astype(int) - c).sum(axis=2) < 90).any()}
    assert len(seen) >= len(colours) // 2


def test_translucent_shell_shows_one_layer_everywhere(gl):
    # a bumpy closed molecular surface: each pixel must be the nearest layer blended once over the background
    from sline_widget.io import load

    (chain,) = [p for p in load(sw.examples.data_path("1hvr.pdb")) if p.name == "1hvr_B"]
    scene = sw.Scene()
    scene.add((chain.mesh.vertices, chain.mesh.faces), name="B", color="lightsteelblue")
    opaque = sw.render(scene, 300, 300).astype(float)
    scene["B"].opacity = 0.3
    translucent = sw.render(scene, 300, 300).astype(float)
    inside = np.ones((300, 300), bool)
    covered = sw.render(scene, 300, 300, transparent=True)[..., 3] == round(0.3 * 255)
    inside &= covered
    expected = 0.3 * opaque + 0.7 * 255
    err = np.abs(translucent - expected)[inside][:, :3]
    assert inside.sum() > 10000 and err.max() <= 2


@pytest.mark.parametrize("samples, gamma", [(1, 3.5), (4, 3.5), (4, 4.5)])
def test_depth_peeling_stops_for_each_structure_without_changing_the_picture(gl, monkeypatch, samples, gamma):
    # a structure with no sample left behind the last layer sits out the rest of the peeling, and draws the
    # layers before that only within the box of the samples it still had: the frame must be the one that
    # peels every structure in every layer
    from sline_widget.rendering import get_renderer
    from sline_widget.rendering.passes import peeling as R

    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3, radius=1.0), name="shell", opacity=0.7)
    scene.add(trimesh.creation.icosphere(2, radius=0.35), name="core", color="red")
    scene.add(trimesh.creation.torus(0.9, 0.25, 48, 24), name="ring", color="green")
    scene.add(trimesh.creation.icosphere(2, radius=0.3).apply_translation((1.6, 0.8, 0)), name="aside")
    for s in scene:
        s.gamma = gamma
    scene.camera.set(azimuth=30, elevation=50)
    monkeypatch.setattr(get_renderer(), "sorted", False)  # these structures are all deferred: sorted, not peeled
    kept = []
    rule = R.still_to_peel
    monkeypatch.setattr(R, "still_to_peel", lambda left, marks: kept.append(rule(left, marks)) or kept[-1])
    stopping = get_renderer().frame(scene, 160, 120, samples=samples)
    monkeypatch.setattr(R, "still_to_peel", lambda left, marks: [(i, t, None) for i, t, _ in left])
    every = get_renderer().frame(scene, 160, 120, samples=samples)
    assert min(len(layer) for layer in kept) < len(scene), "some structure sat out a layer"
    assert any(box[2] * box[3] < 160 * 120 / 4 for layer in kept for _, _, box in layer)
    assert np.array_equal(stopping, every)


@pytest.mark.parametrize("samples", [1, 4])
def test_counting_the_layers_first_changes_no_pixel(gl, monkeypatch, samples):
    # the layer count (layer_count.glsl) lets a structure sit out the layers below its deepest one, and a
    # scene whose translucent structures only touch skip the peeling: the frame must be the one that peels
    # without counting
    from sline_widget.rendering import get_renderer
    from sline_widget.rendering.plan import Plan

    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3, radius=1.0), name="shell", opacity=0.7)
    scene.add(trimesh.creation.icosphere(2, radius=0.35), name="core", color="red")
    scene.add(trimesh.creation.icosphere(2, radius=0.3).apply_translation((1.6, 0.8, 0)), name="aside")
    scene.add(trimesh.creation.box((0.5, 0.5, 0.5)).apply_translation((-1.7, -0.6, 0.3)), name="box", opacity=0.5)
    for s in scene:
        s.gamma = 3.5
    scene.camera.set(azimuth=30, elevation=40)
    renderer = get_renderer()
    monkeypatch.setattr(renderer, "sorted", False)  # these structures are all deferred: sorted, not peeled
    with renderer.pass_times() as counted_passes:
        counted = renderer.frame(scene, 160, 120, samples=samples)
    assert renderer.last_plan.counts_layers and counted_passes["count_layers"] > 0
    monkeypatch.setattr(Plan, "counts_layers", property(lambda self: False))
    assert np.array_equal(counted, renderer.frame(scene, 160, 120, samples=samples))


def disjoint_balls(count: int, seed: int) -> list[tuple[np.ndarray, float]]:
    """`count` balls that overlap on screen but not in space, so they have one order along every ray."""
    rng = np.random.default_rng(seed)
    balls: list[tuple[np.ndarray, float]] = []
    while len(balls) < count:
        c, r = rng.normal(0, 0.2 * count ** (1 / 3) + 0.3, 3), 0.25 + 0.35 * rng.random()
        if all(np.linalg.norm(c - c2) > r + r2 + 0.05 for c2, r2 in balls):
            balls.append((c, r))
    return balls


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("count", [3, 9, 30])
def test_sorted_layers_composite_each_structure_drawn_alone_in_depth_order(gl, count, samples):
    # translucent hatched structures of mixed Γ and opacity, overlapping on screen: the frame's layers sorted
    # per sample in one pass (peeling.sort_layers) against each structure drawn alone, composited on the CPU
    # front to back. Disjoint balls lie along every ray in the order of the eye's power to them, |c − e|² − r².
    # A sample keeps only its nearest line (the line layer), so where two lines cross the frame differs, and
    # multisampled at the rims: there a structure alone is shaded per sample from its mesh (the forward fill),
    # in the frame from the pixel centres (deferred_fill.glsl), so the rims are left out
    from scipy import ndimage

    from sline_widget.rendering import get_renderer

    rng = np.random.default_rng(count)
    balls = disjoint_balls(count, count)
    scene = sw.Scene()
    for i, (c, r) in enumerate(balls):
        ball = trimesh.creation.icosphere(3, radius=r).apply_translation(c)
        scene.add(ball, name=f"s{i}", color=tuple(rng.random(3)))
        scene[f"s{i}"].gamma, scene[f"s{i}"].opacity = 2.1 + 1.8 * rng.random(), 0.4 + 0.6 * rng.random()
    scene.camera.set(azimuth=35, elevation=20)
    scene.camera.fit(scene)
    renderer = get_renderer()
    with renderer.pass_times() as passes:
        frame = renderer.frame(scene, 200, 150, transparent=True, samples=samples).astype(float)
    assert passes["sort_layers"] > 0
    eye = scene.camera.eye
    order = sorted(range(count), key=lambda i: np.sum((balls[i][0] - eye) ** 2) - balls[i][1] ** 2)
    expected = np.zeros_like(frame)
    rims = np.zeros(frame.shape[:2], bool)
    for i in order:
        alone = sw.Scene()
        alone.camera = scene.camera
        s = scene[f"s{i}"]
        alone.add(s.mesh, name=s.name, color=s.color, gamma=s.gamma, opacity=s.opacity)
        layer = renderer.frame(alone, 200, 150, transparent=True, samples=samples).astype(float)
        layer[..., :3] *= layer[..., 3:] / 255  # premultiplied, as the frame composites
        covered = layer[..., 3] > 0
        rims |= ndimage.binary_dilation(covered, iterations=2) & ~ndimage.binary_erosion(covered, iterations=2)
        expected += (1 - expected[..., 3:] / 255) * layer
    frame[..., :3] *= frame[..., 3:] / 255
    off = np.abs(frame - expected).max(-1)
    drawn = (expected[..., 3] > 8) & ~(rims if samples > 1 else False)
    assert drawn.mean() > 0.05
    assert (off[drawn] <= 3).mean() > 0.98, f"{(off[drawn] > 3).mean():.1%} of the pixels differ by more than 3"


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("count", [9, 30])
def test_depth_peeling_draws_what_the_sorted_layers_draw(gl, monkeypatch, samples, count):
    # overlapping (and intersecting) translucent hatched balls of mixed Γ and opacity: one pass per layer
    # against the layers sorted per sample; they differ by the shading's rounding (half floats in the peel, 8
    # bits in the sorted layers'). Before the peel read the layer before back with a slack of two steps of the
    # depth texture, 3% of the pixels of 9 balls were off by up to 111 (a layer peeled twice)
    from sline_widget.rendering import get_renderer
    from sline_widget.rendering.plan import Plan

    rng = np.random.default_rng(count)
    scene = sw.Scene()
    for i in range(count):
        ball = trimesh.creation.icosphere(2, radius=0.3 + 0.4 * rng.random()).apply_translation(rng.normal(0, 0.6, 3))
        scene.add(ball, name=f"s{i}", gamma=2.1 + 1.8 * rng.random(), color=tuple(rng.random(3)))
        scene[f"s{i}"].opacity = 0.4 + 0.6 * rng.random()
    scene.camera.fit(scene)
    renderer = get_renderer()
    with renderer.pass_times() as passes:
        sorted_frame = renderer.frame(scene, 160, 120, samples=samples).astype(int)
    assert passes["sort_layers"] > 0
    monkeypatch.setattr(renderer, "sorted", False)
    # peeled whatever the layer count says: where the balls only touch the forward fill would shade their
    # rims from the mesh, not from the pixel centres as every deferred fill does
    monkeypatch.setattr(Plan, "counts_layers", property(lambda self: False))
    peeled = renderer.frame(scene, 160, 120, samples=samples).astype(int)
    assert renderer.last_plan.peeled and not renderer.last_plan.sorted_layers
    assert (peeled[..., :3] < 250).any(-1).mean() > 0.2
    assert np.abs(sorted_frame - peeled).max() <= 2


def test_a_frame_in_steps_is_the_frame_and_knows_when_another_came_between(gl, monkeypatch):
    from sline_widget.rendering.renderer import Superseded, get_renderer

    scene = sw.Scene()
    scene.add(trimesh.creation.torus(1.0, 0.45, 48, 24), name="torus", gamma=3.5, opacity=0.8)
    scene.add(trimesh.creation.icosphere(3, radius=0.5).apply_translation((0.9, 0.0, 0.2)), name="inside", gamma=3.5)
    renderer = get_renderer()
    monkeypatch.setattr(renderer, "sorted", False)  # depth peeling, which pauses after each layer
    steps = renderer.frame_steps(scene, 160, 120)
    pauses = 0
    while True:
        try:
            next(steps)
            pauses += 1
        except StopIteration as done:
            image = done.value
            break
    assert pauses >= 3, "a pause after each hatched structure and each layer of depth peeling"
    assert np.array_equal(image, renderer.frame(scene, 160, 120))
    steps = renderer.frame_steps(scene, 160, 120)
    next(steps)
    renderer.frame(scene, 80, 60)
    with pytest.raises(Superseded):
        next(steps)


SHARED_FILES = (
    sorted(
        str(p.relative_to(DATA))
        for p in DATA.glob("*/*")
        if p.name.endswith((".glb", ".vtk", ".gii.gz", ".pdb", ".pdb.gz", ".cif.gz")) and not p.name.startswith("sulc")
    )
    if DATA.exists()
    else []
)


@needs_data
@pytest.mark.parametrize("name", SHARED_FILES)
def test_every_shared_file_renders(gl, name):
    scene = sw.Scene()
    added = scene.add(DATA / name)
    img = sw.render(scene, 96, 72)
    assert_not_blank(img)
    assert [s.name for s in added] == scene.names and all(s.name for s in added)


def test_pyvista_off_screen_in_the_same_process(tmp_path):
    # VTK's EGL window leaves its context current and, on close, terminates the display it shares with ours;
    # frames before, between and after PyVista screenshots must stay right (run apart: it changes process state)
    script = tmp_path / "mix.py"
    script.write_text("""
import os
os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
import numpy as np, pyvista as pv, trimesh, sline_widget as sw
scene = sw.Scene()
scene.add(trimesh.creation.icosphere(3), name="ball", color="red")
first = sw.render(scene, 96, 96)
for close in (False, True):
    pl = pv.Plotter(off_screen=True, window_size=(64, 64))
    pl.add_mesh(pv.Sphere())
    shot = pl.screenshot(return_img=True)
    assert shot.std() > 1
    assert np.array_equal(sw.render(scene, 96, 96), first), close
    if close:
        pl.close()
assert np.array_equal(sw.render(scene, 96, 96), first)
print("ok")
""")
    import subprocess
    import sys

    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "ok" in result.stdout, result.stderr[-2000:]


@needs_data
def test_hatched_tiles_join_without_seams(gl):
    scene = sw.Scene()
    scene.add(DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz", gamma=3.0)
    scene.camera.set(azimuth=270, elevation=10)
    whole = Renderer(tile=4096).frame(scene, 800, 600).astype(int)
    tiled = Renderer(tile=200).frame(scene, 800, 600).astype(int)
    diff = np.abs(whole - tiled).max(axis=2)
    # without the overlap, strokes cut at the 200-px tile borders differ in ~600 pixels
    assert diff.mean() < 0.02 and (diff > 40).sum() < 60


def test_level_of_detail_draws_fewer_faces_and_the_same_picture(gl):
    from sline_widget.rendering.renderer import get_renderer

    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(5), name="ball", gamma=3.0)
    scene.add(trimesh.creation.icosphere(2, radius=0.3).apply_translation((1.2, 0, 0)), name="moon")
    renderer = get_renderer()
    full = renderer.frame(scene, 160, 120, samples=1)
    assert renderer.detail == {}
    reduced = renderer.frame(scene, 160, 120, samples=1, max_faces=6000)
    assert set(renderer.detail) == {"ball"}  # the moon has fewer faces than any level: kept whole
    assert 2000 <= len(renderer.detail["ball"].faces) < 6000
    drawn = lambda img: (img[..., :3] < 250).any(axis=-1)
    assert (drawn(full) ^ drawn(reduced)).sum() < 0.02 * drawn(full).sum()
    assert np.abs(full.astype(int) - reduced).mean() < 3
    renderer.frame(scene, 160, 120, samples=1)
    assert renderer.detail == {}


def test_removing_a_structure_frees_its_buffers(gl):
    import gc

    from sline_widget.rendering import get_renderer

    renderer = get_renderer()
    scene = sw.Scene()
    for i in range(3):
        scene.add(trimesh.creation.icosphere(2, radius=0.3).apply_translation((i, 0, 0)), name=f"ball{i}", gamma=1.5)
    renderer.frame(scene, 64, 64)
    digests = [s.mesh.digest for s in scene]
    assert all(d in renderer.gpu._buffers for d in digests)
    scene.remove("ball1")
    gc.collect()
    renderer.frame(scene, 64, 64)
    assert [d in renderer.gpu._buffers for d in digests] == [True, False, True]
    kept = scene["ball0"].mesh  # a mesh still held by the user keeps its buffers after its scene is gone
    del scene
    gc.collect()
    sw.render(ball_scene(), 32, 32)
    assert any(k == kept.digest for k in renderer.gpu._buffers)


def test_own_depth_groups_moved_in_their_pages_draw_as_unmoved(gl, monkeypatch):
    # nested translucent structures need own-depth groups of their own, placed side by side in shared pages
    # (plan.pack): the frame must be the one with every group unmoved on a page of its own, but for samples
    # where float rounding of the moved viewport flips which of two near-coincident layers is nearer
    from sline_widget.rendering import get_renderer
    from sline_widget.rendering import plan as P

    scene = sw.Scene()
    for i, r in enumerate((1.0, 0.75, 0.5, 0.3)):
        scene.add(
            trimesh.creation.icosphere(3, radius=r).apply_translation((0.1 * i, 0, 0)),
            name=f"s{i}",
            gamma=3.5,
            opacity=0.6,
        )
    scene.camera.set(azimuth=30, elevation=20)
    scene.camera.set(distance=3 * scene.camera.distance)  # small on screen, so the groups fit beside each other
    renderer = get_renderer()
    monkeypatch.setattr(P, "OWN_PAGES_BYTES", 0)  # packed however small the frame
    packed = renderer.frame(scene, 200, 160, samples=4)
    places = renderer.last_plan.own_places
    assert renderer.last_plan.own_pages < len(places) and any(p.shift != (0, 0) for p in places)
    monkeypatch.setattr(P, "OWN_PAGES_BYTES", 1 << 40)
    unmoved = renderer.frame(scene, 200, 160, samples=4)
    assert renderer.last_plan.own_pages == len(places) and not renderer.last_plan.own_packed
    differ = np.abs(packed.astype(int) - unmoved.astype(int)).max(axis=2) > 0
    assert differ.mean() < 0.005, f"{differ.sum()} pixels differ"


def test_a_large_one_off_frame_leaves_no_targets_past_the_budget(gl, monkeypatch):
    # an export's targets (gigabytes for an atlas at print size) are released after it; a size drawn in
    # consecutive frames (a view) keeps its own, whatever its size
    from sline_widget.rendering import get_renderer, resources

    renderer = get_renderer()
    scene = sw.Scene()
    for i in range(3):
        scene.add(trimesh.creation.icosphere(2, radius=0.5 + 0.2 * i), name=f"shell{i}", gamma=3.5, opacity=0.5)
    renderer.frame(scene, 96, 64)
    small = renderer.gpu._targets[(96, 64, 4)].nbytes
    monkeypatch.setattr(resources, "TARGET_BYTES", 2 * small)
    renderer.frame(scene, 400, 300)
    assert (400, 300, 4) not in renderer.gpu._targets and (96, 64, 4) in renderer.gpu._targets
    assert renderer.gpu.target_bytes <= 2 * small
    renderer.frame(scene, 400, 300)
    renderer.frame(scene, 400, 300)
    assert (400, 300, 4) in renderer.gpu._targets, "a size drawn frame after frame keeps its target"
    renderer.frame(scene, 96, 64)
    assert (400, 300, 4) not in renderer.gpu._targets


def test_the_layer_count_is_a_shader_per_four_sources(gl, monkeypatch):
    # the number of own-depth groups changes as the view turns; a shader variant per number would be compiled
    # anew (by llvmpipe at its first draw) in the middle of a drag, one for all would not unroll its loops
    from sline_widget.rendering import get_renderer

    renderer = get_renderer()
    monkeypatch.setattr(renderer, "sorted", False)  # hatched: their layers would be sorted, not counted
    for n in (2, 3, 4, 5, 6):
        scene = sw.Scene()
        for i in range(n):
            scene.add(trimesh.creation.icosphere(2, radius=0.4 + 0.3 * i), name=f"shell{i}", gamma=3.5, opacity=0.5)
        renderer.frame(scene, 64, 48, samples=1)
        assert renderer.last_plan.counts_layers and len(renderer.last_plan.sources) == n
        single = {
            dict(k[1])["SOURCES"]
            for k in renderer.gpu._programs
            if k[0] == "layer_count" and "MULTISAMPLE" not in dict(k[1])
        }
        assert -(-n // 4) * 4 in single, "the variant of the next multiple of four"
    # whatever other frames of the process compiled: only multiples of four (the sorted layers read alike)
    readers = ("layer_count", "sorted_layers")
    assert all(dict(k[1])["SOURCES"] % 4 == 0 for k in renderer.gpu._programs if k[0] in readers)


def twin_spheres(gamma, opacity, reordered, first="red", second="blue", shrink=1.0):
    """The same sphere twice in two colours; `reordered`: the second lists its faces in another order with
    their corners rotated (the same surface, rasterised in another order: depths equal up to rounding);
    `shrink` < 1 sets the second strictly inside the first (the picture the tie should give)."""
    t = trimesh.creation.icosphere(4)
    faces = t.faces
    if reordered:
        faces = np.roll(faces[np.random.default_rng(0).permutation(len(faces))], 1, axis=1)
    scene = sw.Scene()
    scene.add(t, name="first", gamma=gamma, color=first, opacity=opacity)
    scene.add((t.vertices * shrink, faces), name="second", gamma=gamma, color=second, opacity=opacity)
    scene.camera.set(azimuth=30, elevation=20)
    scene.camera.fit(scene)
    return scene


@pytest.mark.parametrize("reordered", [False, True], ids=["same", "reordered"])
@pytest.mark.parametrize("opacity", [1.0, 0.6])
@pytest.mark.parametrize("gamma", [4.5, 5.0])
@pytest.mark.parametrize("samples", [1, 4])
def test_coincident_surfaces_resolve_by_the_scene_order(gl, gamma, opacity, reordered, samples):
    # issue 17, defect 4: before, at Γ 5 the second of two coincident spheres won where the first won at Γ 4.5,
    # and faces listed in another order gave a moiré of both (7% of the opaque sphere red, 92-98% of the
    # translucent one). Now the first in the scene's order is in front everywhere, as if the second lay inside it
    renderer = sw.rendering.get_renderer()
    img = renderer.frame(twin_spheres(gamma, opacity, reordered), 200, 200, samples=samples).astype(int)
    inside = np.zeros((200, 200), bool)
    inside[60:140, 60:140] = True
    rgb = img[..., :3][inside]
    assert (rgb[:, 0] > rgb[:, 2] + 20).all(), "the first (red) sphere in front at every pixel"
    ideal = renderer.frame(twin_spheres(gamma, opacity, reordered, shrink=0.995), 200, 200, samples=samples)
    assert np.abs(img[..., :3][inside] - ideal[..., :3][inside].astype(int)).max() <= 12
    # and the order decides: the other way round, blue in front
    other = twin_spheres(gamma, opacity, reordered, first="blue", second="red")
    rgb = renderer.frame(other, 200, 200, samples=samples)[..., :3][inside].astype(int)
    assert (rgb[:, 2] > rgb[:, 0] + 20).all()


def hue_speckle(img):
    """The share of the coloured pixels whose hue differs by more than 20° from the median hue around them (5 × 5):
    a fill that changes from one structure to another from pixel to pixel (z-fighting)."""
    from scipy import ndimage

    rgb = img[..., :3].astype(float)
    a, b = rgb[..., 0] - rgb[..., 1], rgb[..., 1] - rgb[..., 2]
    hue = np.arctan2(b, a)
    median = np.arctan2(ndimage.median_filter(np.sin(hue), 5), ndimage.median_filter(np.cos(hue), 5))
    off = np.degrees(np.abs(np.angle(np.exp(1j * (hue - median))))) > 20
    coloured = (img[..., 3] > 250) & (np.hypot(a, b) > 12)
    return float((off & coloured).sum() / coloured.sum())


@needs_data
def test_the_liver_parts_on_one_another_do_not_z_fight(gl):
    # issue 17, defect 4: the HuBMAP liver at Γ 4.5 under its capsule at opacity 0.4 (512², 4× MSAA): 4.3% and 3.0%
    # of its pixels speckled in these two views before: a layer already peeled (its 24-bit depth, compared with
    # the fill's own) came back behind a translucent structure, and parts lying on one another (the segments on
    # the diaphragmatic surface, the impressions on the segments) took turns in front. Now 0.4% and 0.8%
    for view in ((30, 15), (200, -50)):
        scene = sw.Scene()
        scene.add(DATA / "organs_hubmap" / "VH_M_Liver.glb", gamma=4.5)
        scene["VH_M_liver_capsule"].opacity = 0.4
        scene.camera.set(azimuth=view[0], elevation=view[1])
        scene.camera.fit(scene)
        assert hue_speckle(sw.render(scene, 512, 512)) < 0.015, view


@pytest.mark.parametrize("samples", [1, 4])
def test_a_scene_of_150_small_structures_renders_each_of_them(gl, samples):
    # an atlas's common case (issue 16): 150 structures at every Γ, in a grid that overlaps on screen in places
    from sline_widget.rendering import get_renderer

    scene = sw.Scene(background="white")
    gammas = (0.5, 1.5, 2.5, 3.5, 4.5, 5.0)
    for i in range(150):
        ball = trimesh.creation.icosphere(1, radius=0.3).apply_translation(
            ((i % 15) * 0.5, (i // 15) * 0.3, (i // 15) * 0.5)
        )
        scene.add(ball, name=f"s{i}", gamma=gammas[i % len(gammas)], opacity=0.8)
    scene.camera.set(azimuth=0, elevation=0)
    scene.camera.fit(scene)
    img = get_renderer().frame(scene, 400, 300, samples=samples)
    assert len(get_renderer().last_plan.entries) == 150
    drawn = np.abs(img[..., :3].astype(int) - 255).max(-1) > 40
    for s in scene:  # something of each within its box on screen: its outline, its fill
        xy = scene.camera.project(s.mesh.vertices, 400, 300)
        (x0, y0), (x1, y1) = np.floor(xy.min(0)).astype(int), np.ceil(xy.max(0)).astype(int)
        assert drawn[y0 : y1 + 1, x0 : x1 + 1].mean() > 0.1, s.name
