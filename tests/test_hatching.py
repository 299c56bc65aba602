"""Line-search hatching, the Phong fade-in and transparency (issue 5)."""

import functools
import itertools

import numpy as np
import pytest
import trimesh
from scipy import ndimage

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.geometry import RENDER_SMOOTHING, SurfaceFields, view_fields

CORTEX = DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz"


def cortex_scene(gamma, **style):
    scene = sw.Scene()
    scene.add(CORTEX, gamma=gamma, **style)
    scene.camera.set(azimuth=270, elevation=10)
    return scene


@pytest.mark.parametrize("gamma", [2.2, 2.6, 3.0, 3.5, 4.0, 4.6])
def test_a_sphere_gets_no_hatching(gl, gamma):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(5), name="ball", gamma=gamma)
    _, layers = sw.render(scene, 240, 240, layers=True)
    assert layers["hatching"].max() == 0
    if gamma > 3:
        assert layers["shading"].max() > 0


@needs_data
def test_cortex_is_hatched_in_its_radially_concave_regions(gl):
    scene = cortex_scene(3.0)
    size = 400
    _, layers = sw.render(scene, size, size, layers=True)
    ink = layers["hatching"] > 64
    assert ink.mean() > 0.01, "the sulci of a cortex are radially concave: they must be hatched at Γ = 3"
    # hatching appears only where O_h > 0, that is where <k, l> = κ_r sin²θ < 0 (docs/algorithms.md §3)
    mesh = scene["pial_left"].mesh
    fields = SurfaceFields.compute(mesh.vertices, mesh.faces, smoothing=RENDER_SMOOTHING)
    ref = view_fields(fields, mesh.vertices, camera_position=scene.camera.eye)
    front = ref.ndotl > 0.05
    xy = scene.camera.project(mesh.vertices[front], size, size)
    concave = ref.kr_s[front] < 0
    from scipy.spatial import cKDTree

    ys, xs = np.nonzero(ink)
    _, nearest = cKDTree(xy).query(np.c_[xs + 0.5, ys + 0.5])
    # the nearest front-facing vertex of a hatched pixel is radially concave (occlusion blurs a few)
    assert concave[nearest].mean() > 0.8


@needs_data
def test_no_hatching_below_gamma_two_or_at_five(gl):
    for gamma in (0.0, 1.5, 2.0, 5.0):
        _, layers = sw.render(cortex_scene(gamma), 200, 200, layers=True)
        assert layers["hatching"].max() == 0, gamma


@needs_data
def test_hatching_grows_with_gamma_between_two_and_three(gl):
    amounts = [
        sw.render(cortex_scene(g), 240, 240, layers=True)[1]["hatching"].astype(float).sum() for g in (2.2, 2.5, 2.8)
    ]
    assert 0 < amounts[0] < amounts[1] < amounts[2]


@needs_data
def test_stippling_draws_dots_not_strokes(gl):
    def blobs(style):
        scene = cortex_scene(3.0)
        scene["pial_left"].hatching = style
        ink = sw.render(scene, 500, 500, layers=True)[1]["hatching"] > 128
        labels, n = ndimage.label(ink)
        sizes = ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, n + 1))
        return ink.sum(), n, np.percentile(sizes, 90)

    ink_lines, n_lines, big_lines = blobs("lines")
    ink_dots, n_dots, big_dots = blobs("stipple")
    # one search step: only the seeds themselves are inked, as dots, where lines run on along k
    assert n_dots > 20 and n_lines > 20
    assert ink_dots < 0.4 * ink_lines and big_dots < 0.6 * big_lines


def nested(order, opacity=0.5):
    scene = sw.Scene()
    balls = {"outer": (2.0, "red"), "inner": (1.0, "blue")}
    for name in order:
        r, colour = balls[name]
        scene.add(trimesh.creation.icosphere(4, radius=r), name=name, color=colour, opacity=opacity)
    scene.camera.set(target=(0, 0, 0), azimuth=10, elevation=10, distance=9)
    return scene


def test_nested_transparent_spheres_composite_in_depth_order_whatever_the_order_added(gl):
    a = sw.render(nested(["outer", "inner"]), 160, 160).astype(float)
    b = sw.render(nested(["inner", "outer"]), 160, 160).astype(float)
    assert np.abs(a - b).max() <= 1
    # the front of the outer ball over the front of the inner ball over the background
    outer = sw.render(nested(["outer"], 1.0), 160, 160).astype(float)[80, 80, :3]
    inner = sw.render(nested(["inner"], 1.0), 160, 160).astype(float)[80, 80, :3]
    expected = 0.5 * outer + 0.5 * (0.5 * inner + 0.5 * 255)
    assert np.abs(a[80, 80, :3] - expected).max() <= 3


def test_transparent_structures_over_an_opaque_one(gl):
    scene = nested(["outer", "inner"])
    without = sw.render(scene, 160, 160).astype(float)[80, 80, :3]
    scene.add(trimesh.creation.icosphere(3, radius=0.5), name="core", color="lime")
    scene.camera.set(target=(0, 0, 0), distance=9)
    with_core = sw.render(scene, 160, 160).astype(float)[80, 80, :3]
    # a quarter of the lime core comes through the two half-transparent shells in place of the white
    # background: red and blue drop by a quarter of what lime lacks of white, green stays
    assert without[0] - with_core[0] > 30 and without[2] - with_core[2] > 30
    assert abs(without[1] - with_core[1]) < 10


@needs_data
def test_a_darker_halo_gives_darker_fuller_hatching(gl):
    # the halo's stroke value (paper §3.4.1, 0.6 there): 0 inks the whole halo ring, 1 leaves only the cores
    inks = []
    for halo in (0.0, 0.6, 1.0):
        _, layers = sw.render(cortex_scene(3.0, halo=halo), 200, 150, layers=True)
        inks.append(layers["hatching"].astype(float).sum())
    assert inks[0] > inks[1] > inks[2] > 0


def test_a_decimated_copy_hatches_about_as_much_as_its_original(gl):
    """The frames streamed during a drag are drawn from decimated copies (level of detail); their curvature
    is smoothed over as much of the surface as the original's, so the hatching does not thin out until the
    full-detail frame after the drag brings it back. (Smoothed over σ = 1 of its own, longer edges, the
    copy of this chain at 23k faces kept 56% of the ink, at 12k 33%.)"""
    from sline_widget.rendering import get_renderer

    scene = sw.examples.protease()
    for s in scene:
        s.visible = s.name == "1hvr_A"
    scene["1hvr_A"].gamma = 3.0
    renderer = get_renderer()
    _, full = renderer.frame(scene, 256, 256, samples=1, layers=True)
    full_ink = full["hatching"].mean()
    assert full_ink > 3
    for budget in (23_000, 12_000):
        _, reduced = renderer.frame(scene, 256, 256, samples=1, layers=True, max_faces=budget)
        assert len(renderer.detail["1hvr_A"].faces) <= budget
        assert reduced["hatching"].mean() > 0.7 * full_ink, budget


@needs_data
def test_gamma_five_is_exactly_plain_phong(gl):
    scene = cortex_scene(5.0)
    a, layers = sw.render(scene, 200, 200, layers=True)
    assert all(layers[k].max() == 0 for k in ("silhouette", "contours", "suggestive", "hatching"))
    plain = sw.Scene()
    plain.add(CORTEX, gamma=5.0)  # a file's default Γ is illustrative (stages.FILE_GAMMA)
    plain.camera.set(**scene.camera.state())
    assert np.array_equal(a, sw.render(plain, 200, 200))


@needs_data
def test_gamma_sweep_is_seamless(gl):
    """Γ from 0 to 5 in steps of 0.02 on the cortex: within each stage no step changes the image much more
    than the others, the stages join without a jump, Γ = 0 is the outline alone and Γ = 5 plain Phong.

    (The fill stages change many more pixels per step than the line stages, so steps are compared with the
    median of their own stage; over the whole sweep the largest step is ~9x the median of all steps, and
    benchmarks/sweep.py shows why no easing within the stages can bring that to 4 on the liver.)
    """
    scene = cortex_scene(0.0)
    gammas = np.round(np.arange(0, 5.0001, 0.02), 4)
    frames = []
    for g in gammas:
        scene["pial_left"].gamma = float(g)
        frames.append(sw.render(scene, 160, 120).astype(np.int16))
    steps = np.array([np.abs(a - b).mean() for a, b in itertools.pairwise(frames)])
    medians = []
    for k in range(5):
        stage = steps[50 * k : 50 * (k + 1)]
        medians.append(np.median(stage))
        assert stage.max() <= 4 * medians[-1], (k, stage.max(), medians[-1])
    for k in range(1, 5):  # the first step into each stage: no jump at the join, nor against the steps after
        assert steps[50 * k] <= 4 * max(medians[k - 1], medians[k])
        # a mean change below 0.1 grey level a step is invisible and counts as that floor (issue 17)
        assert steps[50 * k] <= 3 * max(np.median(steps[50 * k + 1 : 50 * k + 6]), 0.1), (k, steps[50 * k])
    assert steps[150:200].max() <= 1.5 * medians[3], "the Phong fade-in (Γ 3–4) changes the picture evenly"
    assert steps[200:].max() <= 1.5 * medians[4], "the fade to plain Phong (Γ > 4) is linear"

    scene["pial_left"].gamma = 0.0
    img, layers = sw.render(scene, 160, 120, layers=True)
    a = layers["silhouette"].astype(float)[..., None] / 255
    outline_only = 255 * (1 - a) + np.array(scene["pial_left"].line_color) * 255 * a
    assert np.abs(img[..., :3] - outline_only).max() <= 3
    assert np.array_equal(frames[-1], sw.render(cortex_scene(5.0), 160, 120).astype(np.int16))


def forward_and_deferred(scene):
    """The single-sampled frame of `scene` drawn with forward fills and with the deferred ones, both depth
    peeled (the deferred ones are otherwise sorted in one pass: test_render's sorted-layers test)."""
    from sline_widget.rendering.renderer import get_renderer

    scene.add(
        trimesh.creation.icosphere(3, radius=0.3).apply_translation((0.9, -0.9, 0.6)), name="ball", color="red"
    )  # opaque, in front of part of the rest
    scene.camera.set(azimuth=20, elevation=35)
    renderer = get_renderer()
    try:
        renderer.deferred, renderer.sorted = False, False
        forward = renderer.frame(scene, 200, 150, samples=1).astype(int)
        renderer.deferred = True
        deferred = renderer.frame(scene, 200, 150, samples=1).astype(int)
    finally:
        renderer.deferred, renderer.sorted = True, True
    return forward, deferred


@pytest.mark.parametrize("gamma, opacity", [(2.5, 1.0), (3.5, 0.6), (4.5, 1.0)])
def test_deferred_fill_equals_the_forward_fill(gl, gamma, opacity):
    # single-sampled frames shade a lone hatched structure in its preparation pass; what comes out must be
    # the forward fill's picture, occlusion by an opaque structure in front included
    scene = sw.Scene()
    scene.add(trimesh.creation.torus(1.0, 0.45, 64, 32), name="torus", gamma=gamma, opacity=opacity)
    forward, deferred = forward_and_deferred(scene)
    _, layers = sw.render(scene, 200, 150, layers=True)
    assert layers["hatching"].max() > 0, "the inside of the torus is hatched"
    assert np.abs(forward - deferred).max() <= 1


@pytest.mark.parametrize("gamma", [3.5, 4.5])
def test_deferred_depth_peeling_equals_the_forward_one(gl, gamma):
    # several translucent hatched structures in a single-sampled frame: each layer of depth peeling takes
    # their shaded nearest layers from their preparation passes instead of drawing their meshes again
    scene = sw.Scene()
    scene.add(trimesh.creation.torus(1.0, 0.45, 64, 32), name="torus", gamma=gamma, opacity=0.8)
    scene.add(
        trimesh.creation.icosphere(3, radius=0.5).apply_translation((0.9, 0.0, 0.2)),
        name="inside",
        gamma=gamma,
        color="green",
    )
    forward, deferred = forward_and_deferred(scene)
    assert np.abs(forward - deferred).max() <= 1


@needs_data
def test_seeds_fade_into_the_next_grid_level_while_zooming(gl, monkeypatch):
    # the cell size doubles at every power-of-two step of the camera distance (paper §3.4.5); just before and
    # just after such a step the hatching must look alike, not switch to a pattern twice as coarse at once
    from sline_widget.scene import bounding_sphere
    from sline_widget.stages import HATCH

    scene = cortex_scene(3.0)
    s = scene["pial_left"]
    fit = s.mesh.feature_size / np.sin(np.radians(scene.camera.fov) / 2)
    centre, _ = bounding_sphere(s)

    def hatching_at(x):  # x = log2(distance / fit)
        scene.camera.distance *= 2**x * fit / float(np.linalg.norm(scene.camera.eye - centre))
        _, layers = sw.render(scene, 480, 480, layers=True)
        # magnified about the centre to the size at x = 1 (the same piece of cortex in the middle 120 px),
        # blurred a little so that sub-pixel motion of the strokes counts less than a change of pattern
        m, c = 2**x / 2, 239.5
        same = ndimage.affine_transform(
            layers["hatching"].astype(float), np.diag([1 / m, 1 / m]), offset=(c - c / m, c - c / m), order=1
        )
        return ndimage.gaussian_filter(same[180:300, 180:300], 1.0)

    def jump():  # a 3 % zoom over the power-of-two step, against the same zoom within one level
        before = hatching_at(0.985)
        return np.abs(hatching_at(1.015) - before).mean() / np.abs(hatching_at(0.955) - before).mean()

    assert hatching_at(1.0).mean() > 5
    faded = jump()
    monkeypatch.setitem(HATCH, "level_fade", 0.0)
    switched = jump()
    assert faded < 1.3 and switched > 1.6 and switched > 1.5 * faded, (faded, switched)


# Strokes that read as pen work (issue 17; paper §3.4, Fig. 6b): measured on a block with a narrow groove in its
# top face seen from above, a radially concave fold hatched at Γ 3 with strokes running across it


@functools.cache
def grooved_block(angle: float = 0.0) -> trimesh.Trimesh:
    """A block with a narrow groove along y in its top face (its floor at z = 0.2 faces a camera above), turned
    by `angle` degrees about z."""
    box = trimesh.creation.box(extents=(2 * np.pi, 6, 2))
    v, f = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, max_edge=0.04)
    v = v.copy()
    top = np.isclose(v[:, 2], 1.0)
    v[top, 2] -= 0.8 * np.exp(-((v[top, 0] / 0.4) ** 2))
    mesh = trimesh.Trimesh(v, f)
    return mesh.apply_transform(trimesh.transformations.rotation_matrix(np.radians(angle), (0, 0, 1)))


def groove_hatching(size: int, angle: float = 0.0):
    """The hatching layer (0–1) of the grooved block from above, and the column of the groove's floor."""
    scene = sw.Scene()
    scene.add(grooved_block(angle), name="groove", gamma=3.0)
    scene.camera.set(target=(0, 0, 1), azimuth=0, elevation=89.9, distance=5)
    _, layers = sw.render(scene, size, size, layers=True)
    floor_x = scene.camera.project(np.array([[0.0, 0.0, 0.2]]), size, size)[0, 0]
    return layers["hatching"].astype(float) / 255, floor_x


def normalised_ink(ink: np.ndarray) -> np.ndarray:
    """The ink over its smoothed local maximum, so that the hatch opacity O_h, which changes over the surface,
    does not count as the shape of the strokes."""
    m = ndimage.gaussian_filter(ndimage.maximum_filter(ink, 15), 3)
    return np.where(m > 0.05, ink / np.maximum(m, 1e-6), 0.0)


@pytest.mark.parametrize("size", [400, 800])
def test_strokes_have_a_dark_core_of_the_line_width(gl, size):
    # the core follows the line-width rule in pixels of the output (stages.line_pixels, as the contours do),
    # so an 800-px export has strokes twice as wide in pixels as a 400-px one, not the same picture enlarged
    # with strokes of a share of the seed cells; and the ink lies in the cores, not in grey halos beside them
    from sline_widget.stages import HATCH, line_pixels

    ink, floor_x = groove_hatching(size)
    width = HATCH["width"] * line_pixels(size)
    rows = ink[size // 4 : 3 * size // 4]
    cols = rows.mean(0)
    walls = np.nonzero((cols > 0.5 * cols.max()) & (np.abs(np.arange(size) - floor_x) > 3 * width))[0]
    assert len(walls) > 10
    widths, core, total = [], 0.0, 0.0
    for x in walls:  # the strokes run across the groove, so a column cuts across them
        col = rows[:, x]
        runs, _ = ndimage.label(col >= 0.5 * col.max())
        widths += list(np.bincount(runs)[1:])
        core += col[runs > 0].sum()
        total += col.sum()
    # at 158db0c the strokes were 2.0 and 2.3 line widths at half their darkness, with 0.69 of the ink in them
    assert 0.6 * width <= np.median(widths) <= 1.5 * width, (np.median(widths), width)
    assert core / total > 0.8, core / total


def test_strokes_run_on_across_the_floor_of_a_narrow_fold(gl):
    # Eq. 6's O_h falls to 0 where a fold's floor faces the viewer; the strokes across it must not break there
    # (a white seam: the floor's columns had 0.01–0.02 of the walls' ink at 158db0c)
    ink, floor_x = groove_hatching(400)
    cols = ink[100:300].mean(0)
    c = int(floor_x)
    floor = cols[c - 1 : c + 2].mean()
    walls = np.sort(cols)[-20:].mean()
    assert walls > 0.1 and floor > 0.5 * walls, (floor, walls)


def stroke_tips(ink: np.ndarray) -> float:
    """The median over the strokes of the width of their two end tenths over that of their middle (along each
    stroke's principal axis, at half the local darkness)."""
    labels, _ = ndimage.label(normalised_ink(ink) >= 0.5)
    ratios = []
    for i, box in enumerate(ndimage.find_objects(labels), 1):
        ys, xs = np.nonzero(labels[box] == i)
        if len(ys) < 30:
            continue
        p = np.c_[xs, ys].astype(float)
        p -= p.mean(0)
        _, s, axes = np.linalg.svd(p, full_matrices=False)
        t = p @ axes[0]
        length = t.max() - t.min()
        if length < 25 or s[1] / s[0] > 0.3:  # a stroke, not a blob
            continue
        tenth = np.bincount(np.clip(((t - t.min()) / length * 10).astype(int), 0, 9), minlength=10)
        ratios.append((tenth[0] + tenth[9]) / 2 / tenth[3:7].mean())
    return float(np.median(ratios))


def test_strokes_taper_to_their_tips(gl, monkeypatch):
    # a pen stroke narrows where the pen lifts; HATCH["taper"] = 0 leaves blunt ends to compare with (at 158db0c
    # there was no taper: 0.72 either way)
    from sline_widget.stages import HATCH

    tapered = stroke_tips(groove_hatching(800, 30.0)[0])
    monkeypatch.setitem(HATCH, "taper", 0.0)
    blunt = stroke_tips(groove_hatching(800, 30.0)[0])
    assert tapered < 0.7 and tapered < 0.9 * blunt, (tapered, blunt)


def stair_share(ink: np.ndarray) -> float:
    """The share of the strokes' edge points (where the normalised ink crosses ½, between neighbouring pixels of a
    row, for edges nearer vertical, or of a column) whose sub-pixel position bends by more than half a pixel
    between the rows before and after: an anti-aliased edge moves smoothly, an aliased one in whole pixels."""
    n = normalised_ink(ink)
    found = total = 0
    for img in (n, n.T):
        a, b = img[:, :-1], img[:, 1:]
        for cross in ((a < 0.5) & (b >= 0.5), (a >= 0.5) & (b < 0.5)):
            pos = np.full(a.shape, np.nan)
            ys, xs = np.nonzero(cross)
            pos[ys, xs] = xs + (0.5 - a[ys, xs]) / (b[ys, xs] - a[ys, xs])

            def near(dy, pos=pos, ys=ys, xs=xs):
                best = np.full(len(ys), np.nan)
                yy = np.clip(ys + dy, 0, pos.shape[0] - 1)
                for dx in (0, -1, 1):
                    cand = pos[yy, np.clip(xs + dx, 0, pos.shape[1] - 1)]
                    take = np.isnan(best) & ~np.isnan(cand)
                    best[take] = cand[take]
                return best

            up, here, down = near(-1), pos[ys, xs], near(1)
            ok = ~np.isnan(up) & ~np.isnan(down) & (np.abs(down - up) <= 2)
            found += int((np.abs(up - 2 * here + down)[ok] > 0.5).sum())
            total += int(ok.sum())
    return found / total


def test_stroke_edges_are_smooth_not_stair_stepped(gl):
    # strokes slanted across the pixel grid: their edges come from the walk's sub-pixel distance across the
    # flow, box-filtered, not from the seeds' texel regions (0.60 of the edge points stair-stepped at 158db0c;
    # what is left are mostly the bends of the tips)
    share = stair_share(groove_hatching(800, 30.0)[0])
    assert share < 0.35, share
