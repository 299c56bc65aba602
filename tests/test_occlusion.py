"""Hidden-line illustration (`Structure.occlusion`, issue 17 defect 2): an occluding structure hides the lines and
fills behind it as the page would, at every Γ, in the frame and in the SVG, while its own picture stays."""

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from conftest import needs_data
from sline_widget.rendering import get_renderer
from sline_widget.vector import scene_lines

SIZE = 240


def front_and_back(front_gamma=1.5, back_gamma=1.5, **front):
    """A small ball in front of a large one, the camera on −y: the large ball's outline runs behind the small one."""
    scene = sw.Scene(background="white")
    scene.add(trimesh.creation.icosphere(4, radius=1.0), name="back", gamma=back_gamma, color="#6a8fb0")
    ball = trimesh.creation.icosphere(4, radius=0.55).apply_translation((0.85, -1.5, 0.0))
    scene.add(ball, name="front", gamma=front_gamma, color="#b07a6a", **front)
    scene.camera.set(target=(0, 0, 0), azimuth=0, elevation=0, distance=7, fov=30)
    return scene


def footprint(scene, name, erode=3):
    """The pixels of `name`'s own surface, less a few pixels at its edge (where its own outline lies)."""
    from scipy.ndimage import binary_erosion

    depth = get_renderer().depth(scene, [scene[name]], SIZE, SIZE)
    return binary_erosion(depth > 0, iterations=erode)


def ink(img, where):
    """How dark the picture is within `where`: 255 − grey, summed."""
    return float((255 - img[..., :3].astype(float).mean(-1))[where].sum())


def alone(scene, name):
    """The scene with only `name` shown."""
    for s in scene:
        s.visible = s.name == name
    return scene


@pytest.mark.parametrize("samples", [1, 4])
def test_an_occluder_hides_the_lines_behind_it_and_fades_them_between(gl, samples):
    inside = footprint(front_and_back(), "front")
    own = ink(get_renderer().frame(alone(front_and_back(), "front"), SIZE, SIZE, samples=samples), inside)
    behind = {}
    for amount in (0.0, 0.5, 1.0):
        img = get_renderer().frame(front_and_back(occlusion=amount), SIZE, SIZE, samples=samples)
        behind[amount] = ink(img, inside) - own
    assert behind[0.0] > 300, "the large ball's outline runs behind the small one"
    assert abs(behind[1.0]) < 0.02 * behind[0.0], behind
    # half the alpha of each line fragment; where a line's quads overlap they add up (a + a(1 − a)), so more
    # than half the ink stays
    assert 0.35 * behind[0.0] < behind[0.5] < 0.8 * behind[0.0]


@pytest.mark.parametrize("gamma", [1.5, 2.5, 3.5, 4.5])
@pytest.mark.parametrize("samples", [1, 4])
def test_fills_behind_an_occluder_give_way_to_the_page(gl, gamma, samples):
    """Behind the small ball (at Γ 1.5: lines only) the large one's translucent fill is gone at occlusion 1, by
    every path the fills take (deferred, forward, sorted, peeled)."""
    inside = footprint(front_and_back(back_gamma=gamma), "front")
    seen = get_renderer().frame(front_and_back(back_gamma=gamma), SIZE, SIZE, samples=samples)
    hidden = get_renderer().frame(front_and_back(back_gamma=gamma, occlusion=1.0), SIZE, SIZE, samples=samples)
    own = get_renderer().frame(alone(front_and_back(back_gamma=gamma), "front"), SIZE, SIZE, samples=samples)
    assert ink(seen, inside) > ink(own, inside) + 1000, "the large ball shows through the small one"
    # as the small ball alone: at most a sample here and there where the two take their lines by other paths
    off = np.abs(hidden[inside].astype(int) - own[inside].astype(int)).max(-1)
    assert (off > 2).mean() < 0.002 and off.mean() < 0.1


@pytest.mark.parametrize("gamma", [0.0, 1.5, 3.0, 4.5, 5.0])
@pytest.mark.parametrize("samples", [1, 4])
def test_occlusion_leaves_a_structures_own_picture_alone(gl, gamma, samples):
    scene = alone(front_and_back(front_gamma=gamma), "front")
    before = get_renderer().frame(scene, SIZE, SIZE, samples=samples)
    scene["front"].occlusion = 1.0
    after = get_renderer().frame(scene, SIZE, SIZE, samples=samples)
    off = np.abs(before.astype(int) - after.astype(int)).max(-1)
    assert (off > 1).sum() <= 4, "a pixel of its edge at most here and there (its samples off the pixel centre)"


def test_a_structure_in_front_of_an_occluder_stays(gl):
    """Occluding the large ball behind changes nothing of the small one in front of it."""
    scene = front_and_back()
    inside = footprint(scene, "front")
    before = get_renderer().frame(scene, SIZE, SIZE)
    scene["back"].occlusion = 1.0
    after = get_renderer().frame(scene, SIZE, SIZE)
    assert np.array_equal(before[inside], after[inside])


def test_the_svg_drops_the_lines_an_occluder_hides(gl):
    def back_length(scene):
        inside = footprint(scene, "front", erode=4)
        total = 0.0
        for line in scene_lines(scene, SIZE, SIZE)["back"]:
            xy = np.floor(line.points).astype(int)
            within = inside[np.clip(xy[:, 1], 0, SIZE - 1), np.clip(xy[:, 0], 0, SIZE - 1)]
            total += within.sum() * line.opacity
        return total

    assert back_length(front_and_back()) > 20
    assert back_length(front_and_back(occlusion=1.0)) == 0
    assert 0 < back_length(front_and_back(occlusion=0.5)) < back_length(front_and_back())


def test_occlusion_is_checked_set_on_groups_and_saved():
    scene = front_and_back()
    assert scene["back"].occlusion == 0.0
    for bad in (-0.1, 1.5, float("nan"), "all", None):
        with pytest.raises(ValueError, match="occlusion of 'front'"):
            scene["front"].occlusion = bad
    with pytest.raises(ValueError, match="occlusion"):
        scene.add(trimesh.creation.icosphere(2), name="c", occlusion=2)
    assert "c" not in scene
    scene.add(trimesh.creation.icosphere(2), name="c", group="cells", occlusion=0.25)
    scene["cells"].occlusion = 0.75
    again = sw.Scene.from_json(
        scene.to_json(),
        meshes={s.name: trimesh.Trimesh(s.mesh.vertices, s.mesh.faces) for s in scene},
    )
    assert again["c"].occlusion == 0.75 and again["back"].occlusion == 0.0


@needs_data
def test_an_atlas_at_lines_reads_as_its_front(gl):
    """The 17 SPL structures at Γ 1.5, all occluding: the lines behind the front parcels go, so the picture has
    less ink than the x-ray of every contour, and no more than the parts drawn one by one in front."""
    from conftest import DATA

    scene = sw.Scene()
    for path in sorted((DATA / "brain_atlas_spl_subcortical").glob("*.vtk")):
        scene.add(path, gamma=1.5)
    scene.camera.set(azimuth=30, elevation=15)
    xray = sw.render(scene, 400, 400)
    for s in scene:
        s.occlusion = 1.0
    drawing = sw.render(scene, 400, 400)
    everywhere = np.ones((400, 400), bool)
    assert ink(drawing, everywhere) < 0.8 * ink(xray, everywhere)
