"""SlineWidget: a `Scene` live in a notebook (anywidget). Traits and message handlers only; the math is in
scene.py and rendering/.

When which frame is drawn is streaming.py's (jupyter_rfb's scheme: small JPEG frames while the user drags, a
lossless PNG `settle_delay` seconds after, at most `max_unacked` frames unacknowledged). Front-end input only
moves the `Scene`. Frames travel in the `frame` trait (raw bytes in the comm's buffers), so a reload or a second
view shows the last one at once.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import math
import numbers
import time
from pathlib import Path

import anywidget
import traitlets

from .annotations import PlacedLabel, annotate
from .annotations import draw as draw_labels
from .annotations import layout as layout_labels
from .export import encode_jpeg, encode_png
from .frame_stats import FrameStats
from .offline import QUALITY, check_ring_state, render_ring, ring_bytes, ring_html
from .picking import PickImage
from .rendering import detail
from .rendering.context import gl_info
from .rendering.renderer import Superseded, get_renderer
from .scene import ANATOMICAL_VIEWS, Camera, Label, Scene, Structure, interpolate
from .stages import GAMMA_MAX, GAMMA_MIN, STAGE_NAMES
from .streaming import FrameBudget, Stream
from .validation import MAX_EXPORT_PIXELS, MAX_STREAM_PIXELS, MAX_VIEW_SIZE, number, pixels

STYLE_FIELDS = tuple(f for f in Structure._checked_fields if f != "group")  # what the panel may set

_STATIC = Path(__file__).parent / "static"

# Every custom message carries one of these as its "type" (the same list is in js/protocol.js).
# front end → kernel: orbit, zoom, pan, fit, camera, view, style, resize, ack, export, pick, hover, and batch (several
# of these as `parts`); kernel → front end: export, pick, hover, error.
MESSAGES = (
    "orbit",
    "zoom",
    "pan",
    "fit",
    "camera",
    "view",
    "style",
    "resize",
    "ack",
    "export",
    "pick",
    "hover",
    "batch",
    "error",
)
# faces drawn per streamed frame on a CPU renderer (`interactive_faces`): in the half-size streamed frames of a
# 512² view, copies of 40k faces in all look like those of 60k (cortex, protease) and draw a fifth to a third faster
SOFTWARE_INTERACTIVE_FACES = 40_000
# a move to a named view: this long, a step every TRANSITION_STEP_S (a few streamed frames on llvmpipe), eased
TRANSITION_S = 0.4
TRANSITION_STEP_S = 1 / 15


# the accepted range of each numeric setting (max_unacked ≤ 0 would hold every frame back for good)
SETTING_RANGES = {
    "pixel_ratio": (0.25, 8),
    "max_unacked": (1, 64),
    "jpeg_quality": (1, 100),
    "interactive_scale": (0.05, 1),
    "interactive_fps": (0, 240),
    "settle_delay": (0, 60),
    "export_scale": (0.1, 16),
}


def _message(e: Exception) -> str:
    return str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e) or type(e).__name__


def _running_loop():
    try:
        return asyncio.get_running_loop()
    except RuntimeError:
        return None


class SlineWidget(anywidget.AnyWidget):
    """Shows a `Scene`: orbit, zoom and pan it, set each structure's Γ, colour, opacity and visibility in the
    side panel, go to an anatomical view or a bookmark of `scene.views` with its button (or `show_view`),
    export a PNG. Changes made in Python (``w.scene["x"].gamma = 3``, camera calls) show at once.

    >>> w = SlineWidget(sw.examples.protease(), width=640, height=480); w
    """

    _esm = _STATIC / "widget.js"
    _css = _STATIC / "widget.css"

    width = traitlets.Int(
        640,
        help=(
            "int: width of the view in CSS pixels (default 640); the corner handle sets it. A narrower cell shows the "
            "view narrower, and frames are rendered at the size shown times `pixel_ratio`."
        ),
    ).tag(sync=True)
    height = traitlets.Int(480, help="int: height of the view in CSS pixels (default 480).").tag(sync=True)
    pixel_ratio = traitlets.Float(
        1.0,
        help=(
            "float: the browser's devicePixelRatio, reported by the front end (default 1.0), in [0.25, 8]. Frames are "
            "the size shown times this, but at most `MAX_STREAM_PIXELS` (4096² = 16.8 M pixels): a larger one is "
            "drawn at that many pixels and the browser scales it up."
        ),
    ).tag(sync=True)
    structures: traitlets.List = traitlets.List(
        help=(
            "list of dict: {name, gamma, color, line_color, opacity, visible, group, kind} per structure, in scene "
            "order; assigning a list with changed values sets them in the scene."
        )
    ).tag(sync=True)
    camera = traitlets.Dict(
        help=(
            "dict: the orbit camera, as `Camera.state()` (target, azimuth, elevation, distance, fov, orthographic, "
            "up); assigning sets the scene's camera, all-or-nothing."
        )
    ).tag(sync=True)
    stage_names = traitlets.Tuple(
        STAGE_NAMES, help=("tuple of str: the labels of the Γ slider at 0, 1, 2, 3 and 4 (constant).")
    ).tag(sync=True)
    view_names = traitlets.List(
        traitlets.Unicode(), help="list of str: the scene's camera bookmarks (`scene.views`), a panel button each."
    ).tag(sync=True)
    anatomical_views = traitlets.Tuple(
        ANATOMICAL_VIEWS, help="tuple of str: the anatomical views the panel has buttons for (constant)."
    ).tag(sync=True)
    panel = traitlets.Bool(True, help="bool: show the side panel of structures (default True).").tag(sync=True)
    frame = traitlets.Bytes(
        b"", help=("bytes: the last frame (PNG or JPEG), kept so a reload or a second view shows it at once.")
    ).tag(sync=True)
    frame_format = traitlets.Unicode(
        "png", help=("str: the encoding of `frame`, 'png' (lossless) or 'jpeg' (while interacting).")
    ).tag(sync=True)
    frame_seq = traitlets.Int(
        0, help=("int: bumped with every frame (identical bytes are not re-sent by traitlets).")
    ).tag(sync=True)
    frame_info = traitlets.Dict(
        help=(
            "dict: about `frame`: seq, width, height, format, render_ms, encode_ms, faces (drawn, after any level of "
            "detail), sent_at (epoch ms), and `input` — the newest front-end input {view, id} the frame shows (the "
            "front end measures latency from it)."
        )
    ).tag(sync=True)
    error = traitlets.Unicode(
        "",
        help=(
            "str: the last problem (rejected input from the front end, a failed render), shown over the view; cleared "
            "by the next frame. Empty when all is well."
        ),
    ).tag(sync=True)
    jpeg_quality = traitlets.Int(
        80, help=("int: JPEG quality of the frames streamed while interacting (default 80).")
    ).tag(sync=True)
    interactive_scale = traitlets.Float(
        0.5,
        help=(
            "float: size of the frames streamed while interacting, relative to the full frame (default 0.5: on a CPU "
            "renderer the smaller frames come faster and travel lighter; the PNG after the drag is full size)."
        ),
    ).tag(sync=True)
    interactive_fps = traitlets.Float(
        15.0,
        help=(
            "float: frames per second to aim for while interacting (default 15, VTK's desired update rate). Where the "
            "streamed frames take longer than 1/interactive_fps to render and encode, the next ones are drawn smaller, "
            "in steps of √2 in pixels down to half of `interactive_scale` across, with `interactive_faces` cut by as "
            "much, and larger again when they take well under it; 0 keeps them at `interactive_scale`. The lossless "
            "frame after the drag is always full size."
        ),
    ).tag(sync=True)
    interactive_faces = traitlets.Int(
        None,
        allow_none=True,
        help=(
            "int or None: while interacting, draw from decimated copies of the meshes when the shown structures have "
            "more faces than this in all (level of detail, as VTK's LOD actors do; the PNG after the drag uses the "
            "full meshes). 0 never decimates; None (default) means 40,000 on a CPU renderer such as llvmpipe, whose "
            "cost grows with the faces, and no limit on a GPU."
        ),
    ).tag(sync=True)
    settle_delay = traitlets.Float(
        0.3, help=("float: seconds after the last interaction at which the lossless PNG is rendered (default 0.3).")
    ).tag(sync=True)
    max_unacked = traitlets.Int(
        2, help=("int: frames sent and not yet acknowledged by a view before the kernel waits (default 2).")
    ).tag(sync=True)
    export_scale = traitlets.Float(
        2.0,
        help=("float: the panel's Export PNG button renders the view's device-pixel size times this (default 2.0)."),
    ).tag(sync=True)
    selected = traitlets.Unicode(
        None,
        allow_none=True,
        help=(
            "str or None: the structure selected by a click in the view (or on its name in the panel), its panel row "
            "highlighted; None when nothing is (a click on empty space). Set it to a structure's name to select one."
        ),
    ).tag(sync=True)
    quiz = traitlets.Bool(
        False,
        help=(
            "bool: quiz mode, for teaching (default False; the panel's Quiz button): the labels, the hover names and "
            "the panel's names are hidden, and a click on a structure reveals its name (its label in the view and a "
            "name card). Turning it on clears `selected`."
        ),
    ).tag(sync=True)

    offline = traitlets.Dict(
        help=(
            "dict: the offline views `keep_offline` rendered ({} for none): {format, width, height, azimuths, "
            "elevations, camera, frames}, WebP frames row by row of elevation. Saved with the notebook's widget "
            "state; when no kernel answers, a drag in the view turns through them."
        )
    ).tag(sync=True)

    def __init__(self, scene: Scene | None = None, **kwargs):
        if scene is not None and not isinstance(scene, Scene):
            raise ValueError(f"SlineWidget needs a sline_widget.Scene, got {type(scene).__name__}")
        selected = kwargs.pop("selected", None)  # checked against the scene, which is not there yet
        super().__init__(**kwargs)
        self._scene = scene if scene is not None else Scene()
        # picking (`_msg_pick`): the id image of the frame shown last and its seq, the frame before its labels
        # (drawn again without a render when only they change), where its labels went, picks waiting for a frame
        self._pick: PickImage | None = None
        self._pick_seq = -1
        self._raw = None
        self._placed: list[PlacedLabel] = []
        self._pending_picks: list[dict] = []
        self._shown: tuple[int, int] | None = None  # CSS size the view shows, when the front end has said
        self._waiting_since: float | None = None  # arrival of the oldest input no frame shows yet
        self._input: dict | None = None  # newest applied front-end input: {view, id}
        self._syncing = False
        self._holding = False  # while a front-end message is applied: one frame for all it changes
        self._unsynced: set[str] = set()  # what that message changed, synced to the traits once at its end
        self._stepping = False  # while a transition between views moves the camera
        self._budget = FrameBudget()  # the streamed frames' size, fitted to interactive_fps
        self._last_streamed: tuple | None = None  # (width, height, max_faces) of the frame streamed last
        self._state_version = 0  # counts the scene's changes: a warm-up (`_warm`) is drawn once per state
        self._warmed: tuple | None = None  # (state version, width, height, max_faces) warmed last
        # made on the kernel's main thread and loop: the scene, the GL context and the comm sends belong there
        self._stream = Stream(
            draw=lambda lossless: self._render(lossless=lossless),
            draw_steps=lambda: get_renderer().frame_steps(self._scene, *self._stream_size(self.pixel_ratio), samples=4),
            publish=lambda image, t0: self._publish(image, True, t0, time.perf_counter()),
            last_seq=lambda: self.frame_seq,
            lossy=lambda: self.frame_format != "png",
            settings=lambda: (self.settle_delay, self.max_unacked),
            waited=self._waited,
            failed=self._failed,
            loop=_running_loop(),
            superseded=Superseded,
            warm=self._warm,
        )
        self.reset_stats()
        self._scene.observe(self._on_scene_change)
        self.on_msg(self._on_msg)
        self.observe(self._on_size, names=["width", "height"])
        self._sync_state()
        self._stream.draw(True)
        self._stream.warm_soon()  # the first drag of a widget just shown starts warm too
        self.selected = selected

    @property
    def scene(self) -> Scene:
        return self._scene

    # -- Python side ---------------------------------------------------------------------------------------
    def _on_scene_change(self, scene, obj, what):
        if what == "labels":  # drawn over the frame: no render
            self._relabel()
            return
        if what == "structures" and self.selected is not None and self.selected not in scene.names:
            self.selected = None  # removed
        if obj is scene.camera and not self._stepping:
            self._stream.stop_playing()  # the camera was taken hold of: a transition under way stops
        if not self._syncing:
            # a camera move (every pointer event of a drag) needs only the camera trait
            part = "camera" if obj is scene.camera else "structures"
            if self._holding:  # an orbit sets azimuth and elevation: one trait update, not two, per message
                self._unsynced.add(part)
            else:
                self._sync_state(structures=part == "structures")
        self._stream.dirty = True
        self._state_version += 1
        if not self._holding:
            self._stream.schedule()

    def _waited(self):
        self._stats.waits += 1

    def _failed(self, message: str):
        self.error = message

    def _sync_state(self, structures: bool = True):
        self._syncing = True
        try:
            with self.hold_sync():
                if structures:
                    self.structures = [s.style() for s in self._scene]
                    self.view_names = list(self._scene.views)
                self.camera = self._scene.camera.state()
        finally:
            self._syncing = False

    @traitlets.validate("width", "height")
    def _valid_size(self, proposal):
        value = proposal["value"]
        if not 1 <= value <= MAX_VIEW_SIZE:
            raise traitlets.TraitError(f"{proposal['trait'].name} {value} is out of range 1–{MAX_VIEW_SIZE} pixels")
        return value

    def _on_size(self, change):
        self._shown = None  # until the view reports the size it shows now
        self._stream.dirty = True
        self._stream.schedule()

    @traitlets.validate("camera")
    def _valid_camera(self, proposal):
        if not self._syncing:
            try:
                Camera().set(**self._scene.camera.state()).set(**proposal["value"])
            except (TypeError, ValueError) as e:
                raise traitlets.TraitError(str(e)) from None
        return proposal["value"]

    @traitlets.observe("camera")
    def _camera_set(self, change):
        if not self._syncing:
            self._scene.camera.set(**change["new"])
            self._sync_state()  # normalised values (azimuth mod 360, clamped elevation)

    @traitlets.validate(
        "pixel_ratio",
        "max_unacked",
        "jpeg_quality",
        "interactive_scale",
        "interactive_fps",
        "settle_delay",
        "export_scale",
    )
    def _valid_setting(self, proposal):
        # a front end may set any synced trait: a value the frames cannot be made with is refused here
        name = proposal["trait"].name
        lo, hi = SETTING_RANGES[name]
        try:
            value = number(proposal["value"], name, lo, hi)
        except ValueError as e:
            raise traitlets.TraitError(str(e)) from None
        return proposal["value"] if name in ("max_unacked", "jpeg_quality") else value

    @traitlets.validate("interactive_faces")
    def _valid_interactive_faces(self, proposal):
        n = proposal["value"]
        if n is not None and n < 0:
            raise traitlets.TraitError(
                f"interactive_faces must be None (automatic), 0 (never decimate) or a number of faces, got {n}"
            )
        return n

    @traitlets.validate("structures")
    def _valid_structures(self, proposal):
        if not self._syncing:
            try:
                for name, field, value in self._style_changes(proposal["value"]):
                    if field == "gamma":  # as in a style message: Γ past [0, 5] from a front end is an error
                        number(value, f"Γ of {name!r}", GAMMA_MIN, GAMMA_MAX)
                    target = self._scene[name]
                    for s in [target] if isinstance(target, Structure) else target.members:
                        getattr(Structure, "_check_" + field)(s, value)
            except (KeyError, TypeError, ValueError) as e:
                raise traitlets.TraitError(_message(e)) from None
        return proposal["value"]

    @traitlets.observe("structures")
    def _structures_set(self, change):
        if not self._syncing:

            def apply():
                for n, f, v in self._style_changes(change["new"]):
                    setattr(self._scene[n], f, v)

            self._batch(apply)

    def _style_changes(self, styles):
        if not isinstance(styles, list) or not all(isinstance(d, dict) and "name" in d for d in styles):
            raise ValueError("structures must be a list of dicts, each with a 'name'")
        for d in styles:
            s = self._scene[d["name"]]
            current = s.style()
            for field in STYLE_FIELDS:
                if field in d and d[field] != current.get(field):
                    yield d["name"], field, d[field]

    def _batch(self, apply):
        """Apply several scene changes with one trait sync (a group of 80 structures is one message)."""
        self._syncing = True
        try:
            apply()
        finally:
            self._syncing = False
            self._sync_state()

    # -- messages from the front end -------------------------------------------------------------------------
    def _on_msg(self, _widget, content, buffers):
        if self._stream.call_home(self._on_msg, _widget, content, buffers):
            return
        self._stats.messages += 1
        try:
            self._handle(content)
        finally:
            if self._unsynced:
                self._sync_state(structures="structures" in self._unsynced)
                self._unsynced.clear()
        if self._stream.dirty:
            self._stream.changed()  # drops the lossless frame now, not at the next tick: a step may come first

    def _handle(self, content):
        kind = content.get("type") if isinstance(content, dict) else None
        handler = getattr(self, f"_msg_{kind}", None) if kind in MESSAGES else None
        holding, self._holding = self._holding, True  # a batch's parts are held by the batch
        try:
            if handler is None:
                raise ValueError(f"{kind!r} is not a message the kernel takes")
            handler(content)
        except Exception as e:  # bad input (or a failed export): say so in the view, keep going
            self.error = f"rejected {kind or 'message'}: {_message(e)}"
            self._reply(content, {"type": "error", "request": kind, "message": self.error})
            return
        finally:
            self._holding = holding
        if kind in ("orbit", "zoom", "pan", "fit", "camera", "style"):
            self._input = {"view": content.get("view"), "id": content.get("id")}
            if self._waiting_since is None:
                self._waiting_since = time.monotonic()
            self._stats.input(content.get("sent_at"))
            if content.get("interacting"):
                self._stream.interacting()

    def _reply(self, request, content, buffers=None):
        if isinstance(request, dict):
            content = {"id": request.get("id"), "view": request.get("view"), **content}
        self.send(content, buffers)

    def _msg_batch(self, c):
        # what one animation frame of a view gathered (camera moves, acknowledgements), in order: each message
        # to the kernel makes it publish busy and idle, which JupyterLab answers on the browser's main thread
        parts = c.get("parts")
        bad = (
            [parts]
            if not isinstance(parts, list)
            else [p for p in parts if not isinstance(p, dict) or p.get("type") == "batch"]
        )
        if bad:
            raise ValueError(
                f"batch parts must be a list of messages; {bad[0]!r} is not a message the kernel takes in a batch"
            )
        for part in parts:
            self._handle({**part, "id": c.get("id"), "view": c.get("view")})

    def _msg_orbit(self, c):
        self._scene.camera.orbit(
            number(c.get("d_azimuth", 0), "orbit d_azimuth", -3600, 3600),
            number(c.get("d_elevation", 0), "orbit d_elevation", -3600, 3600),
        )

    def _msg_zoom(self, c):
        self._scene.camera.zoom(number(c.get("factor"), "zoom factor", 1e-3, 1e3))

    def _msg_pan(self, c):
        # dx, dy: fractions of the view's height, x right and y down, as the pointer moved
        dx, dy = (number(c.get(k, 0), f"pan {k}", -100, 100) for k in ("dx", "dy"))
        self._scene.camera.pan(dx, dy)

    def _msg_fit(self, c):
        self._scene.camera.fit(self._scene)

    def _msg_camera(self, c):
        state = c.get("camera")
        if not isinstance(state, dict):
            raise ValueError(f"camera must be an object of camera fields, got {state!r}")
        self._scene.camera.set(**state)

    def _msg_view(self, c):
        self.show_view(c.get("name"))

    def _msg_style(self, c):
        name, field, value = c.get("name"), c.get("field"), c.get("value")
        if not isinstance(name, str) or name not in self._scene:
            raise ValueError(f"unknown structure or group {name!r}")
        if field not in STYLE_FIELDS:
            raise ValueError(f"style field must be one of {', '.join(STYLE_FIELDS)}, got {field!r}")
        if field == "gamma":  # the scene clamps Γ; input from the front end outside [0, 5] is an error
            value = number(value, f"Γ of {name!r}", GAMMA_MIN, GAMMA_MAX)
        if field in ("opacity", "halo", "occlusion"):
            value = number(value, f"{field} of {name!r}", 0, 1)
        target = self._scene[name]
        self._batch(lambda: setattr(target, field, value))

    def _msg_resize(self, c):
        w = round(number(c.get("width"), "view width", 1, MAX_VIEW_SIZE))
        h = round(number(c.get("height"), "view height", 1, MAX_VIEW_SIZE))
        ratio = number(c.get("pixel_ratio", 1.0), "pixel_ratio", *SETTING_RANGES["pixel_ratio"])
        before = (self._render_size(self.pixel_ratio), self.pixel_ratio)
        self._shown = (w, h)
        self.pixel_ratio = ratio
        if (self._render_size(ratio), ratio) != before:
            self._stream.dirty = True

    def _msg_ack(self, c):
        round_trip = self._stream.acknowledged(c.get("seq"))
        if round_trip is not None:
            self._stats.ack(c, round_trip)

    def _msg_export(self, c):
        scale = number(c.get("scale", self.export_scale), "export scale", *SETTING_RANGES["export_scale"])
        w, h = self._render_size(scale * self.pixel_ratio)
        if w * h > MAX_EXPORT_PIXELS:
            raise ValueError(
                f"an export of {w}×{h} pixels is past the panel's limit of "
                f"{MAX_EXPORT_PIXELS / 1e6:.0f} M pixels; lower export_scale or call "
                f"save_png(path, width, height) from Python"
            )
        img = annotate(self._scene, get_renderer().frame(self._scene, w, h), labels=self._frame_labels())
        self._reply(
            c,
            {"type": "export", "filename": "sline-widget.png", "width": w, "height": h},
            [encode_png(img, level=6, scene=self._scene)],
        )

    # -- picking, labels and the quiz ----------------------------------------------------------------------------
    # A click (`pick`) or a resting pointer (`hover`) is answered from the structure-id image kept with the frame
    # the view shows (`_pick`, drawn with every lossless frame and every frame with labels), never by a render.
    # x and y are fractions of the view's width and height; `seq`, the frame the view shows. A click on a frame
    # that has no id image (a streamed one, just after a drag) is answered by the lossless frame that follows.
    @traitlets.validate("selected")
    def _valid_selected(self, proposal):
        name = proposal["value"]
        if name is not None and name not in self._scene.names:
            more = " …" if len(self._scene) > 8 else ""
            raise traitlets.TraitError(
                f"selected must be None or a structure of the scene, got {name!r} "
                f"(its structures: {self._scene.names[:8]}{more})"
            )
        return name

    @traitlets.observe("selected", "quiz")
    def _selection_changed(self, change):
        if change["name"] == "quiz" and change["new"] and self.selected is not None:
            self.selected = None  # a quiz starts with nothing revealed (this observer runs again for it)
            return
        if self.quiz or change["name"] == "quiz":  # the revealed label, or all labels back
            self._relabel()

    def _frame_labels(self) -> list[Label]:
        """The labels the view draws: the scene's; in quiz mode only that of the selected structure (its own
        label, or its name)."""
        if not self.quiz:
            return list(self._scene.labels.values())
        if self.selected is None:
            return []
        return [self._scene.labels.get(self.selected) or Label(self.selected, self.selected)]

    def _frame_due(self) -> bool:
        """Whether a lossless frame is on its way (the view shows a streamed one, or the state changed)."""
        return self._stream.dirty or self._stream.still is not None or self.frame_format != "png"

    @staticmethod
    def _point(c) -> tuple[float, float]:
        return number(c.get("x"), f"{c.get('type')} x", 0, 1), number(c.get("y"), f"{c.get('type')} y", 0, 1)

    def _picked_at(self, c) -> str | None:
        x, y = self._point(c)
        if self._pick is None:
            return None
        w, h = self.frame_info.get("width", 1), self.frame_info.get("height", 1)
        for p in self._placed:  # a label's text picks its structure
            x0, y0, x1, y1 = p.box
            if x0 <= x * w <= x1 and y0 <= y * h <= y1:
                return p.name
        return self._pick.at_fraction(x, y)

    def _msg_pick(self, c):
        self._point(c)
        if self._pick is None or (c.get("seq") != self._pick_seq and self._frame_due()):
            self._pending_picks.append(c)  # answered from the lossless frame on its way
            return
        self._answer_pick(c)

    def _answer_pick(self, c):
        name = self._picked_at(c)
        if name not in self._scene.names:  # removed since the frame was drawn
            name = None
        self.selected = name
        self._reply(c, {"type": "pick", "name": name})

    def _msg_hover(self, c):
        fresh = c.get("seq") == self._pick_seq
        name = self._picked_at(c) if fresh and not self.quiz else None
        self._reply(c, {"type": "hover", "name": name, "x": c.get("x"), "y": c.get("y")})

    def _relabel(self) -> None:
        """Draw the labels anew over the lossless frame shown (no render); if a newer frame is on its way, it
        draws them."""
        if self._raw is None or self._frame_due():
            return
        t = time.perf_counter()
        if self._send_frame(self._raw, self._pick, True, t, t, 0.0):
            self._stream.sent()

    # -- views -----------------------------------------------------------------------------------------------
    def show_view(self, name: str, duration: float = TRANSITION_S) -> None:
        """Move the camera to a named view of the scene (a bookmark in `scene.views` or an anatomical view, see
        `Scene.view`) in a smooth transition of `duration` seconds, streamed as a drag is; 0 jumps there.
        Any other camera move stops it. Raises ValueError for a name the scene has no view for."""
        duration = number(duration, "duration", 0, 10)
        start, end = Camera(**self._scene.camera.state()), self._scene.view(name)
        if start.up != end.up:  # their angles do not mix (`interpolate`): no way between them to show
            duration = 0.0

        def step(t):
            eased = t * t * (3 - 2 * t)  # smoothstep: leaves and arrives at rest
            camera = end if t >= 1 else interpolate(start, end, eased)
            self._stepping = True
            try:
                self._scene.camera.set(**camera.state())
            finally:
                self._stepping = False

        self._stream.play(step, duration, TRANSITION_STEP_S)

    # -- frames ----------------------------------------------------------------------------------------------
    def _interactive_faces(self) -> tuple[int | None, int | None]:
        """(the face budget of a streamed frame at interactive_scale, that of the next one, cut as its pixels are
        by `FrameBudget`: faces per pixel stay as `interactive_faces` gives them); None for no limit."""
        if self.interactive_faces is None:
            budget = SOFTWARE_INTERACTIVE_FACES if gl_info()["software"] else None
        else:
            budget = self.interactive_faces if self.interactive_faces > 0 else None
        if budget is None:
            return None, None
        return budget, max(round(budget * self._budget.fraction(self.interactive_fps)), 1)

    def _interactive_max_faces(self) -> int | None:
        """The face budget the next streamed frame draws with: the cut one once its copies are made (in the
        background), those of the full one until then; None (the full meshes) until those are."""
        budget, cut = self._interactive_faces()
        if budget is None or cut is None:
            return None
        if detail.prepare(self._scene, cut):
            return cut
        return budget if cut != budget and detail.prepare(self._scene, budget) else None

    def _render_size(self, scale: float = 1.0) -> tuple[int, int]:
        w, h = self._shown or (self.width, self.height)
        return max(1, round(w * scale)), max(1, round(h * scale))

    def _stream_size(self, scale: float) -> tuple[int, int]:
        """The size of a streamed frame: the view's times `scale`, within `MAX_STREAM_PIXELS`."""
        w, h = self._render_size(scale)
        if w * h > MAX_STREAM_PIXELS:
            w, h = self._render_size(scale * (MAX_STREAM_PIXELS / (w * h)) ** 0.5)
        return min(w, MAX_STREAM_PIXELS // h), h

    def _streamed(self) -> tuple[int, int, int | None]:
        """Width, height and face budget of the next frame streamed while the user drags."""
        w, h = self._stream_size(self.pixel_ratio * self._budget.scale(self.interactive_scale, self.interactive_fps))
        return w, h, self._interactive_max_faces()

    def _render(self, lossless: bool = True) -> bool:
        t0, cpu0 = time.perf_counter(), time.process_time() * 1e3 - detail.busy_ms()
        w, h, max_faces = (*self._stream_size(self.pixel_ratio), None) if lossless else self._streamed()
        try:
            # streamed frames skip multisampling: a third faster, and the PNG follows within settle_delay
            img = get_renderer().frame(self._scene, w, h, samples=4 if lossless else 1, max_faces=max_faces)
        except Exception as e:  # keep the kernel and the view alive; say what went wrong in the view
            self.error = f"render failed: {type(e).__name__}: {e}"
            return False
        sent = self._publish(img, lossless, t0, time.perf_counter())
        if sent and not lossless:
            # of CPU, the frame's own: not the copies for the level of detail made meanwhile in the background;
            # a frame drawn from other copies than its size's (those still being made), or the first from its
            # copies at its size (their buffers uploaded, their outline found), tells nothing of what its size costs
            cpu_ms = time.process_time() * 1e3 - detail.busy_ms() - cpu0
            drawn, self._last_streamed = self._last_streamed, (w, h, max_faces)
            own = max_faces == self._interactive_faces()[1] and drawn == self._last_streamed
            self._budget.rendered((time.perf_counter() - t0) * 1e3, self.interactive_fps, cpu_ms if own else math.nan)
        return sent

    def _warm(self) -> bool:
        """The frame a drag would stream first, drawn unseen while the user looks at the lossless one (`Stream`'s
        warm-up): llvmpipe compiles a shader variant at its first draw, and the first frame from decimated
        copies uploads their buffers, so the HuBMAP liver's first streamed frame took 165 ms against 103 warmed
        (benchmarks/warm_up.py). Once per state and size; False until the copies of its size are made."""
        w, h, max_faces = self._streamed()
        if max_faces != self._interactive_faces()[1]:  # drawn from other copies meanwhile, as `_render` tells
            return False
        key = (self._state_version, w, h, max_faces)
        if key != self._warmed:
            self._warmed = key
            with contextlib.suppress(Exception):  # the streamed frame itself will say what is wrong
                get_renderer().frame(self._scene, w, h, samples=1, max_faces=max_faces)
        return True

    def _publish(self, img, lossless: bool, t0: float, t1: float) -> bool:
        """Encode a frame rendered from t0 to t1 and put it in the traits (one comm message), with its
        structure-id image (a lossless frame, or one with labels to place) and its labels."""
        if lossless:
            # start the decimated copies for the next drag now, while the user looks at the picture, so
            # its first frames need not draw the full meshes (a no-op once they are made)
            self._interactive_max_faces()
        pick, failed, t = None, "", time.perf_counter()
        if lossless or self._frame_labels():
            try:
                h, w = img.shape[:2]
                meshes = {} if lossless else get_renderer().detail  # what the frame drew
                pick = PickImage(get_renderer().ids(self._scene, w, h, meshes), tuple(self._scene.names))
            except Exception as e:  # the frame still goes, without picking or labels
                failed = f"picking failed: {type(e).__name__}: {e}"
        sent = self._send_frame(img, pick, lossless, t0, t1, (time.perf_counter() - t) * 1e3)
        if failed:
            self.error = failed
        if sent and lossless:
            waiting, self._pending_picks = self._pending_picks, []
            for c in waiting:
                self._answer_pick(c)
        return sent

    def _send_frame(self, img, pick, lossless: bool, t0: float, t1: float, pick_ms: float) -> bool:
        labels = self._frame_labels() if pick is not None else []
        try:
            placed = layout_labels(self._scene, pick, img.shape[1], img.shape[0], labels) if labels else []
            shown = draw_labels(img, placed, self._scene.background)
            data = encode_png(shown) if lossless else encode_jpeg(shown, self.jpeg_quality)
        except Exception as e:
            self.error = f"render failed: {type(e).__name__}: {e}"
            return False
        t2 = time.perf_counter()
        drawn = {} if lossless else get_renderer().detail
        faces = sum(len(drawn.get(s.name, s.mesh).faces) for s in self._scene if s.visible)
        fmt = "png" if lossless else "jpeg"
        waited = None if self._waiting_since is None else (time.monotonic() - self._waiting_since) * 1e3
        h, w = img.shape[:2]
        self._stats.frame(
            (t1 - t0) * 1e3, (t2 - t1) * 1e3, len(data), None if lossless else faces, waited, None if lossless else w
        )
        self._waiting_since = None
        with self.hold_sync():
            self.frame_format = fmt
            self.frame = data
            self.frame_seq += 1
            self.frame_info = {
                "seq": self.frame_seq,
                "width": w,
                "height": h,
                "format": fmt,
                "render_ms": round((t1 - t0) * 1e3, 2),
                "encode_ms": round((t2 - t1) * 1e3, 2),
                "pick_ms": round(pick_ms, 2),
                "faces": faces,
                "input": self._input,
                "sent_at": time.time() * 1e3,
            }
            self.error = ""
        self._raw = img if lossless else None
        self._placed = placed
        if pick is not None:
            self._pick, self._pick_seq = pick, self.frame_seq
        return True

    # -- statistics --------------------------------------------------------------------------------------------
    def reset_stats(self) -> None:
        """Start the frame statistics of `stats` afresh (before a measured interaction)."""
        self._stats = FrameStats()

    @property
    def stats(self) -> dict:
        """Frame statistics since the widget was made or `reset_stats`.

        frames, acked : frames rendered and sent, and acknowledged by a view
        inputs : front-end inputs applied (a burst of them is answered by one frame)
        messages : messages from the front end (a view sends one per frame while dragging, when the frame
            arrives: the moves gathered meanwhile and the acknowledgements of the frames shown since)
        waits : times the kernel held a frame back because `max_unacked` frames were in flight
        latency_ms : median (and latency_p90_ms) over the pointer (or wheel) events from one to the display of
            the first frame showing it, measured in the browser; oldest_latency_ms : the median over frames of
            that of the oldest event each answers (the events a view merges into one message wait longest)
        fps : frames shown per second while interacting (JPEG frames, from the browser's display times)
        render_ms, encode_ms, frame_kb : medians per frame; round_trip_ms : frame sent → acknowledged (while
            dragging, about two frames: an acknowledgement goes with the moves sent when the next frame arrives)
        streamed_faces : median faces drawn per frame streamed while interacting (after level of detail)
        streamed_width : median width in pixels of the frames streamed while interacting (`interactive_fps`)
        input_ms : median time from an input leaving the browser to its handling in the kernel (it waits
            while the kernel renders)
        kernel_ms : median time from the handling of an input to the frame that answers it leaving the kernel
        transit_ms : frame sent by the kernel → arrived in the browser; display_ms : arrived → shown
        """
        return self._stats.summary(len(self._stream.in_flight))

    # -- figures ---------------------------------------------------------------------------------------------
    def save_png(
        self, path, width: int | None = None, height: int | None = None, scale: float = 1.0, transparent: bool = False
    ) -> Path:
        """Export what the view shows, at any size: by default the view's size times `scale`; with only
        `width` or `height` the other follows the view's aspect ratio; with the scene's labels (also in quiz
        mode). Returns the path written."""
        from .export import save_png

        scale = number(scale, "scale", 1e-3, 1e3)
        width = None if width is None else pixels(width, "width")
        height = None if height is None else pixels(height, "height")
        vw, vh = self._render_size()
        if width and height:
            w, h = width, height
        elif width:
            w, h = width, max(1, round(width * vh / vw))
        elif height:
            w, h = max(1, round(height * vw / vh)), height
        else:
            w, h = max(1, round(vw * scale)), max(1, round(vh * scale))
        return save_png(self._scene, path, pixels(w, "width"), pixels(h, "height"), transparent=transparent)

    # -- offline views ---------------------------------------------------------------------------------------
    def keep_offline(
        self,
        azimuths: int | bool = 24,
        elevations: int = 3,
        elevation_step: float = 20.0,
        width: int | None = None,
        height: int | None = None,
        quality: int = QUALITY,
        progress: bool = True,
    ) -> SlineWidget:
        """Render a ring of views around the current camera into the `offline` trait, so that the view still
        turns when no kernel answers: after the kernel is shut down, in a notebook saved with its widget state,
        or in the HTML of nbconvert. `azimuths` views round the turn at `elevations` rows `elevation_step`
        degrees apart about the current elevation, rendered by the view's renderer at `width` × `height` (the
        view's size by default) and kept as WebP of `quality`. A drag then shows the nearest.

        The views are a snapshot: call it again after changing the scene. ``keep_offline(False)`` (or
        ``azimuths=0``) drops them. 24 × 3 views of 512² take 1.0–1.6 MB (`offline_bytes`); the notebook holds
        them base64, a third more, in its widget state where that is saved and in the HTML that each output
        shown after this call carries for pages without a widget manager. Returns the widget, so that
        ``w.keep_offline()`` ending a cell shows it with them.
        """
        if isinstance(azimuths, numbers.Integral) and azimuths == 0:  # 0 or False
            self.offline = {}
            return self
        if azimuths is True:
            azimuths = 24
        vw, vh = self._render_size()
        width = vw if width is None else width
        height = vh if height is None else height
        self.offline = render_ring(self._scene, width, height, azimuths, elevations, elevation_step, quality, progress)
        return self

    @property
    def offline_bytes(self) -> int:
        """The encoded size of the offline views (0 without any)."""
        return ring_bytes(self.offline)

    @traitlets.validate("offline")
    def _valid_offline(self, proposal):
        try:
            return check_ring_state(proposal["value"])
        except ValueError as e:
            raise traitlets.TraitError(str(e)) from None

    def _repr_mimebundle_(self, **kwargs):
        # a static PNG beside the live view: nbconvert, GitHub and kernel-less viewers show the figure
        bundle = super()._repr_mimebundle_(**kwargs)
        data = bundle[0] if isinstance(bundle, tuple) else bundle
        if data is None:
            data = {}
        if self._stream.dirty or self.frame_format != "png":
            self._stream.draw(True)
        if self.frame:
            data["image/png"] = base64.b64encode(self.frame).decode("ascii")
        if self.offline:
            # where no widget manager runs (nbconvert's HTML of a notebook saved without widget state), the
            # offline views turn by themselves; JupyterLab shows the widget instead, as it ranks its mime type first
            data["text/html"] = ring_html(self.offline)
        return bundle if bundle is not None else data
