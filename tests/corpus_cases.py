"""The hostile-input corpus (issue 18): broken files, bad Python calls, bad scene files and malformed widget
messages, each made here from nothing, each expected to fail with a given exception whose message names the
file or the value, leaving the scene as it was.

`test_corpus.py` runs the cases in child processes (``python corpus_cases.py FOLDER CASE...``), so a crash
in a reader (VTK's legacy reader once segfaulted on a bad cell count) fails the cases instead of the suite;
a child prints one JSON line per case as it finishes.

A case is `(id, action, exception, pattern)`: `action(tmp, scene)` gets a fresh folder and a scene of two
structures (one from a file, one from memory); `pattern` is a regular expression the message must match.
An exception of None means the widget reports the problem in its `error` trait instead of raising.
"""

from __future__ import annotations

import gzip
import json
import math
import sys
from pathlib import Path

import numpy as np

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".vtk", ".vtp", ".gii", ".gii.gz")
MOLECULE_SUFFIXES = (".pdb", ".cif", ".pdb.gz")
RANDOM = np.random.default_rng(18).integers(0, 256, 4096, dtype=np.uint8).tobytes()


def ball(subdivisions=1):
    import trimesh

    return trimesh.creation.icosphere(subdivisions)


def good_file(tmp: Path, suffix: str) -> Path:
    """A valid file of `suffix` holding an icosphere (or, for molecules, a few atoms)."""
    path = tmp / f"good{suffix}"
    m = ball()
    if suffix in (".obj", ".stl", ".off", ".glb"):
        m.export(path)
    elif suffix == ".ply":
        m.export(path, encoding="ascii")
    elif suffix == ".gltf":
        import trimesh

        files = trimesh.Scene(m).export(file_type="gltf")
        for name, data in files.items():
            (tmp / ("good.gltf" if name == "model.gltf" else name)).write_bytes(data)
    elif suffix in (".vtk", ".vtp"):
        import pyvista as pv

        pv.wrap(m).save(path, binary=False) if suffix == ".vtk" else pv.wrap(m).save(path)
    elif suffix in (".gii", ".gii.gz"):
        import nibabel as nib

        image = nib.gifti.GiftiImage(
            darrays=[
                nib.gifti.GiftiDataArray(m.vertices.astype(np.float32), intent="NIFTI_INTENT_POINTSET"),
                nib.gifti.GiftiDataArray(m.faces.astype(np.int32), intent="NIFTI_INTENT_TRIANGLE"),
            ]
        )
        raw = image.to_bytes()
        path.write_bytes(gzip.compress(raw) if suffix.endswith(".gz") else raw)
    elif suffix in (".pdb", ".pdb.gz"):
        text = "".join(pdb_atom(i + 1, (1.5 * i, 0.0, 0.0)) for i in range(4)) + "END\n"
        path.write_bytes(gzip.compress(text.encode()) if suffix.endswith(".gz") else text.encode())
    elif suffix == ".cif":
        rows = "".join(f"HETATM {i + 1} C C1 . MTH A 1 {1.5 * i:.3f} 0.000 0.000 1.00 0.00\n" for i in range(4))
        path.write_text(
            "data_good\nloop_\n_atom_site.group_PDB\n_atom_site.id\n_atom_site.type_symbol\n"
            "_atom_site.label_atom_id\n_atom_site.label_alt_id\n_atom_site.label_comp_id\n"
            "_atom_site.auth_asym_id\n_atom_site.auth_seq_id\n_atom_site.Cartn_x\n_atom_site.Cartn_y\n"
            "_atom_site.Cartn_z\n_atom_site.occupancy\n_atom_site.B_iso_or_equiv\n" + rows + "#\n"
        )
    return path


def pdb_atom(serial, xyz, res="MTH", chain="A"):
    x, y, z = xyz
    return (
        f"HETATM{serial:5d}  C{serial:<2d} {res:>3s} {chain}   1    {x:8.3f}{y:8.3f}{z:8.3f}  1.00  0.00           C\n"
    )


def write(tmp: Path, name: str, data) -> Path:
    path = tmp / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


def add(path_or_data, **kwargs):
    return lambda tmp, scene: scene.add(path_or_data(tmp) if callable(path_or_data) else path_or_data, **kwargs)


def stem(suffix: str) -> str:
    return suffix.replace(".", "_").strip("_")


CASES: list[tuple] = []


def case(id_, action, exception, pattern):
    CASES.append((id_, action, exception, pattern))


# -- broken files: empty, random bytes, cut in half, every format ------------------------------------------
for sfx in MESH_SUFFIXES + MOLECULE_SUFFIXES:
    name = stem(sfx)
    case(f"empty-{name}", add(lambda tmp, s=sfx: write(tmp, f"empty{s}", b"")), "LoadError", rf"empty{sfx}: ")
    case(f"random-{name}", add(lambda tmp, s=sfx: write(tmp, f"noise{s}", RANDOM)), "LoadError", rf"noise{sfx}: ")
    if sfx != ".gltf":  # a cut .gltf is the JSON case below
        case(
            f"half-{name}",
            add(
                lambda tmp, s=sfx: write(
                    tmp, f"half{s}", (lambda raw: raw[: len(raw) // 2])(good_file(tmp, s).read_bytes())
                )
            ),
            "LoadError",
            rf"half{sfx}: ",
        )

    case(
        f"cut90-{name}",
        add(
            lambda tmp, s=sfx: write(
                tmp, f"cut90{s}", (lambda raw: raw[: len(raw) * 9 // 10])(good_file(tmp, s).read_bytes())
            )
        ),
        "LoadError",
        rf"cut90{sfx}: ",
    )
    case(
        f"png-as-{name}",
        add(lambda tmp, s=sfx: write(tmp, f"picture{s}", b"\x89PNG\r\n\x1a\n" + RANDOM[:200])),
        "LoadError",
        rf"picture{sfx}: ",
    )
    case(
        f"json-as-{name}",
        add(lambda tmp, s=sfx: write(tmp, f"data{s}", '{"vertices": [[0, 0, 0]]}')),
        "LoadError",
        rf"data{sfx}: ",
    )

case("no-such-file", add(lambda tmp: tmp / "missing.obj"), "LoadError", r"missing.obj: no such file")
case("a-folder", add(lambda tmp: tmp), "LoadError", r"is a folder")
case(
    "unknown-type",
    add(lambda tmp: write(tmp, "mesh.xyz", "1 2 3\n")),
    "LoadError",
    r"mesh.xyz: unknown file type '.xyz'",
)
case(
    "obj-nan",
    add(lambda tmp: write(tmp, "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")),
    "LoadError",
    r"nan.obj: 1 vertices have NaN",
)
case(
    "obj-huge",
    add(lambda tmp: write(tmp, "huge.obj", "v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nf 1 2 3\n")),
    "LoadError",
    r"huge.obj: coordinates reach 1e\+300",
)
case(
    "obj-speck",
    add(lambda tmp: write(tmp, "speck.obj", "v 0 0 0\nv 1e-30 0 0\nv 0 1e-30 0\nf 1 2 3\n")),
    "LoadError",
    r"speck.obj: the mesh is 1.41e-30 across",
)
case(
    "obj-index-out-of-range",
    add(lambda tmp: write(tmp, "far.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")),
    "LoadError",
    r"far.obj",
)
case(
    "obj-cut-face",
    add(lambda tmp: write(tmp, "cut.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2")),
    "LoadError",
    r"cut.obj: OBJ ends early",
)
case(
    "off-claims-more",
    add(
        lambda tmp: write(
            tmp, "claims.off", good_file(tmp, ".off").read_bytes().replace(b"42 80 0", b"42 1000000000 0")
        )
    ),
    "LoadError",
    r"claims.off: OFF ends early: its header declares 42 vertices "
    r"and 1000000000 faces, but the file holds 42 vertices and 80",
)
case(
    "ply-claims-more",
    add(
        lambda tmp: write(
            tmp,
            "claims.ply",
            good_file(tmp, ".ply").read_bytes().replace(b"element face 80", b"element face 1000000000"),
        )
    ),
    "LoadError",
    r"claims.ply: ASCII PLY ends early",
)
case(
    "stl-binary-short",
    add(lambda tmp: write(tmp, "short.stl", good_file(tmp, ".stl").read_bytes()[:-60])),
    "LoadError",
    r"short.stl: binary STL ends early: its header declares 80 triangles",
)
case(
    "gltf-not-json",
    add(lambda tmp: write(tmp, "model.gltf", '{"asset": ')),
    "LoadError",
    r"model.gltf: not a glTF file: not valid JSON",
)
case(
    "gltf-buffer-outside",
    add(
        lambda tmp: write(
            tmp,
            "sneaky.gltf",
            json.dumps(
                {
                    "asset": {"version": "2.0"},
                    "buffers": [{"uri": "../../../../etc/hostname", "byteLength": 36}],
                    "bufferViews": [{"buffer": 0, "byteLength": 36}],
                    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
                    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
                    "nodes": [{"mesh": 0}],
                    "scenes": [{"nodes": [0]}],
                }
            ),
        )
    ),
    "LoadError",
    r"sneaky.gltf: .*escapes resolver root",
)
case(
    "pdb-cut",
    add(lambda tmp: write(tmp, "cut.pdb", "".join(pdb_atom(i + 1, (1.5 * i, 0, 0)) for i in range(4)))),
    "LoadError",
    r"cut.pdb: PDB ends early: no END record after its 4 ATOM/HETATM records",
)
case(
    "pdb-nan",
    add(lambda tmp: write(tmp, "nan.pdb", pdb_atom(1, (0, 0, 0)) + pdb_atom(2, (math.nan, 0, 0)) + "END\n")),
    "LoadError",
    r"nan.pdb: nan_MTH: 1 of its 2 atoms",
)
case(
    "pdb-secret-line",
    add(lambda tmp: write(tmp, "secret.pdb", "ATOM      1  C   MTH A   1  SMITH\nEND\n")),
    "LoadError",
    r"secret.pdb: not a valid PDB file \(RuntimeError: Problem in line 1(?!.*SMITH)",
)
case("pdb-probe-20", add(lambda tmp: good_file(tmp, ".pdb"), probe=20), "LoadError", r"probe must be in \[0, 10\]")
case("pdb-probe-nan", add(lambda tmp: good_file(tmp, ".pdb"), probe=math.nan), "LoadError", r"probe must be a finite")
case("pdb-spacing-0", add(lambda tmp: good_file(tmp, ".pdb"), spacing=0), "LoadError", r"spacing must be in")
case(
    "pdb-unknown-option",
    add(lambda tmp: good_file(tmp, ".pdb"), colour=1),
    "LoadError",
    r"unknown option\(s\) \['colour'\]",
)
case(
    "mesh-with-options",
    add(lambda tmp: good_file(tmp, ".obj"), probe=1),
    "LoadError",
    r"apply to molecules and label maps only",
)


def gzip_bomb(tmp, scene):
    from sline_widget import io

    io.MAX_DECOMPRESSED_BYTES = 1 << 20  # this child only: the real limit, 512 MiB, would take a while
    scene.add(write(tmp, "bomb.gii.gz", gzip.compress(b"\0" * (3 << 20))))


case("gzip-bomb", gzip_bomb, "LoadError", r"bomb.gii.gz: inflates to more than 1 MiB")


# -- bad Python calls ----------------------------------------------------------------------------------------
def mesh_arrays():
    m = ball()
    return m.vertices, m.faces


for field, value, pattern in (
    ("gamma", math.nan, "gamma.* NaN"),
    ("gamma", "high", "gamma.* must be a number"),
    ("opacity", 2, r"opacity.* must be in \[0, 1\]"),
    ("color", "nocolour", "'nocolour'"),
    ("line_color", (1, 2, 3), "line_color"),
    ("hatching", "cross", "'cross'"),
    ("halo", -1, "halo"),
):
    case(f"add-{field}-{value}", add(mesh_arrays(), name="new", **{field: value}), "ValueError", pattern)
    case(
        f"set-{field}-{value}", lambda tmp, scene, f=field, v=value: setattr(scene["ball"], f, v), "ValueError", pattern
    )
case(
    "set-unknown-attribute", lambda tmp, scene: setattr(scene["ball"], "shininess", 3), "AttributeError", "'shininess'"
)
case("group-bad-value", lambda tmp, scene: setattr(scene["pair"], "opacity", -1), "ValueError", r"opacity of")
case(
    "arrays-with-options",
    add(mesh_arrays(), name="x", probe=1),
    "LoadError",
    r"options \['probe'\] apply to "
    r"molecule files only, not to a tuple",
)
case("add-arrays-wrong-shape", add((np.zeros((4, 2)), [[0, 1, 2]])), "LoadError", r"vertices must have shape \(n, 3\)")
case("add-arrays-strings", add((["a", "b", "c"], [[0, 1, 2]])), "LoadError", r"numeric arrays")
case("add-an-int", add(7), "LoadError", r"cannot add a int")
case(
    "camera-nan",
    lambda tmp, scene: scene.camera.set(azimuth=math.nan),
    "ValueError",
    r"camera azimuth must be a finite",
)
case("camera-far", lambda tmp, scene: scene.camera.set(distance=1e308), "ValueError", r"camera distance must be in")
case("camera-near", lambda tmp, scene: scene.camera.set(distance=1e-300), "ValueError", r"camera distance must be in")
case("camera-target-far", lambda tmp, scene: scene.camera.set(target=(1e300, 0, 0)), "ValueError", r"camera target")
case("camera-unknown", lambda tmp, scene: scene.camera.set(zoom=2), "ValueError", r"camera has no fields \['zoom'\]")
case("camera-orthographic-string", lambda tmp, scene: scene.camera.set(orthographic="no"), "ValueError", r"'no'")
case("zoom-0", lambda tmp, scene: scene.camera.zoom(0), "ValueError", r"zoom factor must be positive")
case("pan-nan", lambda tmp, scene: scene.camera.pan(math.nan, 0), "ValueError", r"pan dx")
case("light-shininess", lambda tmp, scene: setattr(scene.light, "shininess", -1e308), "ValueError", "shininess")
case(
    "light-unknown", lambda tmp, scene: scene.light.set(_fields=[]), "ValueError", r"light has no fields \['_fields'\]"
)
case("background", lambda tmp, scene: setattr(scene, "background", "#12"), "ValueError", r"background '#12'")
case("render-zero", lambda tmp, scene: __import__("sline_widget").render(scene, 0, 10), "ValueError", r"width")
case("render-huge", lambda tmp, scene: __import__("sline_widget").render(scene, 10**6, 10), "ValueError", r"1000000")
case(
    "save-png-suffix",
    lambda tmp, scene: __import__("sline_widget").save_png(scene, tmp / "fig.jpg", 8, 8),
    "ValueError",
    r"fig.jpg: sline-widget writes PNG files",
)
case(
    "save-png-no-folder",
    lambda tmp, scene: __import__("sline_widget").save_png(scene, tmp / "no" / "f.png", 8, 8),
    "ValueError",
    r"the folder .*no does not exist",
)
case("getitem-number", lambda tmp, scene: scene[3], "KeyError", r"no structure or group named 3")
case("group-unknown-attribute", lambda tmp, scene: setattr(scene["pair"], "mesh", None), "AttributeError", r"'mesh'")
case("faces-fractional", add((np.eye(3), [[0, 1, 1.5]])), "LoadError", r"face indices must be whole numbers")
case("faces-negative", add((np.eye(3), [[0, 1, -1]])), "LoadError", r"face indices out of range")
case(
    "widget-of-a-string",
    lambda tmp, scene: __import__("sline_widget").SlineWidget("scene"),
    "ValueError",
    r"needs a sline_widget.Scene, got str",
)
case(
    "scene-camera-string",
    lambda tmp, scene: setattr(scene, "camera", "top"),
    "ValueError",
    r"scene.camera must be a Camera, got str",
)
case("render-fraction", lambda tmp, scene: __import__("sline_widget").render(scene, 10, 10.5), "ValueError", r"10.5")
case(
    "render-not-a-scene",
    lambda tmp, scene: __import__("sline_widget").render("scene"),
    "ValueError",
    r"render needs a sline_widget.Scene",
)
case("remove-unknown", lambda tmp, scene: scene.remove("nothing"), "KeyError", r"nothing")


# -- bad scene files -------------------------------------------------------------------------------------------
def scene_file(edit):
    def action(tmp, scene):
        from sline_widget import Scene

        data = json.loads(scene.to_json())
        edit(data)
        Scene.from_json(json.dumps(data), meshes={"sphere": mesh_arrays()})

    return action


for id_, edit, pattern in (
    ("light-private", lambda d: d["light"].update({"_fields": [], "shininess": -1e308}), r"light has no fields"),
    ("unknown-top", lambda d: d.update(extra=1), r"unknown fields \['extra'\]"),
    ("unknown-structure-key", lambda d: d["structures"][0].update(mesh=1), r"unknown fields \['mesh'\]"),
    ("missing-gamma", lambda d: d["structures"][0].pop("gamma"), r"lacks the fields \['gamma'\]"),
    ("missing-name", lambda d: d["structures"][0].pop("name"), r"lacks the fields \['name'\]"),
    ("gamma-1e308", lambda d: d["structures"][0].update(gamma=1e308), r"gamma of 'ball' must be in \[0, 5\]"),
    ("gamma-nan", lambda d: d["structures"][0].update(gamma=math.nan), r"gamma of 'ball' must be a finite"),
    ("gamma-list", lambda d: d["structures"][0].update(gamma=[1]), r"gamma of 'ball' must be a number"),
    ("opacity-string", lambda d: d["structures"][0].update(opacity="1"), r"opacity of 'ball'"),
    ("same-name", lambda d: d["structures"].append(dict(d["structures"][0])), r"two structures are named 'ball'"),
    ("structures-dict", lambda d: d.update(structures={}), r"'structures' must be a list"),
    ("structure-number", lambda d: d["structures"].append(1), r"a structure must be an object"),
    ("source-extra", lambda d: d["structures"][0]["source"].update(eval="x"), r"unknown fields \['eval'\]"),
    ("source-path-number", lambda d: d["structures"][0]["source"].update(path=3), r"path and a part that are strings"),
    (
        "source-missing-file",
        lambda d: d["structures"][0]["source"].update(path="/nonexistent/x.obj"),
        r"/nonexistent/x.obj: no such file",
    ),
    ("source-relative", lambda d: d["structures"][0]["source"].update(path="x.obj"), r"relative path 'x.obj'"),
    ("source-options-list", lambda d: d["structures"][0]["source"].update(options=[1]), r"options of 'ball'"),
    ("camera-list", lambda d: d.update(camera=[]), r"'camera' must be an object"),
    ("camera-distance", lambda d: d["camera"].update(distance=-1), r"camera distance"),
    ("camera-ortho", lambda d: d["camera"].update(orthographic="no"), r"orthographic must be True or False"),
    ("background", lambda d: d.update(background=5), r"background 5"),
    ("version", lambda d: d.update(version=2), r"version 2"),
    ("kind", lambda d: d["structures"][0].update(kind="x"), r"kind of 'ball'"),
    (
        "memory-without-mesh",
        lambda d: d["structures"][1].update(name="other", source={"memory": "other"}),
        r"'other' was added from memory",
    ),
):
    case(f"scene-{id_}", scene_file(edit), "LoadError", pattern)
for id_, text, pattern in (
    ("not-json", "{nope", r"not valid JSON"),
    ("deep", "[" * 50_000 + "]" * 50_000, r"nested too deeply"),
    ("not-a-scene", "[1, 2]", r"not a sline-widget scene"),
    ("null", "null", r"not a sline"),
):
    case(f"scene-{id_}", lambda tmp, scene, t=text: __import__("sline_widget").Scene.from_json(t), "LoadError", pattern)
case(
    "scene-load-missing",
    lambda tmp, scene: __import__("sline_widget").Scene.load(tmp / "none.json"),
    "LoadError",
    r"none.json: cannot be read as a scene file",
)


# -- malformed widget messages: reported in `error`, nothing changes -------------------------------------------
def message(content):
    def action(tmp, scene):
        from sline_widget import SlineWidget

        w = SlineWidget(scene, width=32, height=24)
        w.send = lambda *a, **k: None
        w._handle_custom_msg(content, [])
        if w.error:
            raise WidgetError(w.error)

    return action


class WidgetError(Exception):
    """What the widget reported (the corpus treats it as the raised exception of a message case)."""


for id_, content, pattern in (
    ("not-a-dict", [1, 2], r"None is not a message"),
    ("unknown-type", {"type": "eval"}, r"'eval' is not a message"),
    ("orbit-string", {"type": "orbit", "d_azimuth": "x"}, r"orbit d_azimuth must be a number, got 'x'"),
    ("orbit-nan", {"type": "orbit", "d_azimuth": math.nan}, r"orbit d_azimuth must be a finite"),
    ("orbit-huge", {"type": "orbit", "d_elevation": 1e300}, r"orbit d_elevation must be in"),
    ("zoom-0", {"type": "zoom", "factor": 0}, r"zoom factor must be in"),
    ("zoom-none", {"type": "zoom"}, r"zoom factor must be a number, got None"),
    ("pan-bool", {"type": "pan", "dx": True}, r"pan dx must be a number, got True"),
    ("camera-string", {"type": "camera", "camera": "top"}, r"camera must be an object"),
    ("camera-nan", {"type": "camera", "camera": {"fov": math.nan}}, r"camera fov"),
    ("camera-unknown", {"type": "camera", "camera": {"__class__": 1}}, r"camera has no fields"),
    ("style-unknown-structure", {"type": "style", "name": "nobody", "field": "gamma", "value": 1}, r"'nobody'"),
    ("style-unknown-field", {"type": "style", "name": "ball", "field": "mesh", "value": 1}, r"got 'mesh'"),
    ("style-gamma-high", {"type": "style", "name": "ball", "field": "gamma", "value": 50}, r"Γ of 'ball' must be in"),
    ("style-color", {"type": "style", "name": "ball", "field": "color", "value": [1]}, r"color of 'ball'"),
    ("resize-nan", {"type": "resize", "width": math.nan, "height": 10}, r"view width must be a finite"),
    ("resize-huge", {"type": "resize", "width": 1e9, "height": 10}, r"view width must be in"),
    ("resize-ratio-nan", {"type": "resize", "width": 10, "height": 10, "pixel_ratio": math.nan}, r"pixel_ratio"),
    ("batch-nested", {"type": "batch", "parts": [{"type": "batch", "parts": []}]}, r"batch parts"),
    ("batch-not-list", {"type": "batch", "parts": "orbit"}, r"batch parts must be a list"),
    ("export-scale", {"type": "export", "scale": 1e9}, r"export scale must be in"),
    ("style-visible-string", {"type": "style", "name": "ball", "field": "visible", "value": "yes"}, r"'yes'"),
    ("style-halo-nan", {"type": "style", "name": "pair", "field": "halo", "value": math.nan}, r"halo of 'pair'"),
    ("style-hatching", {"type": "style", "name": "ball", "field": "hatching", "value": "dots"}, r"'dots'"),
    ("no-type", {"d_azimuth": 3}, r"None is not a message"),
    ("type-number", {"type": 7}, r"7 is not a message"),
):
    case(f"message-{id_}", message(content), "WidgetError", pattern)


def widget_trait(name, value):
    def action(tmp, scene):
        from sline_widget import SlineWidget

        setattr(SlineWidget(scene, width=32, height=24), name, value)

    return action


for name, value, pattern in (
    ("camera", {"distance": -1.0}, "camera distance"),
    ("camera", {"fov": 1000}, "camera fov"),
    ("structures", "all", "structures must be a list"),
    ("structures", [{"name": "nobody"}], "'nobody'"),
    ("structures", [{"name": "ball", "gamma": "x"}], "Γ of 'ball'"),
    ("structures", [{"name": "ball", "gamma": 1e308}], r"Γ of 'ball' must be in \[0, 5\]"),
    ("max_unacked", 0, "max_unacked"),
    ("pixel_ratio", math.nan, "pixel_ratio"),
    ("width", 0, "width"),
    ("height", 10**6, "height"),
    ("jpeg_quality", -1, "jpeg_quality"),
    ("interactive_scale", 5.0, "interactive_scale"),
    ("interactive_fps", 1e9, "interactive_fps"),
    ("export_scale", math.inf, "export_scale"),
    ("interactive_faces", -1, "interactive_faces"),
):
    case(f"trait-{name}-{value}", widget_trait(name, value), "TraitError", pattern)


# -- the runner of one child process -------------------------------------------------------------------------
def baseline(tmp: Path):
    """Two structures, one from a file (under a group) and one from memory."""
    from sline_widget import Scene

    scene = Scene()
    scene.add(good_file(tmp, ".obj"), name="ball", group="pair")
    scene.add(mesh_arrays(), name="sphere", group="pair")
    return scene


def state(scene) -> str:
    return scene.to_json() + json.dumps([s.mesh.digest for s in scene])


def run(folder: Path, ids: list[str]) -> None:
    import os

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    by_id = {c[0]: c for c in CASES}
    for id_ in ids:
        tmp = folder / id_
        tmp.mkdir(parents=True)
        scene = baseline(tmp)
        before = state(scene)
        result = {"id": id_, "type": None, "message": ""}
        try:
            by_id[id_][1](tmp, scene)
        except Exception as e:  # the exception is the case's outcome
            result.update(
                type=type(e).__name__, message=str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
            )
        result["unchanged"] = state(scene) == before
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    run(Path(sys.argv[1]), sys.argv[2:])
