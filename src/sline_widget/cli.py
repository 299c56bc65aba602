"""The command line: render files or the embedded demo to PNG, with no display and no browser."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .stages import FILE_GAMMA
from .validation import MAX_FRAME_SIZE, number, unit

EPILOG = f"""\
examples:
  sline-widget demo -o demo.png
  sline-widget render liver.glb -o liver.png --size 2400x1800 --transparent
  sline-widget render 1hvr.pdb -o 1hvr.png --gamma 1hvr_A=2 --gamma 1hvr_B=2 --view 30,15
  sline-widget render brain/*.vtk -o brain.png --opacity Model_35_pons=0.4
  sline-widget render brain/*.vtk -o brain.png --gamma '*=1.5' --occlusion '*=1'   # hidden lines
  sline-widget render cohort/*.vtk -o figures/ --jobs 4 --gamma '*=2'   # one PNG per input, 4 at a time
  sline-widget render brain/*.vtk -o brain.mp4 --frames 96 --fps 24      # a turntable (also .gif, .webp)
  sline-widget info

NAME is a structure (as listed by `sline-widget render ... --list`), a group (the file's stem for files
with several parts), or * for all. Γ runs from 0 (silhouette) to 5 (Phong shading); a structure without
--gamma is drawn at Γ = {FILE_GAMMA:g} (contours, as the demo draws the protease chains).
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


def _jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"--jobs {text!r} is not a whole number >= 1")
    return n


def _assignment(text: str) -> tuple[str, str]:
    name, sep, value = text.rpartition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    return name, value


def _frames(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames {text!r} is not a whole number") from None


def _fps(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fps {text!r} is not a number") from None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sline-widget",
        description="Sline illustrative rendering of biomedical surfaces, to PNG.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def common(q):
        q.add_argument(
            "-o",
            "--output",
            type=Path,
            default=None,
            help="PNG file to write, or an animation: a turntable, MP4, GIF or WebP by the suffix",
        )
        q.add_argument(
            "--size", type=_size, default=None, metavar="WxH", help="pixels (default 1600x1200; animations 800x600)"
        )
        q.add_argument("--frames", type=_frames, default=None, metavar="N", help="frames of an animation (default 72)")
        q.add_argument(
            "--fps", type=_fps, default=None, metavar="F", help="frames a second of an animation (default 24)"
        )
        q.add_argument(
            "--view",
            type=_view,
            default=None,
            metavar="AZ,EL",
            help="camera azimuth and elevation in degrees (default: the scene's own)",
        )
        q.add_argument("--transparent", action="store_true", help="transparent background (RGBA PNG)")
        q.add_argument("--background", default=None, metavar="COLOR", help="background colour (CSS name or #rrggbb)")

    d = sub.add_parser(
        "demo",
        help="render the embedded HIV-1 protease + inhibitor scene (PDB 1HVR)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    common(d)
    r = sub.add_parser(
        "render",
        help="render mesh or molecule files",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="mesh files (.obj .stl .ply .off .glb .gltf .vtk .vtp .gii) or molecules "
        "(.pdb .ent .cif .mmcif); all but .glb also as .gz or .bz2",
    )
    common(r)
    r.add_argument(
        "--gamma",
        type=_assignment,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"Γ of a structure or group, 0 (silhouette) … 5 (Phong); default {FILE_GAMMA:g} (contours); repeatable",
    )
    r.add_argument(
        "--color",
        type=_assignment,
        action="append",
        default=[],
        metavar="NAME=COLOR",
        help="colour of a structure or group; repeatable",
    )
    r.add_argument(
        "--opacity",
        type=_assignment,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="opacity 0–1 of a structure or group; repeatable",
    )
    r.add_argument(
        "--occlusion",
        type=_assignment,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="how much a structure or group hides the lines and fills behind it, 0 (see-through, the default) "
        "… 1 (hidden lines); repeatable",
    )
    r.add_argument("--list", action="store_true", help="list the structures and groups, render nothing")
    r.add_argument(
        "--jobs",
        type=_jobs,
        default=None,
        metavar="N",
        help="render each INPUT as a scene of its own into the folder -o (as INPUT's stem.png), "
        "N at a time in worker processes",
    )
    sub.add_parser("info", help="show the OpenGL renderer in use")
    return p


def _apply(scene, key: str, assignments) -> None:
    for name, value in assignments:
        targets = list(scene) if name in ("*", "all") else [scene[name]]
        for t in targets:
            setattr(t, key, value)


def _number(flag: str, name: str, value: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise ValueError(f"{flag} {name}: {value!r} is not a number") from None


def _checked(args) -> dict:
    """Every value on the command line, checked before any file is read: a typo costs no loading."""
    from . import animation
    from .export import png_path
    from .scene import to_rgb
    from .stages import GAMMA_MAX, GAMMA_MIN

    moving = args.output is not None and args.output.suffix.lower() in animation.SUFFIXES
    size = args.size or ((800, 600) if moving else (1600, 1200))
    movie = None
    if getattr(args, "jobs", None):
        output = args.output.expanduser()
        if not output.is_dir():
            raise ValueError(f"{output}: with --jobs, -o is the folder the PNGs go into, and it does not exist")
    elif moving:
        frames, fps = 72 if args.frames is None else args.frames, 24 if args.fps is None else args.fps
        width, height = size
        output, frames, _, _, fps = animation.check_file(args.output, frames, width, height, fps)
        movie = {"frames": frames, "fps": fps}
        if args.transparent:
            raise ValueError(f"{output}: --transparent is for PNG figures; an animation has no alpha channel")
    else:
        output = png_path(args.output) if args.output is not None else None
    if movie is None and (args.frames is not None or args.fps is not None):
        raise ValueError(f"--frames and --fps are for an animation: give -o a path ending in {animation.SUFFIXES}")
    checked = {
        "output": output,
        "background": to_rgb(args.background, "--background") if args.background else None,
        "view": args.view,
        "size": size,
        "transparent": args.transparent,
        "animation": movie,
    }
    if args.command == "render":
        checked["gamma"] = [
            (n, number(_number("--gamma", n, v), f"--gamma {n}", GAMMA_MIN, GAMMA_MAX)) for n, v in args.gamma
        ]
        checked["opacity"] = [(n, unit(_number("--opacity", n, v), f"--opacity {n}")) for n, v in args.opacity]
        checked["occlusion"] = [(n, unit(_number("--occlusion", n, v), f"--occlusion {n}")) for n, v in args.occlusion]
        checked["color"] = [(n, to_rgb(v, f"--color {n}")) for n, v in args.color]
    return checked


def _list(inputs) -> None:
    """The structures and groups the inputs give, named as `Scene.add` names them; molecules are not surfaced."""
    from . import io

    taken: set[str] = set()
    for path in inputs:
        for name, group, what in io.outline(path):
            unique, k = name, 2
            while unique in taken:
                unique, k = f"{name}_{k}", k + 1
            taken.add(unique)
            print(f"{unique}\t{group or ''}\t{what}")


def _info() -> int:
    """The OpenGL renderer in use, then what EGL offers here and, for software GL, why."""
    from . import egl
    from .rendering import GLUnavailableError, gl_info
    from .rendering.context import device_index

    try:
        info = gl_info()  # first: the context is made as rendering makes it, before anything else touches EGL
    except GLUnavailableError as e:
        info, failure = None, e
    for k, v in (info or {}).items():
        print(f"{k:>22}: {v}")
    found = egl.devices()
    listed = ", ".join(f"{d['index']}: {d['vendor']} ({d['kind']}{', ' + d['drm'] if d['drm'] else ''})" for d in found)
    print(f"{'egl devices':>22}: {listed or 'none (no libEGL, or no device enumeration)'}")
    used = device_index()
    if found and used is not None and used < len(found):
        print(f"{'egl device used':>22}: {used} ({found[used]['vendor']}, {found[used]['kind']})")
    vendors = ", ".join(f"{f} → {library}" for f, library in egl.vendor_files())
    print(f"{'egl vendor files':>22}: {vendors or 'none'}")
    print(f"{'nvidia driver':>22}: {egl.nvidia_driver() or 'none'}")
    if info is None:
        print(f"sline-widget: {failure}", file=sys.stderr)
        return 1
    if info["software"]:
        print(f"{'why software':>22}: {egl.software_reason(found)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.command == "render" and args.output is None and not args.list:
        parser.error("render needs -o OUTPUT.png (with --jobs, -o FOLDER), or --list")
    from .rendering import GLUnavailableError

    try:
        code = _run(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        # the reader stopped early (`--list | head`): end quietly, as other command-line tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyError as e:
        print(f"sline-widget: {e.args[0]}", file=sys.stderr)
    except (ValueError, GLUnavailableError) as e:  # LoadError is a ValueError
        print(f"sline-widget: {e}", file=sys.stderr)
    return 1


def _run(args) -> int:
    import sline_widget as sw

    if args.command == "info":
        return _info()
    if args.command == "render" and args.list:
        _list(args.inputs)
        return 0
    checked = _checked(args)
    if args.command == "demo":
        print(_save(sw.examples.protease(), checked["output"] or Path("demo.png"), checked))
    elif args.jobs:
        _render_each(args.inputs, checked, args.jobs)
    else:
        scene = sw.Scene()
        for path in args.inputs:
            scene.add(path)
        print(_save(scene, checked["output"], checked))
    return 0


def _save(scene, output: Path, checked: dict) -> str:
    """Style `scene` as the command line says, write it to `output`; the line that says so."""
    from .animation import save_animation
    from .export import save_png

    for key in ("gamma", "color", "opacity", "occlusion"):
        _apply(scene, key, checked.get(key, []))
    if checked["background"]:
        scene.background = checked["background"]
    if checked["view"]:
        scene.camera.set(azimuth=checked["view"][0], elevation=checked["view"][1])
    w, h = checked["size"]
    movie = checked.get("animation")
    if movie:
        path = save_animation(scene, output, movie["frames"], w, h, movie["fps"])
        return f"wrote {path} ({movie['frames']} frames of {w}x{h} at {movie['fps']:g} fps, {len(scene)} structures)"
    path = save_png(scene, output, w, h, transparent=checked["transparent"])
    return f"wrote {path} ({w}x{h}, {len(scene)} structures)"


def _render_each(inputs: list[str], checked: dict, jobs: int) -> None:
    """`render --jobs N`: every input a scene of its own, loaded and rendered in N worker processes."""
    from .batch import map_ordered
    from .io import stem_of
    from .progress import progress

    outputs: dict[Path, str] = {}
    for name in inputs:
        output = checked["output"] / f"{stem_of(Path(name))}.png"
        if output in outputs:
            raise ValueError(f"{outputs[output]} and {name} would both be written to {output}")
        outputs[output] = name
    tasks = [{**checked, "input": name, "output": output} for output, name in outputs.items()]
    for line in progress(map_ordered(_render_one, tasks, workers=jobs), desc="rendering", total=len(tasks)):
        print(line)


def _render_one(task: dict) -> str:
    """One input of `render --jobs`, in a worker process."""
    from .scene import Scene

    scene = Scene()
    try:
        scene.add(task["input"])
        return _save(scene, task["output"], task)
    except KeyError as e:  # a --gamma/--color/--opacity/--occlusion NAME this input does not have
        raise ValueError(f"{task['input']}: {e.args[0]}") from None
