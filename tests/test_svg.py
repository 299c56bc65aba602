"""Vector export (issue 20, item 5): the visible lines as SVG polylines, matched against the PNG's line layers."""

import base64
import io
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh
from PIL import Image, ImageDraw
from scipy.ndimage import distance_transform_edt

import sline_widget as sw
from conftest import DATA, needs_data
from sline_widget.geometry import RENDER_SMOOTHING, SurfaceFields
from sline_widget.geometry.view import chains, view_fields, zero_segments
from sline_widget.stages import line_pixels

SVG = "{http://www.w3.org/2000/svg}"
LABEL = "{http://www.inkscape.org/namespaces/inkscape}label"
OBLIQUE = dict(azimuth=90.0, elevation=math.degrees(math.asin(1 / math.sqrt(5))), distance=6.0, orthographic=True)


def scene_of(mesh, gamma, **camera):
    scene = sw.Scene()
    scene.add(mesh, name="m", gamma=gamma)
    scene.camera.set(**{"target": (0, 0, 0), **camera})
    return scene


def torus():
    return trimesh.creation.torus(1.0, 0.4, major_sections=240, minor_sections=96)


def structures(root):
    """{label: <g>} of the structure groups."""
    return {g.get(LABEL): g for g in root.findall(f"{SVG}g") if g.get("id") not in ("fills",)}


def lines_of(group, scale):
    """[(kind, (n, 2) points in pixels, width in pixels, closed)] of a structure group (`scale` pixels a point)."""
    out = []
    for sub in group.findall(f"{SVG}g"):
        for el in sub:
            pts = np.array([[float(v) for v in xy.split(",")] for xy in el.get("points").split()]) * scale
            closed = el.tag == f"{SVG}polygon"
            out.append((sub.get("class"), pts, float(el.get("stroke-width")) * scale, closed))
    return out


def rasterize(root, width, height, kinds=("silhouette", "contours", "suggestive")):
    """The SVG's polylines drawn with Pillow at the frame's size (a line at least a pixel wide)."""
    scale = width / float(root.get("viewBox").split()[2])
    im = Image.new("L", (width, height), 0)
    draw = ImageDraw.Draw(im)
    for group in structures(root).values():
        for kind, pts, w, closed in lines_of(group, scale):
            if kind in kinds:
                xy = [tuple(p) for p in (np.vstack([pts, pts[:1]]) if closed else pts)]
                draw.line(xy, fill=255, width=max(1, round(w)))
    return np.asarray(im) > 0


def near_share(a, b, reach=2.0):
    """The share of a's pixels within `reach` pixels of one of b's."""
    if not a.any():
        return 1.0
    if not b.any():
        return 0.0
    return float((a & (distance_transform_edt(~b) <= reach)).sum() / a.sum())


def export(scene, tmp_path, width, height, **options):
    path = sw.save_svg(scene, tmp_path / "fig.svg", width, height, **options)
    return ET.parse(path).getroot()


def test_the_svg_parses_with_one_named_group_per_structure(gl, tmp_path):
    scene = sw.examples.protease()
    root = export(scene, tmp_path, 400, 300)
    assert root.tag == f"{SVG}svg"
    assert root.get("width") == "300.000pt" and root.get("viewBox") == "0 0 300.000 225.000"  # 96 dpi
    groups = structures(root)
    lined = [s.name for s in scene if sw.stages.stages(s.gamma).contours]
    assert sorted(groups) == sorted(lined) == ["1hvr_A", "1hvr_B"]  # the shaded XK2 (Γ = 5) has no lines
    ids = [g.get("id") for g in groups.values()]
    assert len(set(ids)) == len(ids) and all(i[0].isalpha() for i in ids)
    for name, g in groups.items():
        assert g.get("stroke") == sw.scene.to_hex(scene[name].line_color)
        kinds = {sub.get("class") for sub in g.findall(f"{SVG}g")}
        assert kinds <= {"silhouette", "contours", "suggestive"} and "silhouette" in kinds
        assert all(float(el.get("stroke-width")) > 0 for el in g.iter() if el.tag.endswith(("polyline", "polygon")))
    assert "1hvr_XK2" in root.find(f"{SVG}metadata").text  # the scene, as PNG figures carry it
    assert root.find(f"{SVG}rect").get("fill") == "#ffffff"
    root = export(scene, tmp_path, 400, 300, dpi=300, transparent=True, line_scale=2)
    assert root.find(f"{SVG}rect") is None and root.get("width") == "96.000pt"

    def widths(root):
        return sorted(float(el.get("stroke-width")) for el in root.iter() if el.tag.endswith(("polyline", "polygon")))

    plain = widths(export(scene, tmp_path, 400, 300, dpi=300))
    assert widths(root) == pytest.approx([2 * w for w in plain], abs=0.002)  # written to 0.001 pt


@pytest.mark.parametrize("orthographic", [True, False])
def test_a_sphere_silhouette_is_one_closed_polyline_of_the_predicted_radius(gl, tmp_path, orthographic):
    size, D, r = 400, 5.0, 1.0
    scene = scene_of(
        trimesh.creation.icosphere(5, radius=r), 0.0, azimuth=20, elevation=10, distance=D, orthographic=orthographic
    )
    root = export(scene, tmp_path, size, size, dpi=72)  # a point a pixel
    (line,) = lines_of(structures(root)["m"], 1.0)
    kind, pts, width, closed = line
    assert kind == "silhouette" and closed
    half = math.tan(math.radians(15))
    zc = D if orthographic else D - r * r / D
    rc = r if orthographic else r * math.sqrt(D * D - r * r) / D
    radius, w = rc / zc / half * size / 2, line_pixels(size)  # the width in screen units
    dist = np.hypot(*(pts - size / 2).T)
    # the polyline runs along the middle of the frame's line, which lies outside the contour (Eq. 1)
    assert dist == pytest.approx(radius + w / 2, abs=0.1)
    assert width == pytest.approx(w, rel=0.05)
    angles = np.sort(np.arctan2(*(pts - size / 2).T))
    assert np.diff(np.r_[angles, angles[0] + 2 * math.pi]).max() < math.radians(3)  # all the way round


def test_svg_strokes_are_alike_for_a_large_and_a_small_structure(gl, tmp_path):
    # screen units, as the frame draws them (test_lines.py): the widths follow the page, not the structure
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(5).apply_translation((-0.6, 0, 0)), name="big", gamma=0.0)
    scene.add(trimesh.creation.icosphere(4, radius=0.05).apply_translation((0.6, 0, 0)), name="small", gamma=0.0)
    scene.camera.set(target=(0, 0, 0), azimuth=0, elevation=0, distance=13.3)
    for size in (300, 600):
        groups = structures(export(scene, tmp_path, size, size, dpi=72))
        for name in ("big", "small"):
            widths = [w for _, _, w, _ in lines_of(groups[name], 1.0)]
            assert widths and np.allclose(widths, line_pixels(size), rtol=0.05), (name, size)
    scene["small"].line_width = 2.5
    (line,) = lines_of(structures(export(scene, tmp_path, 300, 300, dpi=72))["small"], 1.0)
    assert line[2] == pytest.approx(2.5 * line_pixels(300), rel=0.05)


def test_lines_behind_an_opaque_structure_are_absent(gl, tmp_path):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(4, radius=0.5).apply_translation((0, 3, 0)), name="behind", gamma=1.0)
    scene.add(trimesh.creation.box((3, 0.2, 3)), name="wall", gamma=5.0, color="white")
    scene.camera.set(azimuth=0, elevation=0, target=(0, 0, 0), distance=10)
    root = export(scene, tmp_path, 200, 200)
    assert lines_of(structures(root)["behind"], 1 / 0.75) == []
    assert "wall" not in structures(root)  # Γ = 5 shows no lines
    scene["wall"].gamma = 2.0  # no fill: it hides nothing behind it
    root = export(scene, tmp_path, 200, 200)
    assert len(lines_of(structures(root)["behind"], 1 / 0.75)) == 1
    scene["wall"].gamma, scene["wall"].visible = 5.0, False
    root = export(scene, tmp_path, 200, 200)
    assert len(lines_of(structures(root)["behind"], 1 / 0.75)) == 1


def test_a_structure_hides_its_own_back_lines(gl, tmp_path):
    # seen from above and a side, the torus's far inner contour runs behind its own near tube
    scene = scene_of(torus(), 1.0, azimuth=0, elevation=35, distance=6)
    root = export(scene, tmp_path, 300, 300, dpi=72)
    svg = rasterize(root, 300, 300)
    _, layers = sw.render(scene, 300, 300, layers=True)
    png = (layers["silhouette"] > 24) | (layers["contours"] > 24)
    assert near_share(svg, png) > 0.97
    fill = sw.render(scene_of(torus(), 5.0, azimuth=0, elevation=35, distance=6), 300, 300, transparent=True)
    # drawn without the own-surface test, the back contours would cross the middle of the front tube
    inner = fill[..., 3] == 255
    from scipy.ndimage import binary_erosion

    assert not (svg & binary_erosion(inner, iterations=6)).any()


@pytest.mark.parametrize("distance", [0.3, 1.0, 2.0])
def test_lines_stay_in_the_frame_with_the_camera_among_the_surfaces(gl, distance):
    # part of the torus lies behind the eye: its segments project nowhere and are not sampled across the frame
    scene = scene_of(torus(), 2.0, azimuth=10, elevation=5, distance=distance)
    lines = sw.vector.scene_lines(scene, 300, 200)["m"]
    for piece in lines:
        assert (piece.points > -2).all() and (piece.points < (302, 202)).all()
    assert sum(len(p.points) for p in lines) > 0


def test_hidden_and_transparent_structures_are_left_out(gl, tmp_path):
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(3, radius=0.5).apply_translation((-1, 0, 0)), name="a", gamma=1.0)
    scene.add(trimesh.creation.icosphere(3, radius=0.5).apply_translation((1, 0, 0)), name="b", gamma=1.0)
    scene.add(trimesh.creation.icosphere(3, radius=0.5), name="c", gamma=1.0, line_color="#ff0000", opacity=0.5)
    scene.camera.fit(scene)
    scene["a"].visible = False
    scene["b"].opacity = 0.0
    groups = structures(export(scene, tmp_path, 200, 200))
    assert sorted(groups) == ["c"]
    assert groups["c"].get("opacity") == "0.5" and groups["c"].get("stroke") == "#ff0000"


def test_any_name_is_kept_as_the_label_and_made_a_unique_id(gl, tmp_path):
    scene = sw.Scene()
    names = ['liver & "spleen" <left>', "liver & 'spleen' <left>", "2nd", "Milz·ß"]
    for i, name in enumerate(names):
        scene.add(trimesh.creation.icosphere(2, radius=0.4).apply_translation((i, 0, 0)), name=name, gamma=1.0)
    scene.camera.fit(scene)
    groups = structures(export(scene, tmp_path, 300, 200))
    assert sorted(groups) == sorted(names)
    ids = [g.get("id") for g in groups.values()]
    assert len(set(ids)) == 4 and all(i.isascii() and (i[0].isalpha() or i[0] == "_") for i in ids)


def match_figures(scene, width, height, tmp_path):
    root = export(scene, tmp_path, width, height)
    _, layers = sw.render(scene, width, height, layers=True)
    kinds = ("silhouette", "contours", "suggestive")
    svg = rasterize(root, width, height)
    # faint lines count (Γ = 1.2 draws its suggestive contours a pixel wide at a fifth of the ink)
    png = np.any([layers[k] > 24 for k in kinds], axis=0)
    per_kind = {k: (near_share(rasterize(root, width, height, (k,)), layers[k] > 24)) for k in kinds}
    return near_share(svg, png), near_share(png, svg), per_kind, svg.sum(), png.sum()


@pytest.mark.parametrize("gamma", [0.0, 1.0, 2.0])
def test_the_svg_lines_rasterized_match_the_png_line_layers_on_a_torus(gl, tmp_path, gamma):
    scene = scene_of(torus(), gamma, **OBLIQUE)
    svg_in_png, png_in_svg, per_kind, n_svg, n_png = match_figures(scene, 400, 400, tmp_path)
    assert n_svg > 0.5 * n_png
    assert svg_in_png > 0.97 and png_in_svg > 0.97, (svg_in_png, png_in_svg)
    assert per_kind["silhouette"] > 0.97


def test_the_svg_lines_rasterized_match_the_png_line_layers_on_the_protease(gl, tmp_path):
    scene = sw.examples.protease(context_gamma=2.0)
    svg_in_png, png_in_svg, per_kind, n_svg, n_png = match_figures(scene, 800, 600, tmp_path)
    assert n_svg > 0.5 * n_png
    assert svg_in_png > 0.95 and png_in_svg > 0.95, (svg_in_png, png_in_svg)
    assert min(per_kind.values()) > 0.85, per_kind


@needs_data
@pytest.mark.parametrize("gamma", [1.0, 2.0])
def test_the_svg_lines_rasterized_match_the_png_line_layers_on_a_kidney(gl, tmp_path, gamma):
    scene = sw.Scene()
    scene.add(DATA / "organs_hubmap" / "VH_M_Kidney_L.glb", gamma=gamma)  # 22 structures, one inside another
    scene.camera.set(azimuth=30, elevation=15)
    scene.camera.fit(scene)
    root = export(scene, tmp_path, 800, 600)
    assert sorted(structures(root)) == sorted(scene.names)
    svg_in_png, png_in_svg, per_kind, n_svg, n_png = match_figures(scene, 800, 600, tmp_path)
    assert n_svg > 0.5 * n_png
    assert svg_in_png > 0.95 and png_in_svg > 0.95, (svg_in_png, png_in_svg)
    assert per_kind["silhouette"] > 0.95, per_kind


def test_the_raster_layer_holds_the_fills_beneath_the_lines(gl, tmp_path):
    scene = sw.examples.protease()
    root = export(scene, tmp_path, 320, 240, raster=True)
    layers = root.findall(f"{SVG}g")
    assert layers[0].get("id") == "fills"  # beneath: drawn first
    href = layers[0].find(f"{SVG}image").get("{http://www.w3.org/1999/xlink}href")
    image = np.asarray(Image.open(io.BytesIO(base64.b64decode(href.split(",", 1)[1]))))
    assert image.shape == (240, 320, 4)
    # the shaded inhibitor is in it, and no line: where the frame has only lines, the layer is clear
    _, cover = sw.render(scene, 320, 240, layers=True)
    assert (image[..., 3][cover["shading"] > 200] > 200).mean() > 0.95
    only_lines = (cover["silhouette"] > 200) & (cover["shading"] == 0) & (cover["hatching"] == 0)
    assert only_lines.any() and image[..., 3][only_lines].max() == 0


def test_over_the_raster_a_line_behind_a_translucent_fill_shows_as_the_frame_shows_it(gl, tmp_path):
    scene = sw.examples.protease(context_gamma=4.0)  # two shaded chains, translucent where they turn away
    for s in scene:
        if s.kind == "chain":
            s.opacity = 0.7  # from Γ 4 on opacity 1 is opaque (issue 17, defect 3)

    def opacities(root):
        """{structure: the stroke opacity of each point of its contours and silhouettes} (a short suggestive
        contour fades by its length, test_suggestive_dust_fades_by_its_length_on_screen)"""
        return {
            name: [
                float(el.get("stroke-opacity", 1))
                for sub in g.findall(f"{SVG}g")
                if sub.get("class") != "suggestive"
                for el in sub
                for _ in el.get("points").split()
            ]
            for name, g in structures(root).items()
        }

    plain = opacities(export(scene, tmp_path, 400, 300))
    over = opacities(export(scene, tmp_path, 400, 300, raster=True))
    assert all(o == 1 for v in plain.values() for o in v)  # the line layers leave them whole
    behind = [o for v in over.values() for o in v if o < 1]
    assert behind and set(behind) <= {0.25, 0.5, 0.75}
    # most of each chain's lines lie on its own fill, in front of the other's, and show whole
    assert all(np.mean([o == 1 for o in v]) > 0.5 for v in over.values())


def test_pdf_through_the_same_path(gl, tmp_path):
    pytest.importorskip("cairosvg")
    path = sw.save_svg(sw.examples.protease(), tmp_path / "fig.pdf", 320, 240)
    data = path.read_bytes()
    assert data.startswith(b"%PDF") and b"/MediaBox [ 0 0 240 180 ]" in data


def test_bad_arguments_are_refused_naming_the_value(gl, tmp_path):
    scene = scene_of(trimesh.creation.icosphere(2), 1.0, distance=5)
    with pytest.raises(ValueError, match=r"fig\.png.*\.svg or \.pdf"):
        sw.save_svg(scene, tmp_path / "fig.png")
    with pytest.raises(ValueError, match="nowhere"):
        sw.save_svg(scene, tmp_path / "nowhere" / "fig.svg")
    with pytest.raises(ValueError, match=r"width.*-3"):
        sw.save_svg(scene, tmp_path / "fig.svg", width=-3)
    with pytest.raises(ValueError, match=r"height.*100000"):
        sw.save_svg(scene, tmp_path / "fig.svg", height=100000)
    with pytest.raises(ValueError, match=r"dpi.*'high'"):
        sw.save_svg(scene, tmp_path / "fig.svg", dpi="high")
    with pytest.raises(ValueError, match=r"line_scale.*0"):
        sw.save_svg(scene, tmp_path / "fig.svg", line_scale=0)
    with pytest.raises(ValueError, match=r"raster.*'yes'"):
        sw.save_svg(scene, tmp_path / "fig.svg", raster="yes")
    with pytest.raises(ValueError, match=r"Scene.*Trimesh"):
        sw.save_svg(trimesh.creation.icosphere(2), tmp_path / "fig.svg")
    assert not (tmp_path / "fig.svg").exists()


def test_contour_segments_chain_into_the_loops_of_the_zero_set():
    mesh = sw.Mesh.from_arrays(*(lambda m: (m.vertices, m.faces))(torus()))
    fields = SurfaceFields.compute(mesh, smoothing=RENDER_SMOOTHING, show_progress=False)
    # seen from +z the contours of a torus are its two equators (docs/algorithms.md §8)
    vf = view_fields(fields, mesh.vertices, view_direction=(0, 0, 1))
    seg = zero_segments(vf.ndotl, mesh.vertices, mesh.faces)
    order, chain, closed = chains(seg, len(mesh.vertices))
    assert sorted(order.tolist()) == list(range(len(seg.faces)))  # every segment once
    assert chain.max() == 1 and closed.all()
    for c in (0, 1):
        s = order[chain == c]
        assert np.allclose(seg.end[s[:-1]], seg.start[s[1:]])  # each segment goes on where the last ended
        assert np.allclose(seg.end[s[-1]], seg.start[s[0]])
    lengths = sorted(
        np.linalg.norm(seg.end[order[chain == c]] - seg.start[order[chain == c]], axis=1).sum() for c in (0, 1)
    )
    assert lengths == pytest.approx(sorted([2 * math.pi * 0.6, 2 * math.pi * 1.4]), rel=2e-3)
    # an open piece: only the faces with x > 0 give two chains that end
    keep = mesh.vertices[mesh.faces].mean(axis=1)[:, 0] > 0
    order, chain, closed = chains(zero_segments(vf.ndotl, mesh.vertices, mesh.faces, keep), len(mesh.vertices))
    assert chain.max() == 1 and not closed.any()


@needs_data
def test_short_suggestive_contours_fade_in_the_svg_as_in_the_frame(gl, monkeypatch):
    # issue 17, defect 6: the vector export drops and fades the chains the line pass does
    import warnings

    scene = sw.Scene()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sw.UnitsWarning)
        for path in sorted((DATA / "brain_atlas_spl_subcortical").glob("*.vtk"))[:6]:
            scene.add(path, gamma=1.5)
    scene.camera.set(azimuth=30, elevation=15)
    scene.camera.fit(scene)

    def suggestive(lines):
        return [p for pieces in lines.values() for p in pieces if p.kind == "suggestive"]

    def length(p):
        return float(np.linalg.norm(np.diff(p.points, axis=0), axis=1).sum())

    faded = suggestive(sw.vector.scene_lines(scene, 512, 512))
    monkeypatch.setattr(sw.vector, "SUGGESTIVE_FADE", (0.0, 0.0))
    whole = suggestive(sw.vector.scene_lines(scene, 512, 512))
    shortest = sw.stages.SUGGESTIVE_FADE[0] * line_pixels(512)
    assert all(p.opacity == 1 for p in whole) and sum(length(p) < shortest for p in whole) > 10
    assert sum(length(p) < shortest for p in faded) <= sum(length(p) < shortest for p in whole) / 3
    assert any(0 < p.opacity < 1 for p in faded) and all(0 < p.opacity <= 1 for p in faded)
    long = sum(length(p) for p in whole if length(p) > 30)
    assert sum(length(p) for p in faded if length(p) > 30) == pytest.approx(long, rel=0.05)
