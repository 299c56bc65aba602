"""The line stages (issue 4): contours, silhouettes and suggestive contours against analytic truth."""

import math

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.geometry import RENDER_SMOOTHING, SurfaceFields, view_fields
from sline_widget.rendering import get_renderer
from sline_widget.stages import line_pixels


def scene_of(mesh, gamma, **camera):
    scene = sw.Scene()
    scene.add(mesh, name="m", gamma=gamma)
    scene.camera.set(**{"target": (0, 0, 0), **camera})
    return scene


def torus(nu=240, nphi=96):
    return trimesh.creation.torus(1.0, 0.4, major_sections=nu, minor_sections=nphi)


def torus_point(u, phi, R=1.0, a=0.4):
    return np.array([(R + a * math.cos(phi)) * math.cos(u), (R + a * math.cos(phi)) * math.sin(u), a * math.sin(phi)])


# l = (2, 0, 1)/√5: azimuth 90° puts the eye on +x, elevation asin(1/√5) lifts it (docs/algorithms.md §8)
OBLIQUE = dict(azimuth=90.0, elevation=math.degrees(math.asin(1 / math.sqrt(5))), distance=6.0, orthographic=True)


@pytest.mark.parametrize("orthographic", [True, False])
def test_sphere_contour_is_a_circle_of_the_predicted_radius(gl, orthographic):
    size, D, r = 400, 5.0, 1.0
    scene = scene_of(
        trimesh.creation.icosphere(5, radius=r), 0.0, azimuth=20, elevation=10, distance=D, orthographic=orthographic
    )
    _, layers = sw.render(scene, size, size, layers=True)
    ys, xs = np.nonzero(layers["silhouette"] > 127)
    dist = np.hypot(xs + 0.5 - size / 2, ys + 0.5 - size / 2)
    half = math.tan(math.radians(15))
    if orthographic:  # contour radius r seen in a view of half-height D·tan(fov/2)
        radius = r / (D * half) * size / 2
    else:  # the contour circle r√(D²−r²)/D at depth D − r²/D subtends the silhouette cone
        rc, zc = r * math.sqrt(D * D - r * r) / D, D - r * r / D
        radius = rc / zc / half * size / 2
    width = line_pixels(size)  # in screen units
    # the quad runs from the contour outward by the width: its pixels lie in [radius, radius + width]
    assert np.median(dist) == pytest.approx(radius + width / 2, abs=0.6)
    assert dist.min() > radius - 1.5 and dist.max() < radius + width + 1.5
    assert dist.std() < 1.0  # a circle, not an ellipse or a blob
    assert layers["contours"].max() == 0 and layers["suggestive"].max() == 0


def ring_width(coverage, centre, reach):
    """The mean width in pixels of a ring of ink around `centre` (x, y) within `reach` pixels: its ink over the
    length of its middle circle, whose radius is the ink-weighted mean radius (exact for an annulus)."""
    h, w = coverage.shape
    ys, xs = np.mgrid[0:h, 0:w]
    r = np.hypot(xs + 0.5 - centre[0], ys + 0.5 - centre[1])
    ink = np.where(r < reach, coverage / 255.0, 0.0)
    return ink.sum() / (2 * math.pi * (ink * r).sum() / ink.sum())


def two_spheres(size, distance, small_width=1.0):
    """The silhouette widths in pixels of a sphere of radius 1 and one of radius 0.05 side by side."""
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(5).apply_translation((-0.6, 0, 0)), name="big", gamma=0.0)
    scene.add(trimesh.creation.icosphere(4, radius=0.05).apply_translation((0.6, 0, 0)), name="small", gamma=0.0)
    scene["small"].line_width = small_width
    scene.camera.set(target=(0, 0, 0), azimuth=0, elevation=0, distance=distance)
    _, layers = sw.render(scene, size, size, layers=True)
    widths = []
    for x, r in ((-0.6, 1.0), (0.6, 0.05)):
        centre, edge = scene.camera.project([(x, 0, 0), (x + r, 0, 0)], size, size)
        widths.append(ring_width(layers["silhouette"].astype(float), centre, 1.6 * abs(edge[0] - centre[0]) + 6))
    return widths


def test_line_width_is_in_screen_units_alike_for_every_structure(gl):
    # issue 17, defect 5: a width of LINE_WIDTH · F gave the small sphere 1/20 of the big one's (0.01 px against
    # 0.47); in screen units both are line_pixels(size) wide, whatever their size, at any zoom, and twice that in
    # a frame twice as large
    big, small = two_spheres(500, 13.3)
    assert small == pytest.approx(big, rel=0.2)
    assert big == pytest.approx(line_pixels(500), rel=0.2)
    zoomed = two_spheres(500, 6.65)  # the camera twice as close: the spheres twice as large on screen
    assert zoomed == pytest.approx([big, small], rel=0.1)
    larger = two_spheres(1000, 13.3)
    assert larger == pytest.approx([2 * big, 2 * small], rel=0.1)
    # the structure's own factor on it
    assert two_spheres(500, 13.3, small_width=2.0)[1] == pytest.approx(2 * small, rel=0.15)


def crofton_length(mask):
    """The length of the boundary of a pixel mask (Cauchy–Crofton over four directions)."""
    m = mask.astype(np.int8)
    crossings = (
        np.abs(np.diff(m, axis=1)).sum() + np.abs(np.diff(m, axis=0)).sum(),
        np.abs(m[1:, 1:] - m[:-1, :-1]).sum() + np.abs(m[1:, :-1] - m[:-1, 1:]).sum(),
    )
    return math.pi / 8 * (crossings[0] + crossings[1] / math.sqrt(2))


def test_a_ligand_has_the_outline_width_of_its_protein_chains(gl):
    # the ligand XK2 (F 10 Å) had 0.97 px against the chains' 2.3–2.6 (F 25 Å) at 512²: now all alike
    scene = sw.examples.protease()
    scene.camera.fit(scene)
    scene.camera.distance /= 2
    size, widths = 384, {}
    for s in scene:
        for t in scene:
            t.visible = t is s
        s.gamma = 0.0
        _, layers = sw.render(scene, size, size, layers=True)
        s.gamma = 5.0
        footprint = sw.render(scene, size, size, transparent=True)[..., 3] > 127
        widths[s.name] = layers["silhouette"].sum() / 255.0 / crofton_length(footprint)  # ink over outline length
    assert widths["1hvr_XK2"] == pytest.approx(widths["1hvr_A"], rel=0.2)
    assert widths["1hvr_B"] == pytest.approx(widths["1hvr_A"], rel=0.2)
    assert widths["1hvr_A"] == pytest.approx(line_pixels(size), rel=0.2)


@pytest.mark.parametrize(
    "mesh",
    [trimesh.creation.icosphere(5), trimesh.creation.capsule(2.0, 0.5, count=(64, 64))],
    ids=["sphere", "capsule"],
)
@pytest.mark.parametrize("view", [(20, 10), (70, 50), (0, 89)])
def test_sphere_and_cylinder_have_no_suggestive_contours(gl, mesh, view):
    scene = scene_of(mesh, 2.0, azimuth=view[0], elevation=view[1], distance=8)
    _, layers = sw.render(scene, 200, 200, layers=True)
    assert layers["suggestive"].max() == 0
    assert layers["silhouette"].max() > 0


def test_torus_suggestive_contours_where_algorithms_8_says(gl):
    scene = scene_of(torus(), 2.0, **OBLIQUE)
    size = 600
    _, layers = sw.render(scene, size, size, layers=True)
    sc = layers["suggestive"] > 0
    assert sc.any()

    def near(p, reach=4):
        x, y = scene.camera.project(p, size, size)[0]
        x, y = int(x), int(y)
        return sc[max(y - reach, 0) : y + reach + 1, max(x - reach, 0) : x + reach + 1].any()

    for u, phi in [(1.30, 2.093863), (1.40, 1.707275)]:
        assert near(torus_point(u, phi)) and near(torus_point(2 * math.pi - u, phi)), (u, phi)
    # κ_r = 0 there too, but D_ŵκ < 0: not a suggestive contour
    assert not near(torus_point(1.841593, 1.683795), reach=2)


def test_gamma_zero_draws_only_the_outline(gl):
    scene = scene_of(torus(), 0.0, **OBLIQUE)
    img, layers = sw.render(scene, 300, 300, layers=True)
    assert layers["contours"].max() == 0 and layers["suggestive"].max() == 0 and layers["shading"].max() == 0
    drawn = (img[..., :3] < 250).any(axis=2)
    assert drawn.any() and not (drawn & (layers["silhouette"] == 0)).any()
    # every outline pixel lies outside the torus's own footprint (or on its antialiased edge)
    footprint = sw.render(scene_of(torus(), 5.0, **OBLIQUE), 300, 300, transparent=True)[..., 3] == 255
    assert (footprint & (layers["silhouette"] > 200)).sum() <= 0.02 * (layers["silhouette"] > 200).sum()


def test_gamma_one_adds_interior_contours_and_no_suggestive(gl):
    _, zero = sw.render(scene_of(torus(), 0.0, **OBLIQUE), 300, 300, layers=True)
    _, one = sw.render(scene_of(torus(), 1.0, **OBLIQUE), 300, 300, layers=True)
    assert zero["contours"].sum() == 0 < one["contours"].sum()
    assert one["suggestive"].sum() == 0
    assert np.array_equal(zero["silhouette"] > 0, one["silhouette"] > 0)


def test_contours_grow_in_width_with_gamma(gl):
    widths = []
    for g in (0.25, 0.5, 1.0):
        _, layers = sw.render(scene_of(torus(), g, **OBLIQUE), 400, 400, layers=True)
        widths.append(layers["contours"].astype(float).sum())
    assert widths[0] < widths[1] < widths[2]


def test_structure_inside_a_silhouette_structure_is_visible(gl):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(4, radius=2.0), name="outer", gamma=0.0)
    scene.add(trimesh.creation.icosphere(3, radius=0.5), name="inner", gamma=5.0, color="red")
    img = sw.render(scene, 200, 200).astype(int)
    r, g, b = img[100, 100, :3]
    assert r > 150 and g < 100 and b < 100, "the shaded inner ball shows through the outline-only outer one"
    scene["outer"].gamma = 5.0
    r, g, b = sw.render(scene, 200, 200)[100, 100, :3].astype(int)
    assert not (r > 150 and g < 100), "a shaded outer ball hides it"


def test_filled_structure_hides_lines_behind_it(gl):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(4, radius=0.5).apply_translation((0, 3, 0)), name="behind", gamma=0.0)
    scene.add(trimesh.creation.box((3, 0.2, 3)), name="wall", gamma=5.0, color="white")
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=10)
    _, layers = sw.render(scene, 200, 200, layers=True)
    assert layers["silhouette"][50:150, 50:150].max() == 0
    scene["wall"].visible = False
    _, layers = sw.render(scene, 200, 200, layers=True)
    assert layers["silhouette"][50:150, 50:150].max() > 0


def test_line_colour_is_per_structure(gl):
    scene = scene_of(trimesh.creation.icosphere(4), 0.0, distance=3)
    scene["m"].line_color = "blue"
    img, layers = sw.render(scene, 600, 600, layers=True)
    ink = layers["silhouette"] == 255
    assert ink.any()
    assert (img[ink][:, 2] > 200).all() and (img[ink][:, 0] < 60).all()


@pytest.mark.parametrize("size", [120, 200])
def test_a_line_thinner_than_a_pixel_stays_unbroken_in_a_single_sampled_frame(gl, size):
    # the streamed frames of the widget: no multisampling, often half size. The outline of a ball is then
    # a fraction of a pixel wide; it must still show all round, faint, not as dashes.
    scene = scene_of(trimesh.creation.icosphere(5), 0.0)
    img = get_renderer().frame(scene, size, size, samples=1).astype(float)
    ys, xs = np.nonzero(255 - img[..., :3].mean(-1) > 2)
    angle = np.degrees(np.arctan2(ys - size / 2 + 0.5, xs - size / 2 + 0.5)) % 360
    assert line_pixels(size) < 0.7, "the line is thinner than a pixel"
    assert np.bincount((angle // 2).astype(int), minlength=180).min() > 0, "ink in every 2° of the outline"


@pytest.mark.parametrize("others", ["alone", "translucent ball", "outlined ball in front"])
@pytest.mark.parametrize("gamma", [3.5, 4.2, 4.5, 4.8])
def test_lines_darken_a_translucent_fill_and_never_show_the_background_through_it(gl, gamma, others):
    # a line lies on a fill or in front of it: where it is faint (its edges, its fade-out above Γ = 4) the
    # pixel mixes line and fill, never line and the background behind the fill. Alone, the torus takes the
    # one-translucent-structure path; with a second translucent structure, or with the lines of another
    # one, depth peeling.
    scene = scene_of(trimesh.creation.torus(1.0, 0.45, 96, 48), gamma, azimuth=20, elevation=35, distance=7)
    ball = trimesh.creation.icosphere(4, radius=0.5)
    if others == "translucent ball":
        scene.add(ball.apply_translation((2.2, 0, 0)), name="ball", gamma=gamma)
    elif others == "outlined ball in front":
        scene.add(ball.apply_translation((0.3, -1.0, 1.2)), name="ball", gamma=0.5)
    img, layers = sw.render(scene, 240, 180, layers=True)
    assert layers["contours"].sum() > 0
    for s in scene:
        s.gamma, s.visible = 5.0, s.gamma >= 3
    phong = sw.render(scene, 240, 180)[..., :3].astype(float)
    alpha = layers["shading"].astype(float)[..., None] / 255  # the fills' own opacity O_pm per pixel
    fill_over_background = alpha * phong + (1 - alpha) * 255
    # a hole shows up to ~200 levels of background; a pixel on a fold mixes samples of two depths (≲ 10)
    assert (img[..., :3] - fill_over_background).max() <= 12


def test_faint_lines_leave_the_depth_peeling_of_the_fills_alone(gl):
    # two half-transparent structures are depth-peeled; at Γ 4.99 their lines have all but faded, and the
    # frame must be the Γ = 5 one. A line that wrote depth into a peel layer would make the next pass peel
    # its own fill again behind it: twice the fill along every line.
    def scene_at(gamma):
        scene = scene_of(trimesh.creation.torus(1.0, 0.45, 96, 48), gamma, azimuth=20, elevation=35, distance=7)
        scene["m"].opacity = 0.5
        scene.add(
            trimesh.creation.icosphere(4, radius=0.5).apply_translation((2.2, 0, 0)),
            name="ball",
            gamma=gamma,
            opacity=0.5,
        )
        return scene

    faint, plain = (sw.render(scene_at(g), 240, 180).astype(int) for g in (4.99, 5.0))
    assert np.abs(faint - plain).max() <= 4


def test_gamma_five_is_plain_phong_and_nearby_gamma_is_close(gl):
    scene = scene_of(trimesh.creation.icosphere(4), 5.0, distance=5)
    five, layers = sw.render(scene, 160, 160, layers=True)
    assert all(layers[k].max() == 0 for k in ("silhouette", "contours", "suggestive"))
    scene["m"].gamma = 4.98
    near = sw.render(scene, 160, 160)
    assert np.abs(near.astype(int) - five.astype(int)).mean() < 2.0


@pytest.mark.parametrize("orthographic", [True, False])
def test_glsl_view_fields_match_the_numpy_reference(gl, orthographic):
    mesh = sw.Mesh.from_arrays(torus(120, 48).vertices, torus(120, 48).faces)
    camera = sw.Camera(azimuth=35, elevation=25, distance=4.0, orthographic=orthographic)
    gpu = get_renderer().view_fields(mesh, camera)
    fields = SurfaceFields.compute(mesh.vertices, mesh.faces, smoothing=RENDER_SMOOTHING)
    ref = (
        view_fields(fields, mesh.vertices, view_direction=camera.direction)
        if orthographic
        else view_fields(fields, mesh.vertices, camera_position=camera.eye)
    )
    for name, scale in (("ndotl", 1.0), ("kr_s", 2.5), ("dwkr", 8.0)):
        assert np.abs(gpu[name] - getattr(ref, name)).max() < 1e-5 * scale, name
    assert np.abs(gpu["k"] - ref.k).max() < 1e-5 * 2.5


def test_line_face_preselection_keeps_every_crossing_and_little_else():
    from sline_widget.geometry import line_faces

    mesh = sw.Mesh.from_arrays(*(lambda t: (t.vertices, t.faces))(trimesh.creation.torus(1.0, 0.4, 96, 48)))
    fields = mesh.render_fields(show_progress=False)
    eye = np.array([3.0, -2.0, 1.5])
    l = eye - mesh.vertices
    l /= np.linalg.norm(l, axis=1)[:, None]
    ndotl = np.einsum("ij,ij->i", fields.normals, l)[mesh.faces]
    crossing = (ndotl.min(1) < 0) & (ndotl.max(1) > 0)
    keep = line_faces(fields, mesh.vertices, mesh.faces, eye, eye / np.linalg.norm(eye), False)
    assert crossing.sum() > 100 and (keep >= crossing).all()
    assert keep.sum() <= crossing.sum() + 0.01 * len(keep)  # the margin adds a few faces, not many
    suggestive = line_faces(
        fields, mesh.vertices, mesh.faces, eye, eye / np.linalg.norm(eye), False, (math.cos(math.radians(60)), 1.0)
    )
    assert (suggestive >= keep).all() and suggestive.sum() > keep.sum()  # a torus has suggestive contours


@pytest.mark.parametrize("gamma", [0.0, 1.0, 1.5, 2.0])
def test_the_line_pass_draws_the_same_lines_from_every_face(gl, monkeypatch, gamma):
    # the CPU pre-selection only saves the geometry shader work: with every face handed over, no pixel changes
    from sline_widget.rendering.passes import lines

    scene = scene_of(torus(), gamma, **OBLIQUE)
    selected = sw.render(scene, 200, 150)
    monkeypatch.setattr(lines, "line_faces", lambda fields, v, faces, *a, **k: np.ones(len(faces), bool))
    scene.camera.orbit(10)
    sw.render(scene, 200, 150)  # the faces are selected anew for each view: not the ones kept for the first
    scene.camera.orbit(-10)
    assert np.array_equal(selected, sw.render(scene, 200, 150))


def ellipsoid(subdivisions):
    t = trimesh.creation.icosphere(subdivisions, radius=1.0)
    return t.vertices * (1.0, 0.7, 0.45), t.faces


def open_hemisphere():
    t = trimesh.creation.icosphere(3, radius=1.0)
    return t.vertices, t.faces[t.vertices[t.faces][:, :, 2].min(axis=1) >= -1e-9]


def open_sheet(n=12):
    u, v = (x.ravel() for x in np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij"))
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    faces = np.r_[np.c_[a, a + n, a + 1], np.c_[a + 1, a + n, a + n + 1]]
    return np.c_[u, v, 0.3 * np.sin(2 * u)], faces


def outline_closure(mesh, azimuth, elevation, size=300, name="m") -> float:
    """The share of the footprint's boundary pixels (from the Γ = 5 coverage) within 1.5 px of silhouette ink
    at Γ = 0; `mesh` a mesh or a scene whose structure `name` is drawn alone."""
    from scipy import ndimage

    if isinstance(mesh, sw.Scene):
        scene = mesh
        for s in scene:
            s.visible, s.gamma = s.name == name, 0.0
    else:
        scene = sw.Scene()
        scene.add(mesh, name=name, gamma=0.0)
    scene.camera.set(azimuth=azimuth, elevation=elevation)
    scene.camera.fit(scene)
    _, layers = sw.render(scene, size, size, layers=True)
    scene[name].gamma = 5.0
    footprint = sw.render(scene, size, size, transparent=True)[..., 3] > 127
    boundary = footprint & ~ndimage.binary_erosion(footprint, border_value=0)
    ink = layers["silhouette"] > 64
    return float((ndimage.distance_transform_edt(~ink)[boundary] <= 1.5).mean()) if ink.any() else 0.0


# before the mesh's own outline was drawn, the worst of these views: 3%, 15%, 59%, 40% and 0%
@pytest.mark.parametrize(
    "mesh",
    [ellipsoid(0), ellipsoid(1), ellipsoid(2), open_hemisphere(), open_sheet()],
    ids=["ellipsoid-20", "ellipsoid-80", "ellipsoid-320", "open-hemisphere", "open-sheet"],
)
def test_the_outline_closes_on_coarse_and_open_meshes_from_every_view(gl, mesh):
    views = [(0, 15), (35, 40), (120, -30), (200, -50), (270, 80), (80, 0)]
    closure = {view: outline_closure(mesh, *view) for view in views}
    assert min(closure.values()) >= 0.97, closure


def doubled_share(scene, size) -> float:
    """Interior-contour ink 2–12 px from the outline's ink, over the outline's ink: a second line beside it."""
    from scipy import ndimage

    _, layers = sw.render(scene, size, size, layers=True)
    outline, inner = layers["silhouette"] > 64, layers["contours"] > 64
    d = ndimage.distance_transform_edt(~outline)
    return float((inner & (d > 2) & (d <= 12)).sum() / outline.sum())


@pytest.mark.parametrize("view", [(0, 15), (35, 40), (120, -30)])
def test_the_smoothed_contour_does_not_double_the_mesh_outline(gl, view):
    # a convex ellipsoid has no interior contour: near its outline one is the smoothed normals' contour running
    # inside the mesh's own (with the mesh outline drawn and nothing dropped: 0.25–0.33 of the outline's ink,
    # now 0.03–0.08)
    scene = sw.Scene()
    scene.add(ellipsoid(1), name="m", gamma=1.0)
    scene.camera.set(azimuth=view[0], elevation=view[1])
    scene.camera.fit(scene)
    assert doubled_share(scene, 600) <= 0.12


@needs_data
def test_the_outline_closes_on_the_hubmap_liver_and_kidney():
    # before: the capsule from below 87% (at 400 px), its open impressions 0%, the kidney's papillae 0–2%
    liver = sw.Scene()
    liver.add(DATA / "organs_hubmap" / "VH_M_Liver.glb")
    closure = {
        (name, view): outline_closure(liver, *view, name=name)
        for name, views in (
            ("VH_M_liver_capsule", [(200, -50), (0, 15), (90, 30)]),
            ("VH_M_duodenal_impression_of_liver", [(200, -50)]),
            ("VH_M_gastric_impression_of_liver", [(200, -50)]),
        )
        for view in views
    }
    kidney = sw.Scene()
    kidney.add(DATA / "organs_hubmap" / "VH_M_Kidney_L.glb")
    for name in ("VH_M_renal_papilla_L_d", "VH_M_renal_papilla_L_f"):
        closure[name, (30, 20)] = outline_closure(kidney, 30, 20, name=name)
    assert min(closure.values()) >= 0.97, closure


def test_line_face_preselection_keeps_the_faces_of_the_mesh_outline():
    from sline_widget.geometry import face_neighbours, line_faces

    for vertices, faces in (ellipsoid(1), open_hemisphere()):
        mesh = sw.Mesh.from_arrays(vertices, faces)
        eye = np.array([2.0, -3.0, 1.0])
        neighbours = face_neighbours(mesh.faces)
        p = mesh.vertices[mesh.faces]
        facing = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), eye - p[:, 0]) > 0
        outline = ((neighbours < 0) | (facing[:, None] != facing[np.maximum(neighbours, 0)])).any(axis=1)
        fields = mesh.render_fields(show_progress=False)
        args = (fields, mesh.vertices, mesh.faces, eye, eye / np.linalg.norm(eye), False)
        keep = line_faces(*args, neighbours=neighbours)
        assert outline.any() and (keep >= outline).all() and (keep >= line_faces(*args)).all()
        assert not (line_faces(*args) >= outline).all(), "the smoothed normals alone miss outline faces"


def spl_parcels(gamma):
    import warnings

    scene = sw.Scene()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sw.UnitsWarning)
        for path in sorted((DATA / "brain_atlas_spl_subcortical").glob("*.vtk")):
            scene.add(path, gamma=gamma)
    scene.camera.set(azimuth=30, elevation=15)
    scene.camera.fit(scene)
    return scene


def ink_fragments(coverage, shorter=8.0, longer=30.0):
    """(how many connected fragments of ink are shorter than `shorter` pixels (their box's diagonal), their
    ink, the ink of those longer than `longer`)."""
    from scipy import ndimage

    label, n = ndimage.label(coverage > 8, structure=np.ones((3, 3)))
    boxes = ndimage.find_objects(label)
    extent = np.array([math.hypot(a.stop - a.start, b.stop - b.start) for a, b in boxes])
    ink = np.asarray(ndimage.sum(coverage / 255.0, label, np.arange(1, n + 1)))
    return int((extent < shorter).sum()), float(ink[extent < shorter].sum()), float(ink[extent > longer].sum())


@needs_data
def test_suggestive_dust_fades_by_its_length_on_screen(gl, monkeypatch):
    # issue 17, defect 6: the marching-cubes parcels of the SPL atlas at Γ 1.5 broke their suggestive contours
    # into fragments a few pixels long (58 under 8 px at 512², 78 px of ink). A chain shorter on screen than
    # SUGGESTIVE_FADE[0] line widths is no longer drawn and fades in up to [1]: 14 fragments, 11 of ink;
    # the long ones keep their ink (-4%). With the fitted normals of defect 8: 75 px of ink before, 19 after
    from sline_widget.rendering.passes import lines

    scene = spl_parcels(1.5)
    _, layers = sw.render(scene, 512, 512, layers=True)
    short, short_ink, long_ink = ink_fragments(layers["suggestive"])
    monkeypatch.setattr(lines, "SUGGESTIVE_FADE", (0.0, 0.0))  # every chain whole: the dust as it was
    _, before = sw.render(scene, 512, 512, layers=True)
    short_before, short_ink_before, long_ink_before = ink_fragments(before["suggestive"])
    assert short_before > 40 and short <= short_before / 3
    assert short_ink <= short_ink_before / 3
    assert long_ink == pytest.approx(long_ink_before, rel=0.1)
    assert np.array_equal(layers["silhouette"], before["silhouette"])  # only the suggestive contours change


def test_a_chain_fades_by_its_length_on_screen():
    from sline_widget.geometry.view import Segments, chain_fade

    # three chains of 2, 6 and 12 unit segments along a strip of triangles (each segment ends on the edge where
    # the next starts), a pixel each
    def strip(n, first):
        v = first + np.arange(n + 1)
        return np.stack([np.c_[v[:-1], v[:-1] + 1000], np.c_[v[1:], v[1:] + 1000]], axis=1)

    edges = np.concatenate([strip(2, 0), strip(6, 10), strip(12, 30)])
    n = len(edges)
    seg = Segments(np.arange(n), edges, np.full((n, 2), 0.5), np.zeros((n, 3)), np.zeros((n, 3)))
    fade = chain_fade(seg, 2000, np.ones(n), (4.0, 10.0))
    assert np.all(fade[:2] == 0) and np.all(fade[-12:] == 1)
    assert np.allclose(fade[2:8], fade[2])  # one fade along a chain: smoothstep at (6 − 4)/(10 − 4)
    assert fade[2] == pytest.approx((1 / 3) ** 2 * (3 - 2 / 3))


def test_suggestive_fade_looks_only_where_the_preselection_keeps():
    from sline_widget.geometry import line_faces, suggestive_fade

    mesh = sw.Mesh.from_arrays(*(lambda t: (t.vertices, t.faces))(torus()))
    fields = mesh.render_fields(show_progress=False)
    eye = np.array([3.0, -2.0, 1.5])
    toward = eye / np.linalg.norm(eye)
    test = (math.cos(math.radians(60)), 1.0)
    keep = line_faces(fields, mesh.vertices, mesh.faces, eye, toward, False, test)
    args = (fields, mesh.vertices, mesh.faces, eye, toward, False, *test, 300.0, (5.0, 10.0))
    everywhere = suggestive_fade(*args)
    assert (everywhere > 0).sum() > 50 and not (everywhere[~keep] > 0).any()
    assert np.array_equal(suggestive_fade(*args, keep=keep), everywhere)
    assert (suggestive_fade(*args[:-1], (1e6, 2e6)) == 0).all()  # every chain shorter than that


def test_the_line_selection_of_several_meshes_at_once_is_each_ones_own(gl):
    # passes/lines.py selects the faces of every structure's line pass in one numpy pass over their meshes
    # concatenated (geometry.concatenate): each mesh's faces and fades must be those it gets alone, with its own
    # thresholds (Γ and feature size) and float margins
    from sline_widget.geometry import face_neighbours, line_faces, suggestive_fade
    from sline_widget.geometry.view import concatenate

    small = torus(60, 24)
    shapes = [(small.vertices, small.faces), ellipsoid(3), (small.vertices, small.faces)]
    meshes = [sw.Mesh.from_arrays(v * (1 + i), f) for i, (v, f) in enumerate(shapes)]
    eye, toward = np.array([4.0, -6.0, 3.0]), np.array([4.0, -6.0, 3.0]) / np.linalg.norm([4.0, -6.0, 3.0])
    params = [(math.cos(math.radians(60)), 1.0, 3.0, 12.0), None, (math.cos(math.radians(75)), 0.5, 1.0, 4.0)]
    parts = concatenate([(m.render_fields(), m.vertices, m.faces, face_neighbours(m.faces)) for m in meshes])
    values = np.array([g or (-2.0, 0.0, 0.0, 0.0) for g in params])
    cos_c, t_d, lo, hi = (parts.per_vertex(values[:, k]) for k in range(4))
    view = (eye, toward, False)
    keep = line_faces(
        parts.fields,
        parts.vertices,
        parts.faces,
        *view,
        (cos_c, t_d),
        parts.corners,
        parts.neighbours,
        parts.vertex_starts[:-1],
    )
    fade = suggestive_fade(parts.fields, parts.vertices, parts.faces, *view, cos_c, t_d, 500.0, (lo, hi), keep)
    for i, (m, g) in enumerate(zip(meshes, params)):
        f0, f1 = parts.face_starts[i], parts.face_starts[i + 1]
        alone = line_faces(
            m.render_fields(),
            m.vertices,
            m.faces,
            *view,
            None if g is None else g[:2],
            neighbours=face_neighbours(m.faces),
        )
        assert np.array_equal(keep[f0:f1], alone), i
        own = (
            np.zeros(len(m.faces))
            if g is None
            else suggestive_fade(m.render_fields(), m.vertices, m.faces, *view, g[0], g[1], 500.0, g[2:], alone)
        )
        assert np.array_equal(fade[f0:f1], own), i
    assert fade[parts.face_starts[0] : parts.face_starts[1]].any(), "the torus has suggestive contours"
