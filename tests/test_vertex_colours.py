"""Per-vertex colours: drawn by the forward and the deferred fill, made from B-factors and hydrophobicity,
saved as the option that makes them, and refused when they do not fit."""

from __future__ import annotations

import io

import numpy as np
import pytest
import trimesh
from PIL import Image

import sline_widget as sw
from sline_widget.errors import LoadError
from sline_widget.rendering import get_renderer

HVR = sw.examples.data_path("1hvr.pdb")
RED, BLUE = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)


def two_colour_scene(gamma: float, **style) -> sw.Scene:
    """A sphere whose vertices left of x = 0 are red and the others blue, seen head-on (x to the right)."""
    scene = sw.Scene()
    (s,) = scene.add(trimesh.creation.icosphere(subdivisions=5, radius=1.0), name="ball", gamma=gamma, **style)
    s.vertex_colors = np.where(s.mesh.vertices[:, :1] < 0, RED, BLUE)
    scene.camera.set(target=(0, 0, 0), azimuth=0, elevation=0, distance=5, fov=30)
    return scene


def red_minus_blue(img: np.ndarray) -> tuple[float, float]:
    """Mean R − B over the drawn pixels of the left and of the right third of the image."""
    rgb = img[..., :3].astype(float)
    drawn = np.abs(rgb - 255).sum(axis=2) > 12
    w = img.shape[1]
    sides = []
    for cols in (slice(0, w // 3), slice(2 * w // 3, w)):
        part, mask = rgb[:, cols], drawn[:, cols]
        assert mask.sum() > 100, "the sphere is drawn on both sides"
        sides.append(float((part[..., 0] - part[..., 2])[mask].mean()))
    return sides[0], sides[1]


def frame(scene, samples=1, deferred=True, **kw):
    renderer = get_renderer()
    try:
        renderer.deferred = deferred
        return renderer.frame(scene, 180, 180, samples=samples, **kw)
    finally:
        renderer.deferred = True


@pytest.mark.parametrize("gamma", [5.0, 3.5])
@pytest.mark.parametrize("samples", [1, 4])
def test_a_two_colour_mesh_is_red_on_one_side_and_blue_on_the_other(gl, gamma, samples):
    left, right = red_minus_blue(frame(two_colour_scene(gamma), samples))
    # at Γ 3.5 the fill is translucent over white (O_pm is low where the sphere faces the eye), so less
    # colour shows than at Γ 5, but on the right side
    least = 60 if gamma == 5 else 15
    assert left > least and right < -least, (left, right)


def test_the_translucent_hatched_fill_is_coloured_in_its_preparation_pass(gl):
    # single-sampled, the translucent hatched sphere is shaded by its preparation pass (the deferred fill):
    # that picture must be the forward fill's
    scene = two_colour_scene(3.5, opacity=0.7)
    deferred = frame(scene, 1, deferred=True).astype(int)
    assert "ball" in get_renderer().last_plan.deferred
    forward = frame(scene, 1, deferred=False).astype(int)
    assert np.abs(forward - deferred).max() <= 1
    left, right = red_minus_blue(deferred)
    assert left > 15 and right < -15


@pytest.mark.parametrize("samples", [1, 4])
def test_depth_peeling_takes_the_colours_from_the_preparation_pass(gl, samples):
    # two translucent hatched structures, one behind the other: their layers are sorted in one pass, each
    # structure's shading taken from its preparation pass (per sample with 4× MSAA), against the forward fills
    # peeled layer by layer; within 2, since the peel rounds each layer and their sum to half floats and the
    # sorted pass composites in floats (the shading kept in half floats in its copy, not 8 bits, still gives 2)
    scene = two_colour_scene(3.5, opacity=0.8)
    scene.add(trimesh.creation.icosphere(3, radius=0.6).apply_translation((0, 1.5, 0)), name="behind", gamma=3.5)
    img = frame(scene, samples)
    plan = get_renderer().last_plan
    assert plan.peeled and "ball" in plan.deferred
    left, right = red_minus_blue(img)
    assert left > 15 and right < -15, (left, right)
    difference = np.abs(frame(scene, samples, deferred=False).astype(int) - img)
    if samples == 1:
        assert difference.max() <= 2
    else:  # an edge sample takes the colour of the pixel next to it (deferred_fill.glsl), as with one colour
        assert difference.mean() < 0.2


@pytest.mark.parametrize("gamma, samples", [(5.0, 1), (3.5, 1), (3.5, 4)])
def test_one_colour_per_vertex_draws_as_the_single_colour(gl, gamma, samples):
    single = two_colour_scene(gamma)
    single["ball"].vertex_colors = None
    single["ball"].color = (0.2, 0.6, 0.4)
    uniform = two_colour_scene(gamma)
    uniform["ball"].vertex_colors = np.tile((0.2, 0.6, 0.4), (len(uniform["ball"].mesh.vertices), 1))
    a, b = frame(single, samples).astype(int), frame(uniform, samples).astype(int)
    assert np.abs(a - b).max() <= 1


def test_a_decimated_copy_takes_the_colours_of_its_nearest_vertices(gl):
    scene = two_colour_scene(5.0)
    renderer = get_renderer()
    img = renderer.frame(scene, 180, 180, samples=1, max_faces=4000)
    assert len(renderer.detail["ball"].faces) <= 4000
    left, right = red_minus_blue(img)
    assert left > 60 and right < -60


def test_setting_vertex_colours_is_a_change_the_widget_sees():
    scene = two_colour_scene(5.0)
    s = scene["ball"]
    seen = []
    scene.observe(lambda _scene, obj, what: seen.append((obj, what)))
    s.vertex_colors = s.vertex_colors.copy()  # the same colours: no change
    assert seen == []
    s.vertex_colors = np.full((len(s.mesh.vertices), 3), 0.5)
    s.vertex_colors = None
    assert seen == [(s, "vertex_colors"), (s, "vertex_colors")]
    assert s.vertex_colors is None and s.color_scale is None


def test_bad_vertex_colours_are_refused_and_change_nothing():
    scene = two_colour_scene(5.0)
    s = scene["ball"]
    before = s.vertex_colors
    n = len(s.mesh.vertices)
    with pytest.raises(ValueError, match=rf"{n - 1} colours given for a mesh of {n} vertices"):
        s.vertex_colors = np.zeros((n - 1, 3))
    with pytest.raises(ValueError, match=r"\(n, 3\).*shape \(\d+, 4\)"):
        s.vertex_colors = np.zeros((n, 4))
    bad = np.zeros((n, 3))
    bad[7, 1] = 2.0
    with pytest.raises(ValueError, match=rf"RGB in 0–1: 1 of the {n} are not \(vertex 7: \[0.0, 2.0, 0.0\]\)"):
        s.vertex_colors = bad
    with pytest.raises(ValueError, match="0–1"):
        s.vertex_colors = np.full((n, 3), np.nan)
    with pytest.raises(ValueError, match="array of numbers"):
        s.vertex_colors = [["red"] * 3] * n
    assert s.vertex_colors is before
    assert not s.vertex_colors.flags.writeable


# -- molecules -------------------------------------------------------------------------------------------


def pdb_atoms(path):
    """(chain, residue number, residue name, B-factor, xyz) of every heavy, non-water atom, from the fixed PDB
    columns (not through gemmi); 1HVR has no alternative conformations."""
    rows = []
    for line in path.read_text().splitlines():
        if line.startswith("ENDMDL"):
            break
        element = line[76:78].strip()
        if line.startswith(("ATOM  ", "HETATM")) and line[17:20] != "HOH" and element not in ("H", "D"):
            xyz = (float(line[30:38]), float(line[38:46]), float(line[46:54]))
            rows.append((line[21], line[22:27].strip(), line[17:20], float(line[60:66]), xyz))
    return rows


def nearest(points, atoms_xyz):
    """Index of the nearest atom of each point, by brute force."""
    out = np.empty(len(points), int)
    for i in range(0, len(points), 2000):
        d = ((points[i : i + 2000, None, :] - atoms_xyz[None]) ** 2).sum(axis=2)
        out[i : i + 2000] = d.argmin(axis=1)
    return out


def blue_white_red(t):
    """The documented ramp: blue at 0, white at 0.5, red at 1, linear in between."""
    t = np.clip(t, 0, 1)[:, None]
    return np.where(t < 0.5, (2 * t, 2 * t, np.ones_like(t)), (np.ones_like(t), 2 - 2 * t, 2 - 2 * t))[..., 0].T


@pytest.fixture(scope="module")
def by_bfactor():
    scene = sw.Scene()
    scene.add(HVR, color_by="bfactor")
    return scene


def test_bfactor_colours_follow_the_atoms_bfactors(by_bfactor):
    atoms = pdb_atoms(HVR)
    b = np.array([a[3] for a in atoms])
    xyz = np.array([a[4] for a in atoms])
    for name in ("1hvr_A", "1hvr_B", "1hvr_XK2"):
        s = by_bfactor[name]
        assert s.color_scale.by == "bfactor"
        # one scale for the whole file, so the chains compare
        assert (s.color_scale.low, s.color_scale.high) == pytest.approx((b.min(), b.max()), abs=1e-3)
        if s.kind == "chain":
            own = np.array([a[0] == name[-1] and a[2] != "XK2" for a in atoms])
        else:
            own = np.array([a[2] == "XK2" for a in atoms])
        near = np.flatnonzero(own)[nearest(s.mesh.vertices, xyz[own])]
        expected = blue_white_red((b[near] - b.min()) / (b.max() - b.min()))
        assert np.abs(s.vertex_colors - expected).max() < 1e-4, name
    # the hot end: the vertex nearest the atom of highest B (an exposed arginine of chain B) is red (the
    # lowest-B atom lies buried in the core, so no vertex takes its value)
    hot = int(b.argmax())
    s = by_bfactor[f"1hvr_{atoms[hot][0]}"]
    v = np.linalg.norm(s.mesh.vertices - xyz[hot], axis=1).argmin()
    assert s.vertex_colors[v] == pytest.approx(RED, abs=0.02)
    assert s.vertex_colors[:, 2].min() == s.vertex_colors[v, 2]


def test_hydrophobicity_differs_between_a_hydrophobic_and_a_charged_patch():
    scene = sw.Scene()
    scene.add(HVR, color_by="hydrophobicity")
    s = scene["1hvr_A"]
    assert (s.color_scale.by, s.color_scale.low, s.color_scale.high) == ("hydrophobicity", -4.5, 4.5)
    atoms = [a for a in pdb_atoms(HVR) if a[0] == "A" and a[2] != "XK2"]
    owner = [(a[1], a[2]) for a in atoms]
    near = nearest(s.mesh.vertices, np.array([a[4] for a in atoms]))
    patches: dict[tuple, list] = {}
    for v, i in enumerate(near):
        patches.setdefault(owner[i], []).append(v)
    largest = {}  # residue name → the largest patch of a residue of that name
    for (_, name), vs in patches.items():
        if len(vs) > len(largest.get(name, [])):
            largest[name] = vs
    hydrophobic = max((largest[n] for n in ("ILE", "LEU", "VAL") if n in largest), key=len)
    charged = max((largest[n] for n in ("ARG", "LYS") if n in largest), key=len)
    assert len(hydrophobic) > 20 and len(charged) > 20
    hot, cold = s.vertex_colors[hydrophobic].mean(axis=0), s.vertex_colors[charged].mean(axis=0)
    assert hot[0] > 0.99 and hot[2] < 0.2, hot  # Kyte–Doolittle +3.8 … +4.5: red
    assert cold[2] > 0.99 and cold[0] < 0.2, cold  # −3.9 … −4.5: blue
    # a ligand has no hydrophobicity index: it keeps its single colour
    assert scene["1hvr_XK2"].vertex_colors is None


def test_colours_round_trip_through_scene_json_as_the_option(by_bfactor):
    text = by_bfactor.to_json()
    again = sw.Scene.from_json(text)
    for s in by_bfactor:
        assert again[s.name].source["options"] == {"color_by": "bfactor"}
        assert np.array_equal(again[s.name].vertex_colors, s.vertex_colors)
        assert again[s.name].color_scale == s.color_scale
    # set back to the single colour, a chain is saved without the option
    again["1hvr_A"].vertex_colors = None
    third = sw.Scene.from_json(again.to_json())
    assert third["1hvr_A"].vertex_colors is None
    assert np.array_equal(third["1hvr_B"].vertex_colors, by_bfactor["1hvr_B"].vertex_colors)


def test_a_pocket_is_coloured_on_the_scale_of_its_protein(by_bfactor):
    scene = sw.Scene()
    pocket = scene.add(HVR, pocket="XK2", distance=5.0, color_by="bfactor")[0]
    assert pocket.color_scale == by_bfactor["1hvr_A"].color_scale
    assert pocket.vertex_colors.shape == (len(pocket.mesh.vertices), 3)


def test_a_bad_colour_by_names_the_value_and_the_choices_and_adds_nothing(tmp_path):
    scene = sw.Scene()
    with pytest.raises(LoadError, match=r"color_by must be one of \('bfactor', 'hydrophobicity'\).*'rainbow'"):
        scene.add(HVR, color_by="rainbow")
    with pytest.raises(LoadError, match="color_by must be one of"):
        scene.add(HVR, pocket="XK2", color_by="charge")
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(2).export(path)
    with pytest.raises(LoadError, match="apply to molecules"):
        scene.add(path, color_by="bfactor")
    assert len(scene) == 0


def test_the_widget_redraws_when_vertex_colours_are_set(gl):
    scene = two_colour_scene(5.0)
    w = sw.SlineWidget(scene, width=120, height=90)
    w.send = lambda content, buffers=None: None
    seq = w.frame_seq
    before = np.asarray(Image.open(io.BytesIO(w.frame)))
    scene["ball"].vertex_colors = None  # back to its single colour
    assert w.frame_seq == seq + 1
    after = np.asarray(Image.open(io.BytesIO(w.frame)))
    assert np.array_equal(after, sw.render(scene, 120, 90)[..., :3])
    assert not np.array_equal(after, before)


def test_the_gpu_keeps_a_few_colourings_of_a_mesh(gl):
    from sline_widget.rendering.resources import COLOR_BUFFERS

    scene = two_colour_scene(5.0)
    s = scene["ball"]
    centre = []
    for level in np.linspace(0.1, 0.9, COLOR_BUFFERS + 2):
        s.vertex_colors = np.full((len(s.mesh.vertices), 3), level)
        centre.append(int(frame(scene)[90, 90, 0]))
    assert centre == sorted(centre) and len(set(centre)) == len(centre), centre
    assert len(get_renderer().gpu.mesh(s.mesh).colors) == COLOR_BUFFERS
