"""The frame plan (rendering/plan.py) without GL: which structures share targets, which path the fills take."""

import numpy as np
import pytest
import trimesh

import sline_widget as sw
from sline_widget.rendering.plan import Entry, groups_apart, overlap, plan_frame, screen_rect

SIZE = 256


def ball(centre, radius=0.4, subdivisions=2):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius).apply_translation(centre)
    return sw.Mesh.from_arrays(m.vertices, m.faces)


def scene_of(balls: dict, **camera) -> sw.Scene:
    """`balls`: name → (centre, radius, gamma[, opacity])."""
    scene = sw.Scene()
    for name, (centre, radius, gamma, *opacity) in balls.items():
        scene.add(ball(centre, radius), name=name, gamma=gamma, opacity=(opacity or [1.0])[0])
    scene.camera.set(**{"target": (0, 0, 0), "azimuth": 90, "elevation": 0, "distance": 12, "fov": 30, **camera})
    return scene


def plan_of(scene, samples=1, layer=None, size=SIZE, **options):
    cam = scene.camera
    near, far = 1.0, 40.0
    vp = cam.projection_matrix(1.0, near, far) @ cam.view_matrix()
    return plan_frame(scene, {}, vp, (size, size), size, samples, layer, **options)


def names(groups):
    return [[e.name for e in g] for g in groups]


ROW = {"a": ((0, -2, 0), 0.4), "b": ((0, 0, 0), 0.4), "c": ((0, 2, 0), 0.4)}  # apart on screen (camera on +x)


def test_structures_apart_on_screen_share_every_target():
    plan = plan_of(scene_of({k: (*v, 3.5) for k, v in ROW.items()}))
    assert names(plan.hatch_groups) == [["a", "b", "c"]]
    assert names(plan.translucent_groups) == [["a", "b", "c"]]
    assert not plan.peeled and not plan.line_layer  # each one's lines lie in its own box, over its own fill
    assert plan.own == dict.fromkeys(ROW, ("ink", 0))  # single-sampled: the preparation pass saw the layer
    assert plan.deferred == {"a", "b", "c"}
    assert [e.box for e in plan.entries].count(None) == 0
    assert not any(overlap(x.box, y.box) for x in plan.entries for y in plan.entries if x is not y)


def test_multisampled_frames_draw_the_own_depth_in_groups():
    plan = plan_of(scene_of({k: (*v, 3.5) for k, v in ROW.items()}), samples=4)
    assert names(plan.own_groups) == [["a", "b", "c"]]
    assert plan.own == dict.fromkeys(ROW, ("own", 0))
    assert plan.deferred == frozenset()  # no peeling: the forward fill shades every sample's own surface
    nested = plan_of(scene_of({"outer": ((0, 0, 0), 1.5, 3.5), "inner": ((0, 0, 0), 0.5, 3.5)}), samples=4)
    assert nested.peeled and nested.deferred == {"outer", "inner"}  # saves a pass over each mesh per layer


def test_nested_structures_are_peeled_and_their_layers_counted():
    scene = scene_of({"outer": ((0, 0, 0), 1.5, 3.5), "inner": ((0, 0, 0), 0.5, 3.5), "side": ((0, 4, 0), 0.3, 3.5)})
    plan = plan_of(scene, sort=False)  # sorted, nested layers need no count (below)
    assert names(plan.translucent_groups) == [["outer", "side"], ["inner"]]
    assert plan.peeled and plan.peel_layers == 3 and plan.counts_layers
    assert plan.line_layer  # a line of the inner one lies behind the outer one's fill
    assert plan.sources == (("ink", 0), ("ink", 1))
    assert [e.name for e in plan.translucent] == ["outer", "inner", "side"]  # the scene's order decides ties


def test_layers_of_deferred_structures_are_sorted_in_one_pass_instead_of_peeled(monkeypatch):
    # every translucent structure deferred: each shows one layer, its own nearest, so they need no peeling
    nested = scene_of({"outer": ((0, 0, 0), 1.5, 3.5), "inner": ((0, 0, 0), 0.5, 2.5), "side": ((0, 4, 0), 0.3, 3.9)})
    for samples in (1, 4):
        plan = plan_of(nested, samples=samples)
        assert plan.peeled and plan.deferred == {"outer", "inner", "side"} and plan.sorted_layers
        assert not plan_of(nested, samples=samples, sort=False).sorted_layers
        assert not plan_of(nested, samples=samples, layer="hatching").sorted_layers  # layer images peel
    # a translucent Phong structure (Γ 5) is shaded from its mesh, and may show several layers: peeled
    mixed = scene_of({"outer": ((0, 0, 0), 1.5, 3.5), "inner": ((0, 0, 0), 0.5, 5.0, 0.5)})
    assert plan_of(mixed).peeled and not plan_of(mixed).sorted_layers
    # one group of structures apart on screen needs neither
    assert not plan_of(scene_of({k: (*v, 3.5) for k, v in ROW.items()})).sorted_layers
    # where the copy of their shading would pass SORTED_BYTES, peeled
    from sline_widget.rendering import plan as P

    monkeypatch.setattr(P, "SORTED_BYTES", 8 * 64 * 64)
    assert not plan_of(nested).sorted_layers


def test_nested_sorted_layers_need_no_count_and_touching_ones_are_counted():
    from sline_widget.rendering.plan import boxes_nest

    assert boxes_nest([(0, 0, 100, 100), (40, 40, 20, 20)], 200, 200)  # the second within the first
    assert boxes_nest([None, (10, 10, 5, 5)], 200, 200)  # None is all of the target
    assert not boxes_nest([(0, 0, 100, 100), (90, 0, 100, 100)], 200, 200)  # a tenth shared: they may only touch
    assert not boxes_nest([(0, 0, 100, 100)], 200, 200)
    nested = scene_of({"outer": ((0, 0, 0), 1.5, 3.5), "inner": ((0, 0, 0), 0.5, 3.5)})
    for samples in (1, 4):
        plan = plan_of(nested, samples=samples)
        assert plan.nested and plan.sorted_layers and not plan.counts_layers
        peeled = plan_of(nested, samples=samples, sort=False)
        assert peeled.counts_layers and not peeled.sorted_layers  # the count limits the layers peeled
    touching = scene_of({"left": ((0, -1.0, 0), 1.0, 3.5), "right": ((0, 1.0, 0), 1.0, 3.5)})
    plan = plan_of(touching)
    assert plan.peeled and not plan.nested and plan.counts_layers and plan.sorted_layers


def test_opaque_fills_go_front_to_back_and_draw_no_lines():
    scene = scene_of({"far": ((-3, 0, 0), 0.5, 5.0), "near": ((3, 0, 0), 0.5, 5.0), "mid": ((0, 0, 0), 0.5, 5.0)})
    plan = plan_of(scene)
    assert [e.name for e in plan.opaque] == ["near", "mid", "far"]
    assert plan.lines == () and plan.hatch_groups == () and plan.translucent_groups == () and plan.own == {}


def test_lines_of_a_structure_outside_the_one_translucent_group_go_through_the_line_layer():
    # a hatched structure and a translucent Phong one apart, and a lined one in front of both: one translucent
    # group, whose own depth must then lie in one texture to split the line layer by
    scene = scene_of(
        {"hatched": ((0, -1, 0), 0.4, 3.5), "phong": ((0, 1, 0), 0.4, 5.0, 0.5), "lined": ((3, 0, 0), 1.2, 1.5)}
    )
    plan = plan_of(scene)
    assert names(plan.translucent_groups) == [["hatched", "phong"]] and plan.line_layer and not plan.peeled
    assert plan.own["hatched"] == plan.own["phong"] == ("own", 0)
    assert plan.own["lined"] == ("own", 1)  # lined-only structures never share a texture with fills
    assert [e.name for e in plan.lines] == ["hatched", "lined"]


def test_layer_images_plan_only_their_stage():
    scene = scene_of({k: (*v, 3.5) for k, v in ROW.items()})
    shading = plan_of(scene, layer="shading")
    assert shading.hatch_groups == () and shading.lines == () and shading.fill_scale == 1.0
    lines = plan_of(scene, layer="contours")
    assert lines.fill_scale == 0.0 and len(lines.lines) == 3 and lines.deferred == frozenset()
    hatching = plan_of(scene, layer="hatching")
    assert hatching.opaque_scale == 0.0 and hatching.fill_mode == 2


def test_hidden_structures_are_left_out():
    scene = scene_of({k: (*v, 3.5) for k, v in ROW.items()})
    scene["b"].visible = False
    scene["c"].opacity = 0.0
    assert [e.name for e in plan_of(scene).entries] == ["a"]


def test_fills_are_set_back_in_the_scenes_order_by_a_small_share_of_its_radius():
    from sline_widget.rendering.plan import TIE_SPAN, TIE_STEP

    scene = scene_of({k: (*v, 4.5) for k, v in ROW.items()})
    radius = sw.scene.bounding_sphere(scene)[1]
    assert [e.tie for e in plan_of(scene).entries] == pytest.approx([0, TIE_STEP * radius, 2 * TIE_STEP * radius])
    many = scene_of({f"s{i}": ((0, 0.1 * i, 0), 0.4, 4.5) for i in range(100)})
    ties = [e.tie for e in plan_of(many).entries]
    assert np.all(np.diff(ties) > 0) and ties[-1] == pytest.approx(TIE_SPAN * sw.scene.bounding_sphere(many)[1])


def test_boxes_hold_the_lines_that_reach_past_the_mesh():
    scene = scene_of({"a": ((0, 0, 0), 0.4, 1.0)})
    plan = plan_of(scene)
    cam, mesh = scene.camera, scene["a"].mesh
    bare = screen_rect(mesh.bounds, cam.projection_matrix(1.0, 1.0, 40.0) @ cam.view_matrix(), SIZE, SIZE, 0)
    (x, y, w, h), (bx, by, bw, bh) = plan.entries[0].box, bare
    assert x < bx and y < by and x + w > bx + bw and y + h > by + bh


def test_a_box_behind_the_eye_is_all_of_the_target_and_a_group_of_its_own():
    vp = np.eye(4)
    vp[3] = (0, 0, -1, 0)  # w = -z: the eye looks down -z
    assert screen_rect(np.array([[-1, -1, -2], [1, 1, 2]]), vp, 64, 64) is None
    e = [Entry(None, None, None, 0.0, b) for b in (None, (0, 0, 4, 4), (10, 10, 4, 4), (2, 2, 4, 4))]
    assert [[e.index(x) for x in g] for g in groups_apart(e)] == [[0], [1, 2], [3]]


def test_an_atlas_of_150_small_structures_plans_in_a_few_groups():
    balls = {f"s{i}": ((0, (i % 15) - 7.0, (i // 15) - 4.5), 0.3, 3.5) for i in range(150)}
    plan = plan_of(scene_of(balls, distance=30), size=1024)
    assert len(plan.entries) == 150
    assert len(plan.hatch_groups) <= 4 and len(plan.translucent_groups) <= 4


@pytest.mark.parametrize("gamma", [0.0, 1.5, 2.5, 3.5, 4.5, 5.0])
def test_every_structure_that_draws_lines_or_fills_has_its_own_depth(gamma):
    scene = scene_of({"outer": ((0, 0, 0), 1.5, gamma, 0.7), "inner": ((0, 0, 0), 0.5, 3.0)})
    for samples in (1, 4):
        plan = plan_of(scene, samples=samples)
        needed = {e.name for e in (*plan.lines, *plan.translucent)}
        assert set(plan.own) == needed


def test_packing_keeps_boxes_that_lie_apart_where_they_are_and_moves_the_rest_into_free_space():
    from sline_widget.rendering.plan import pack

    apart = [(0, 0, 40, 30), (50, 0, 40, 30), (0, 40, 90, 20)]
    assert [p.shift for p in pack(apart, 100, 80)] == [(0, 0)] * 3
    assert {p.page for p in pack(apart, 100, 80)} == {0}
    # the same box twice: the second goes beside the first on the same page, not onto a page of its own
    twice = pack([(10, 10, 40, 30), (10, 10, 40, 30)], 100, 80)
    assert [p.page for p in twice] == [0, 0] and twice[0].shift == (0, 0) and twice[1].shift != (0, 0)
    # a full-page box fills a page; the next goes on another, unmoved
    full = pack([(0, 0, 100, 80), (20, 20, 30, 30)], 100, 80)
    assert [p.page for p in full] == [0, 1] and full[1].shift == (0, 0)


def test_packed_boxes_never_overlap_and_stay_within_their_page():
    from sline_widget.rendering.plan import pack

    rng = np.random.default_rng(3)
    W, H = 320, 240
    for _ in range(20):
        rects = []
        for _ in range(int(rng.integers(1, 40))):
            w, h = int(rng.integers(0, W + 1)), int(rng.integers(0, H + 1))
            rects.append((int(rng.integers(0, W - w + 1)), int(rng.integers(0, H - h + 1)), w, h))
        places = pack(rects, W, H)
        assert [p.rect for p in places] == rects
        moved = [(p.page, (x + p.shift[0], y + p.shift[1], w, h)) for p, (x, y, w, h) in zip(places, rects)]
        for _, (x, y, w, h) in moved:
            assert x >= 0 and y >= 0 and x + w <= W and y + h <= H
        for i, (pa, a) in enumerate(moved):
            for pb, b in moved[i + 1 :]:
                assert pa != pb or not overlap(a, b)
        # fewer pages than one per box, whenever boxes are small enough to share
        assert max(p.page for p in places) + 1 <= len(rects)


def test_own_depth_groups_of_an_atlas_share_pages_where_a_page_each_would_be_large(monkeypatch):
    # nested structures overlap on screen, so their own-depth groups differ; past OWN_PAGES_BYTES the pages hold
    # them side by side, below it each has a page of its own, unmoved (read without a test of its box)
    from sline_widget.rendering import plan as P

    balls = {f"s{i}": ((0, 0, 0), 0.3 + 0.1 * i, 3.5, 0.6) for i in range(6)}
    small = plan_of(scene_of(balls), samples=4)
    assert len(small.own_groups) == 6 and not small.own_packed and small.own_pages == 6
    assert all(p.shift == (0, 0) for p in small.own_places)
    monkeypatch.setattr(P, "OWN_PAGES_BYTES", 6 * SIZE * SIZE * 4 * 4 - 1)
    packed = plan_of(scene_of(balls), samples=4)
    assert packed.own_packed and packed.own_pages < 6
    assert len(packed.own_places) == len(packed.own_groups)
