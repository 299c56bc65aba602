"""Animations for slides and course pages: a turntable, a camera path through named views, or Γ keyframes per
structure (one moving from context to focus), rendered frame by frame by `render` (the renderer of the view and
of `save_png`) and written by the path's suffix: MP4 (H.264 through imageio-ffmpeg, whose wheel bundles
ffmpeg) or animated GIF or WebP (Pillow)."""

from __future__ import annotations

import itertools
import numbers
import os
from pathlib import Path

import numpy as np

from .progress import progress as progress_bar
from .rendering import render
from .scene import Camera, Scene, interpolate
from .stages import GAMMA_MAX, GAMMA_MIN
from .validation import number, pixels

SUFFIXES = (".mp4", ".gif", ".webp")
KINDS = ("turntable", "path", "still")
MAX_FRAMES = 100_000  # an hour at 24 fps
MAX_FPS = 240.0
# GIF and WebP are written from all their frames at once: this many pixels of frames in all (2 GB of RGB)
MAX_HELD_PIXELS = 700_000_000


def save_animation(
    scene: Scene,
    path,
    frames: int = 72,
    width: int = 800,
    height: int = 600,
    fps: float = 24,
    kind: str | None = None,
    views=None,
    gamma: dict | None = None,
    degrees: float = 360.0,
    progress: bool = True,
) -> Path:
    """Render an animation of `scene` and write it to `path`: MP4, GIF or WebP by its suffix.

    kind : how the camera moves —
        "turntable" (the default): `degrees` (a full turn) about the scene's up axis from the current camera,
            frames spaced so that the loop closes without a repeated frame;
        "path" (the default when `views` is given): through the named `views` in order (bookmarks of
            `scene.views` or anatomical views, ``["anterior", "left", "posterior"]``), easing in and out of each;
        "still" (the default when only `gamma` is given): the current camera.
    gamma : Γ keyframes per structure or group, ``{"liver": [(0, 0.0), (1, 5.0)]}``: (t, Γ) pairs with t the
        fraction of the animation in [0, 1], rising; Γ is interpolated linearly between them and held before the
        first and after the last (a structure moving from context to focus).
    frames, fps : how many frames, and how many a second (GIF stores frame times in hundredths of a second, so
        24 fps plays at 25; GIF and WebP merge a frame identical to the one before into it, keeping the time).
    progress : a progress bar once rendering takes more than a second.

    MP4 needs an even width and height (H.264 in yuv420p, what players take). The scene is left as it was:
    the frames are rendered from a copy of it (the same meshes and GPU buffers). Every argument is checked
    before the first frame is rendered; a ValueError names the one at fault. The file appears only once all of
    it is written. Returns the path written.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"save_animation needs a sline_widget.Scene, got {type(scene).__name__}")
    path, frames, width, height, fps = check_file(path, frames, width, height, fps)
    if kind is None:
        kind = "path" if views is not None else "still" if gamma is not None else "turntable"
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if kind == "path":
        if views is None or isinstance(views, str) or not hasattr(views, "__iter__"):
            raise ValueError(f"a camera path needs views=[names of views], got {views!r}")
        path_views = [scene.view(v) for v in views]
        if len(path_views) < 2:
            raise ValueError(f"a camera path needs at least two views, got {list(views)!r}")
    elif views is not None:
        raise ValueError(f"views={views!r} make a camera path: give kind='path' (or leave kind out), not {kind!r}")
    degrees = number(degrees, "degrees", -36000, 36000)
    keys = _keyframes(scene, gamma)

    copy = scene.copy()
    start = Camera(**scene.camera.state())
    writer = _writer(path, path.suffix.lower(), width, height, fps)
    next(writer)
    try:
        for i in progress_bar(range(frames), desc=f"animation {path.name}", total=frames, show=progress):
            along = i / (frames - 1) if frames > 1 else 0.0  # the path and the keyframes reach their ends
            if kind == "turntable":
                copy.camera.set(azimuth=start.azimuth + degrees * i / frames)
            elif kind == "path":
                copy.camera.set(**_on_path(path_views, along).state())
            for name, (ts, gs) in keys.items():
                copy[name].gamma = float(np.interp(along, ts, gs))
            writer.send(render(copy, width, height)[..., :3])
        writer.send(None)  # the end: the file is written and put in place
    finally:
        writer.close()
    return path


def check_file(path, frames, width, height, fps) -> tuple[Path, int, int, int, float]:
    """The file arguments of `save_animation`, checked (the command line checks them before loading)."""
    path = Path(path).expanduser()
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"{path}: an animation is written as MP4, GIF or WebP; give a path ending in {SUFFIXES}")
    if not path.parent.is_dir():
        raise ValueError(f"{path}: the folder {path.parent} does not exist")
    if isinstance(frames, bool) or not isinstance(frames, numbers.Integral) or not 1 <= int(frames) <= MAX_FRAMES:
        raise ValueError(f"frames must be a whole number in [1, {MAX_FRAMES}], got {frames!r}")
    frames = int(frames)
    width, height = pixels(width, "width"), pixels(height, "height")
    fps = number(fps, "fps", 0, MAX_FPS)
    if fps <= 0:
        raise ValueError(f"fps must be above 0, got {fps!r}")
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise ValueError(
            f"{path}: MP4 (H.264 in yuv420p) needs an even width and height, got {width}×{height}; "
            f"give {width + width % 2}×{height + height % 2}, or write a GIF or WebP"
        )
    if suffix != ".mp4" and frames * width * height > MAX_HELD_PIXELS:
        raise ValueError(
            f"{path}: {frames} frames of {width}×{height} are more than a {suffix[1:].upper()} is written from "
            f"({MAX_HELD_PIXELS / 1e6:.0f} M pixels in all); write an MP4, or fewer or smaller frames"
        )
    return path, frames, width, height, fps


def _on_path(cameras: list[Camera], along: float) -> Camera:
    """The camera a fraction `along` of the way through `cameras`, resting at each."""
    position = along * (len(cameras) - 1)
    k = min(int(position), len(cameras) - 2)
    u = position - k
    return interpolate(cameras[k], cameras[k + 1], u * u * (3 - 2 * u))


def _keyframes(scene: Scene, gamma) -> dict[str, tuple[list[float], list[float]]]:
    """{structure or group: (times, Γs)} from ``{name: [(t, Γ), ...]}``, each checked."""
    if gamma is None:
        return {}
    if not isinstance(gamma, dict):
        raise ValueError(f"gamma must be a dict {{structure or group: [(t, Γ), ...]}}, got {type(gamma).__name__}")
    keys = {}
    for name, pairs in gamma.items():
        if not isinstance(name, str) or name not in scene:
            more = " …" if len(scene) > 8 else ""
            raise ValueError(
                f"gamma keyframes for {name!r}: the scene has no structure or group of that name "
                f"(structures: {scene.names[:8]}{more})"
            )
        try:
            pairs = [tuple(p) for p in pairs]
        except TypeError:
            pairs = []
        if not pairs or any(len(p) != 2 for p in pairs):
            raise ValueError(f"gamma keyframes for {name!r} must be a list of (t, Γ) pairs, got {gamma[name]!r:.80}")
        ts = [number(t, f"a keyframe time of {name!r}", 0, 1) for t, _ in pairs]
        gs = [number(g, f"a keyframe Γ of {name!r}", GAMMA_MIN, GAMMA_MAX) for _, g in pairs]
        if any(b <= a for a, b in itertools.pairwise(ts)):
            raise ValueError(f"the keyframe times of {name!r} must rise, got {ts}")
        keys[name] = (ts, gs)
    return keys


def _writer(path: Path, suffix: str, width: int, height: int, fps: float):
    """A generator taking (height, width, 3) uint8 frames by `send`, then None: it writes them to a file beside
    `path` and moves it there, so a failed or interrupted animation leaves no half-written file (nor replaces
    the one that was there)."""
    partial = path.with_name(f".{path.stem}.partial{suffix}")
    try:
        if suffix == ".mp4":
            import imageio_ffmpeg

            ffmpeg = imageio_ffmpeg.write_frames(
                str(partial),
                (width, height),
                fps=fps,
                codec="libx264",
                pix_fmt_in="rgb24",
                pix_fmt_out="yuv420p",
                macro_block_size=1,  # the size as asked (it is even): no rescaling to blocks of 16
                ffmpeg_log_level="error",
                output_params=["-movflags", "+faststart"],  # the index first: plays while it loads on a web page
            )
            ffmpeg.send(None)
            try:
                frame = yield
                while frame is not None:
                    ffmpeg.send(np.ascontiguousarray(frame))
                    frame = yield
            finally:
                ffmpeg.close()
        else:
            from PIL import Image

            images = []
            frame = yield
            while frame is not None:
                images.append(Image.fromarray(frame))
                frame = yield
            extra = {"quality": 90, "method": 4} if suffix == ".webp" else {"optimize": False}
            images[0].save(
                partial,
                save_all=True,
                append_images=images[1:],
                duration=round(1000 / fps),
                loop=0,
                **extra,
            )
        os.replace(partial, path)
        yield
    finally:
        partial.unlink(missing_ok=True)
