"""When a view is sent which frame: the streaming of jupyter_rfb, apart from the widget's traits (the protocol
is in docs/streaming.md).

While the user drags, small lossy frames as fast as the view takes them; a lossless one once the interaction
has settled, drawn in steps between the kernel's messages so a new drag drops it; at most `max_unacked` frames
unacknowledged, so a slow view is not flooded. Input only marks the state dirty: frames are drawn when the
event loop is free, from the newest state, so a burst of input costs one frame. `Stream` is driven by
callables, as jupyter_rfb's RemoteFrameBuffer is by `get_frame`, and by the event loop's clock, so a fake loop
can test it.
"""

from __future__ import annotations

import math
import statistics
import threading
import time
from collections import deque
from typing import Any

ACK_TIMEOUT = 1.0  # s: a frame not acknowledged by then counts as lost (a closed view, a hidden tab)
WARM_DELAY = 0.2  # s after a lossless frame is sent, while nothing else is due: the first streamed frame warmed
WARM_TRIES = 10  # times a warm-up that is not ready yet (its decimated copies still being made) is tried again


class Stream:
    """The frame schedule of one widget.

    draw(lossless) -> bool : render, encode and send a frame at once (lossless, or a small lossy one for a
        drag); whether one was sent
    draw_steps() -> generator : the lossless frame in steps, returning the image (`Renderer.frame_steps`);
        it raises `rendering.renderer.Superseded` when another frame was drawn in its pauses
    publish(image, t0) -> bool : encode and send the lossless frame drawn in steps from perf_counter t0
    last_seq() -> int : the sequence number of the frame sent last
    lossy() -> bool : whether the frame sent last is a lossy one
    settings() -> (settle_delay, max_unacked) : the widget's current settings (seconds, frames)
    waited(), failed(message) : a frame held back for acknowledgements; a frame that could not be drawn
    warm() -> bool : draw, unseen, the frame a drag would stream first (its shader programs compiled, its
        buffers uploaded, while the user looks at the lossless frame); False where it is not ready yet and is
        to be tried again; None (the default) warms nothing
    loop : the kernel's event loop; outside a running one (a script, a test) frames are drawn at once
    superseded : the exception type of a frame in steps that another frame came between
    """

    def __init__(
        self,
        *,
        draw,
        draw_steps,
        publish,
        last_seq,
        lossy,
        settings,
        waited,
        failed,
        loop,
        superseded: type[Exception],
        warm=None,
    ):
        self._draw, self._draw_steps, self._publish = draw, draw_steps, publish
        self._last_seq, self._lossy, self._settings = last_seq, lossy, settings
        self._waited, self._failed = waited, failed
        self._loop = loop
        self._superseded = superseded
        self._home = threading.get_ident()  # the thread of the loop, the scene, the GL context and the comm
        self.dirty = True  # the state changed since the last frame
        self.interactive_until = 0.0  # on the loop's clock: until then frames are streamed lossy
        self.in_flight: dict[int, float] = {}  # frame seq → when it was sent
        self.still: tuple[Any, float] | None = None  # the lossless frame being drawn in steps, and when it began
        self._timer = None
        self._timer_due = math.inf
        self._playing = None  # the timer of the next step of a transition (`play`)
        self._warm = warm
        self._warming = None  # the timer of the warm-up after a lossless frame

    # -- what the widget tells it ---------------------------------------------------------------------------
    def live(self) -> bool:
        """Whether frames are streamed from the event loop (else drawn at once)."""
        return self._loop is not None and self._loop.is_running()

    def on_home_thread(self) -> bool:
        return threading.get_ident() == self._home

    def call_home(self, fn, *args) -> bool:
        """Run `fn(*args)` on the loop's thread if called from another (JupyterLab may deliver comm messages on
        a subshell's thread); whether it was handed over."""
        if self.live() and not self.on_home_thread():
            self._loop.call_soon_threadsafe(fn, *args)
            return True
        return False

    def now(self) -> float:
        return self._loop.time() if self._loop is not None else time.monotonic()

    def interacting(self) -> None:
        """The user is dragging: stream lossy frames for at least `settle_delay` more."""
        self.interactive_until = self.now() + self._settings()[0]

    def changed(self) -> None:
        """The state changed: a frame of it is due, and the lossless frame being drawn is stale."""
        self.dirty = True
        self.drop_still()
        self.schedule()

    def acknowledged(self, seq) -> float | None:
        """A view showed frame `seq` (and skipped those before it); the round trip in ms, if it was in flight."""
        sent = None
        if isinstance(seq, int) and not isinstance(seq, bool):
            sent = self.in_flight.pop(seq, None)
            for old in [s for s in self.in_flight if s < seq]:  # a view skips frames superseded in decoding
                self.in_flight.pop(old)
        self.schedule()
        return None if sent is None else (self.now() - sent) * 1e3

    def sent(self) -> None:
        """The frame just sent (`last_seq`) is in flight until a view acknowledges it; after a lossless one the
        warm-up is due."""
        if self.live():
            self.in_flight[self._last_seq()] = self.now()
            if not self._lossy():
                self.warm_soon()

    def warm_soon(self) -> None:
        """The view shows a lossless frame: the warm-up follows when nothing else is due."""
        if self._warm is not None and self.live():
            self._warm_later(WARM_TRIES)

    def _warm_later(self, tries: int) -> None:
        if self._warming is not None:
            self._warming.cancel()
        self._warming = self._loop.call_later(WARM_DELAY, self._warm_now, tries)

    def _warm_now(self, tries: int) -> None:
        """The warm-up, where the view shows the current state's lossless frame and nothing else is due (a drag
        begun meanwhile is answered first; its lossless frame warms again)."""
        self._warming = None
        if self.dirty or self.still is not None or self._lossy() or self.now() < self.interactive_until:
            return
        if not self._warm() and tries > 1:
            self._warm_later(tries - 1)

    def draw(self, lossless: bool) -> bool:
        """Draw and send the current state at once; whether a frame was sent."""
        self.dirty = False
        return self._draw(lossless)

    # -- transitions ------------------------------------------------------------------------------------
    def play(self, step, duration: float, interval: float) -> None:
        """Call `step(t)` for t rising from 0 to 1 over `duration` seconds, one call every `interval` (a camera
        moving from one view to the next), each answered by a streamed frame and the lossless one after the
        last, as a drag is. t follows the clock, not the count of calls: where a frame takes longer than
        `interval`, steps are skipped. Outside a running loop no frame could be seen on the way: step(1.0)."""
        if self.call_home(self.play, step, duration, interval):
            return
        self.stop_playing()
        if not self.live() or duration <= 0:
            step(1.0)
            return
        start = self.now()

        def next_step():
            t = min((self.now() - start) / duration, 1.0)
            self._playing = None if t >= 1.0 else self._loop.call_later(interval, next_step)
            self.interacting()
            step(t)

        self._playing = self._loop.call_soon(next_step)

    def stop_playing(self) -> None:
        """Stop a transition where it is (the user took hold of the camera)."""
        if self._playing is not None:
            self._playing.cancel()
            self._playing = None

    @property
    def playing(self) -> bool:
        return self._playing is not None

    # -- the schedule --------------------------------------------------------------------------------------
    def schedule(self, delay: float = 0.0) -> None:
        """Draw when the loop is free (at once outside a running loop)."""
        if not self.live():
            self.tick()
            return
        if self.call_home(self.schedule, delay):
            return
        due = self.now() + max(delay, 0.0)
        if self._timer is not None:
            if self._timer_due <= due:
                return
            self._timer.cancel()
        self._timer_due = due
        self._timer = self._loop.call_later(max(delay, 0.0), self.tick)

    def tick(self) -> None:
        self._timer, self._timer_due = None, math.inf
        now = self.now()
        live = self.live()  # outside a loop no view can acknowledge anything
        interactive = live and now < self.interactive_until
        lossy = self._lossy()
        if not self.dirty:
            if lossy and interactive:  # the lossless frame is due when the interaction has settled
                self.schedule(self.interactive_until - now)
            if not lossy or interactive or self.still is not None:
                return
        self.drop_still()
        settle_delay, max_unacked = self._settings()
        if live:
            for seq, sent in list(self.in_flight.items()):
                if now - sent >= ACK_TIMEOUT:  # at the timeout itself: else its timer would wake it at once, again
                    del self.in_flight[seq]
            if len(self.in_flight) >= max_unacked:
                self._waited()
                self.schedule(min(self.in_flight.values()) + ACK_TIMEOUT - now)
                return
        if live and not interactive:
            self._start_still()
            return
        if self.draw(not interactive) and live:
            self.sent()
            if interactive:
                # a view sends its next moves when this frame arrives: the interaction has settled only when
                # none came within settle_delay of it (a frame that takes longer than settle_delay, as a large
                # scene's may, would otherwise be followed by the lossless one in the middle of a drag)
                self.interactive_until = max(self.interactive_until, self.now() + settle_delay)
                self.schedule(self.interactive_until - self.now())

    # -- the lossless frame in steps -----------------------------------------------------------------------
    def _start_still(self) -> None:
        """Draw the lossless frame in steps, each a turn of the loop, so the moves of a drag begun while a
        large scene's frame is drawn (the HuBMAP liver's 26 structures take seconds at 512² on llvmpipe) are
        taken at the next step and drop it, instead of waiting for it."""
        self.dirty = False
        self.still = (self._draw_steps(), time.perf_counter())
        self._loop.call_soon(self._step_still, self.still)

    def drop_still(self) -> None:
        """Stop drawing the lossless frame in steps: a newer state is drawn instead."""
        if self.still is not None:
            self.still[0].close()
            self.still = None

    def _step_still(self, still: tuple[Any, float]) -> None:
        if self.still is not still:  # dropped for a newer state
            return
        steps, t0 = still
        try:
            next(steps)
        except StopIteration as done:
            self.still = None
            sent = self._publish(done.value, t0)
        except self._superseded:
            # another frame was drawn in a pause (another widget's, an export from a cell): drawn now in one
            # go, so two widgets settling at once cannot keep starting each other's frames over
            self.still = None
            sent = self.draw(True)
        except Exception as e:
            self.still = None
            self._failed(f"render failed: {type(e).__name__}: {e}")
            return
        else:
            self._loop.call_soon(self._step_still, still)
            return
        if sent:
            self.sent()


class FrameBudget:
    """The size of the frames streamed while interacting, fitted to a frame rate, as VTK's interactor fits its
    level-of-detail actors to a desired update rate (15 frames a second by default) from the render times it
    measured, and Slicer's adaptive volume rendering to its interactive speed: where the streamed frames take
    longer than 1/fps in the kernel, the next ones are drawn smaller (and so from coarser copies of the meshes,
    `detail.py`), down to `FLOOR` times the widget's `interactive_scale` across; where they take well under it,
    larger again, up to that scale. The level reached is kept for the next drag, whose first frames then come
    at the rate of the last.

    Smaller only where it pays: a step down goes as far as the pixels would bring the frame within 1/fps, but
    where the frames cost less than `SAVING` of their work a step less than at the largest size measured, they
    go back up, and stay where a smaller size measured would not save as much. On llvmpipe the HuBMAP liver's
    26 structures at Γ 3.5 spend most of a 256² frame on its pixels; the protease's three spend most of theirs
    on the structures and faces, and a blurred frame would come hardly sooner. Sizes are compared by the
    process's CPU time where the caller gives it: on a busy machine the same protease frame took 26-374 ms
    on the clock and 26-34 ms of CPU.

    The scale moves in steps of `STEP` (each a factor of √2 in pixels), so a drag draws few different sizes:
    llvmpipe compiles shader variants per kind of target size, and a frame of each new size allocates its
    targets. A shader compiled at a frame's first draw can take ten times a frame, and a busy machine puts a
    third either way on a frame's time: a size's time is the median of its last `KEEP` frames; a step down
    waits for two frames at a size that are both too slow, a step up for `KEEP` frames.
    """

    STEP = 2**0.25
    FLOOR = 0.5  # of the widget's interactive_scale: at the default 0.5, a quarter of the view's width at least
    KEEP = 3  # frames a size's time is the median of
    HISTORY = 90  # frames that count (6 s at 15 a second): older ones may have drawn another view or Γ
    HEADROOM = 0.9  # a step up where the frame would take at most this much of 1/fps if its time grew with pixels
    SAVING = 0.1  # the share of a frame's work each step down must save to be worth the blur

    def __init__(self):
        self.level = 0  # steps below interactive_scale
        # (level, ms on the clock, ms of CPU) of the last frames
        self._times: deque[tuple[int, float, float]] = deque(maxlen=self.HISTORY)

    @classmethod
    def lowest(cls) -> int:
        return round(math.log(1 / cls.FLOOR, cls.STEP))

    def scale(self, interactive_scale: float, fps: float) -> float:
        """The scale of the next streamed frame, relative to the full frame; `fps` 0 holds it at
        `interactive_scale`."""
        return interactive_scale * (self.STEP**-self.level if fps > 0 else 1.0)

    def fraction(self, fps: float) -> float:
        """The next streamed frame's pixels relative to those at `interactive_scale`."""
        return self.STEP ** (-2 * self.level) if fps > 0 else 1.0

    def measured(self) -> dict[int, tuple[float, float, int, float]]:
        """{level: (median, least, count, median CPU)} of the ms of its last KEEP frames, of the sizes
        measured."""
        by_level: dict[int, list[tuple[float, float]]] = {}
        for level, ms, cpu in reversed(self._times):
            times = by_level.setdefault(level, [])
            if len(times) < self.KEEP:
                times.append((ms, cpu))
        return {
            level: (
                statistics.median(ms for ms, _ in t),
                min(ms for ms, _ in t),
                len(t),
                statistics.median([cpu for _, cpu in t if not math.isnan(cpu)] or [math.nan]),
            )
            for level, t in by_level.items()
        }

    def rendered(self, ms: float, fps: float, cpu_ms: float | None = None) -> None:
        """A frame streamed at the current scale took `ms` in the kernel (render and encode), `cpu_ms` of the
        process's CPU time (the clock's where not given; NaN: not what its size costs): choose the next frame's
        scale."""
        if fps <= 0:
            self.level = 0
            self._times.clear()
            return
        first = not any(t[0] == self.level for t in self._times)
        # a size's first frame allocates its targets and may compile shader variants: not its work
        self._times.append((self.level, ms, math.nan if first else ms if cpu_ms is None else cpu_ms))
        budget = 1000.0 / fps
        measured = self.measured()
        now, least, count, work = measured[self.level]
        settled = count >= self.KEEP
        larger = [lv for lv in measured if lv < self.level]
        smaller = [lv for lv in measured if lv > self.level]
        level = self.level
        if count >= 2 and least > budget:  # every frame at this size too slow: not a compile's
            # a smaller size is worth it where it saves SAVING of the work a step: against the largest size
            # measured, the differences stand out of the noise better than a step's alone
            top = min(larger) if larger else None
            below = min(smaller) if smaller else None
            if top is not None and work > (1 - self.SAVING * (self.level - top)) * measured[top][3]:
                level -= 1 if settled else 0  # shrinking did not pay: back up
            elif below is not None and measured[below][3] > (1 - self.SAVING * (below - self.level)) * work:
                pass  # nor would shrinking further
            else:  # as many steps as would bring it within 1/fps, were its time all pixels
                level += max(math.ceil(math.log(least / budget, self.STEP**2)), 1)
        elif settled and now * self.STEP**2 <= self.HEADROOM * budget:
            level -= 1
        level = min(max(level, 0), self.lowest())
        if level != self.level:  # a size gone back to is measured afresh
            self._times = deque((t for t in self._times if t[0] != level), maxlen=self.HISTORY)
            self.level = level
