"""Group trees: built by add(groups=...) or set_groups, set their members, shown as a tree, kept in scene JSON."""

from __future__ import annotations

import json

import pytest
import trimesh

import sline_widget as sw
from conftest import DATA, needs_data


def spheres(scene, names, group=None):
    for i, name in enumerate(names):
        scene.add(trimesh.creation.icosphere(2).apply_translation((3 * i, 0, 0)), name=name, group=group)


def test_a_nested_group_tree_with_patterns_sets_and_round_trips():
    scene = sw.Scene()
    spheres(scene, ["portal_vein", "hepatic_artery", "liver", "sacrum", "ilium_L"])
    scene.set_groups(
        {"abdomen": {"vessels": ["portal_vein", "*artery*"], "organs": "liver"}, "bones": ["sacrum", "ilium_?"]}
    )
    assert scene["portal_vein"].group == scene["hepatic_artery"].group == "abdomen/vessels"
    assert scene.groups == ["abdomen", "abdomen/vessels", "abdomen/organs", "bones"]
    assert scene.group_tree() == {
        "structures": [],
        "abdomen": {
            "structures": [],
            "vessels": {"structures": ["portal_vein", "hepatic_artery"]},
            "organs": {"structures": ["liver"]},
        },
        "bones": {"structures": ["sacrum", "ilium_L"]},
    }
    scene["abdomen"].gamma = 1.5
    scene["vessels"].opacity = 0.4
    scene["bones"].visible = False
    assert [s.gamma for s in scene] == [1.5, 1.5, 1.5, 5.0, 5.0]
    assert [s.opacity for s in scene] == [0.4, 0.4, 1.0, 1.0, 1.0]
    assert scene["abdomen"].opacity is None  # members differ
    meshes = {s.name: s.mesh for s in scene}
    again = sw.Scene.from_json(scene.to_json(), meshes=meshes)
    assert again.group_tree() == scene.group_tree()
    assert [(s.gamma, s.opacity, s.visible) for s in again] == [(s.gamma, s.opacity, s.visible) for s in scene]


def test_a_bad_tree_names_the_entry_and_changes_nothing():
    scene = sw.Scene()
    spheres(scene, ["a", "b"], group="cells")
    seen = []
    scene.observe(lambda *args: seen.append(args))
    with pytest.raises(ValueError, match=r"group 'x/y': no structure named 'c'"):
        scene.set_groups({"x": {"y": ["a", "c"]}})
    with pytest.raises(ValueError, match=r"'a' is put in two groups, 'p' and 'q'"):
        scene.set_groups({"p": ["a"], "q": ["a*"]})
    with pytest.raises(ValueError, match="group 'p': give a list"):
        scene.set_groups({"p": 3})
    assert [s.group for s in scene] == ["cells", "cells"] and not seen


def test_add_groups_builds_the_tree_under_the_add_group():
    scene = sw.Scene()
    parts = scene.add(
        (trimesh.creation.box().vertices, trimesh.creation.box().faces),
        name="box",
        group="lab",
        groups={"solids": ["box"]},
    )
    assert parts[0].group == "lab/solids"
    with pytest.raises(ValueError, match="no structure named 'ball'"):
        scene.add(trimesh.creation.icosphere(1), name="cube", groups={"solids": ["ball"]})
    assert scene.names == ["box"]


@needs_data
def test_hubmap_liver_regrouped_by_kind_of_part():
    scene = sw.Scene()
    scene.add(
        DATA / "organs_hubmap" / "VH_M_Liver.glb",
        groups={"liver": {"ligaments": ["*ligament*"], "segments": ["*segment*"], "impressions": ["*impression*"]}},
    )
    assert len(scene["liver/ligaments"]) == 6 and len(scene["segments"]) == 8
    # the parts the tree does not name keep the file's own node tree
    assert scene["VH_M_liver_capsule"].group == "VH_M_Liver"
    assert scene["VH_M_caudate_lobe_of_liver"].group == "VH_M_Liver/VH_M_couinaud_liver_segment"
    saved = {d["name"]: d["group"] for d in json.loads(scene.to_json())["structures"]}
    assert saved["VH_M_ligamentum_venosum"] == "liver/ligaments"
    assert saved["VH_M_right_anteroinferior_segment"] == "liver/segments"
    assert sw.Scene.from_json(scene.to_json()).group_tree() == scene.group_tree()
