"""The command line: render files or the embedded demo to PNG, with no display and no browser."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .validation import MAX_FRAME_SIZE

EPILOG = """\
examples:
  sline-widget demo -o demo.png
  sline-widget render liver.glb -o liver.png --size 2400x1800 --transparent
  sline-widget render 1hvr.pdb -o 1hvr.png --gamma 1hvr_A=2 --gamma 1hvr_B=2 --view 30,15
  sline-widget render brain/*.vtk -o brain.png --opacity Model_35_pons=0.4
  sline-widget info

NAME is a structure (as listed by `sline-widget render ... --list`), a group (the file's stem for files
with several parts), or * for all. Γ runs from 0 (silhouette) to 5 (Phong shading).
"""


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r} is not WIDTHxHEIGHT, e.g. 1600x1200") from None
    if not (1 <= w <= MAX_FRAME_SIZE and 1 <= h <= MAX_FRAME_SIZE):
        raise argparse.ArgumentTypeError(f"size {text!r}: width and height must be in 1–{MAX_FRAME_SIZE}")
    return w, h


def _view(text: str) -> tuple[float, float]:
    try:
        az, el = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"view {text!r} is not AZIMUTH,ELEVATION in degrees, e.g. 30,15") from None
    return az, el


def _assignment(text: str) -> tuple[str, str]:
    name, sep, value = text.rpartition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    return name, value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sline-widget", description="Sline illustrative rendering of biomedical surfaces, to PNG.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def common(q):
        q.add_argument("-o", "--output", type=Path, default=None, help="PNG file to write")
        q.add_argument("--size", type=_size, default=(1600, 1200), metavar="WxH", help="pixels (default 1600x1200)")
        q.add_argument("--view", type=_view, default=None, metavar="AZ,EL",
                       help="camera azimuth and elevation in degrees (default: the scene's own)")
        q.add_argument("--transparent", action="store_true", help="transparent background (RGBA PNG)")
        q.add_argument("--background", default=None, metavar="COLOR", help="background colour (CSS name or #rrggbb)")

    d = sub.add_parser("demo", help="render the embedded HIV-1 protease + inhibitor scene (PDB 1HVR)",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    common(d)
    r = sub.add_parser("render", help="render mesh or molecule files", epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="mesh files (.obj .stl .ply .off .glb .gltf .vtk .vtp .gii .gii.gz) or molecules "
                        "(.pdb .cif, also .gz)")
    common(r)
    r.add_argument("--gamma", type=_assignment, action="append", default=[], metavar="NAME=VALUE",
                   help="Γ of a structure or group, 0 (silhouette) … 5 (Phong); repeatable")
    r.add_argument("--color", type=_assignment, action="append", default=[], metavar="NAME=COLOR",
                   help="colour of a structure or group; repeatable")
    r.add_argument("--opacity", type=_assignment, action="append", default=[], metavar="NAME=VALUE",
                   help="opacity 0–1 of a structure or group; repeatable")
    r.add_argument("--list", action="store_true", help="list the structures and groups, render nothing")
    sub.add_parser("info", help="show the OpenGL renderer in use")
    return p


def _apply(scene, key: str, assignments, convert):
    for name, value in assignments:
        targets = list(scene) if name in ("*", "all") else [scene[name]]
        for t in targets:
            setattr(t, key, convert(value))


def _number(value: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise ValueError(f"{value!r} is not a number") from None


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    import sline_widget as sw

    try:
        if args.command == "info":
            for k, v in sw.gl_info().items():
                print(f"{k:>22}: {v}")
            return 0
        if args.command == "demo":
            scene = sw.examples.protease()
            output = args.output or Path("demo.png")
        else:
            scene = sw.Scene()
            for path in args.inputs:
                scene.add(path)
            if args.list:
                for s in scene:
                    print(f"{s.name}\t{s.group or ''}\t{len(s.mesh.faces)} faces")
                return 0
            if args.output is None:
                parser.error("render needs -o OUTPUT.png")
            output = args.output
            _apply(scene, "gamma", args.gamma, _number)
            _apply(scene, "color", args.color, str)
            _apply(scene, "opacity", args.opacity, _number)
        if args.background:
            scene.background = args.background
        if args.view:
            scene.camera.set(azimuth=args.view[0], elevation=args.view[1])
        w, h = args.size
        path = sw.save_png(scene, output, w, h, transparent=args.transparent)
        print(f"wrote {path} ({w}x{h}, {len(scene)} structures)")
        return 0
    except KeyError as e:
        print(f"sline-widget: {e.args[0]}", file=sys.stderr)
    except (ValueError, sw.GLUnavailableError) as e:  # LoadError is a ValueError
        print(f"sline-widget: {e}", file=sys.stderr)
    return 1
