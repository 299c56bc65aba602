"""The frame schedule (streaming.py) on a fake event loop: no GL, no widget, time moved by hand."""

import heapq
import itertools
import math
import random

import pytest

from sline_widget import streaming
from sline_widget.streaming import Stream


class FakeLoop:
    """call_soon / call_later on a clock that only `advance` moves."""

    def __init__(self):
        self.now, self._queue, self._order = 0.0, [], itertools.count()

    def time(self):
        return self.now

    def is_running(self):
        return True

    def call_later(self, delay, fn, *args):
        handle = _Handle()
        heapq.heappush(self._queue, (self.now + delay, next(self._order), handle, fn, args))
        return handle

    def call_soon(self, fn, *args):
        return self.call_later(0.0, fn, *args)

    call_soon_threadsafe = call_soon

    def turn(self):
        """One turn: the callbacks due now that were queued before it (not those they queue)."""
        due = [item for item in self._queue if item[0] <= self.now]
        self._queue = [item for item in self._queue if item[0] > self.now]
        heapq.heapify(self._queue)
        for _, _, handle, fn, args in sorted(due):
            if not handle.cancelled:
                fn(*args)

    def advance(self, seconds=0.0):
        """Run everything due up to now + seconds, in order (callbacks may add more)."""
        end = self.now + seconds
        for _ in range(100_000):  # a callback that keeps rescheduling itself for now would spin forever
            if not (self._queue and self._queue[0][0] <= end):
                break
            due, _, handle, fn, args = heapq.heappop(self._queue)
            self.now = max(self.now, due)
            if not handle.cancelled:
                fn(*args)
        else:
            raise AssertionError(f"the loop spins at t = {self.now}: a callback keeps scheduling itself for now")
        self.now = end


class _Handle:
    cancelled = False

    def cancel(self):
        self.cancelled = True


class Superseded(Exception):
    pass


class View:
    """The widget's side: records what the stream asks for."""

    def __init__(self, loop, steps=3, settle=0.3, max_unacked=2, warm=False):
        self.drawn, self.published, self.closed, self.waits, self.errors = [], 0, 0, 0, []
        self.seq, self.format, self.steps, self.settle, self.max_unacked = 0, "png", steps, settle, max_unacked
        self.supersede = False
        self.fail = False
        self.warmed, self.ready = [], True  # when the warm-ups ran (loop time), whether they could
        self.stream = Stream(
            draw=self.draw,
            draw_steps=self.draw_steps,
            publish=self.publish,
            last_seq=lambda: self.seq,
            lossy=lambda: self.format != "png",
            settings=lambda: (self.settle, self.max_unacked),
            waited=self.waited,
            failed=self.errors.append,
            loop=loop,
            superseded=Superseded,
            warm=self.warm if warm else None,
        )

    def draw(self, lossless):
        self.drawn.append("png" if lossless else "jpeg")
        self.format = self.drawn[-1]
        self.seq += 1
        return True

    def draw_steps(self):
        view = self

        def steps():
            try:
                for _ in range(view.steps):
                    yield
                    if view.supersede:
                        raise Superseded()
                    if view.fail:
                        raise RuntimeError("out of memory")
                return "image"
            finally:
                view.closed += 1

        return steps()

    def publish(self, image, t0):
        assert image == "image"
        self.published += 1
        self.format = "png"
        self.seq += 1
        return True

    def waited(self):
        self.waits += 1

    def warm(self):
        self.warmed.append(self.stream.now())
        return self.ready

    def drag(self, loop, moves=1):
        for _ in range(moves):
            self.stream.interacting()
            self.stream.changed()
        loop.advance()


@pytest.fixture
def loop():
    return FakeLoop()


def test_a_burst_of_moves_is_answered_by_one_streamed_frame(loop):
    view = View(loop)
    view.drag(loop, moves=10)
    assert view.drawn == ["jpeg"]
    assert list(view.stream.in_flight) == [1]


def test_the_lossless_frame_follows_settle_delay_after_the_last_streamed_one_in_steps(loop):
    view = View(loop, steps=3)
    view.drag(loop)
    view.stream.acknowledged(1)
    loop.advance(0.29)
    assert view.published == 0 and view.stream.still is None
    loop.advance(0.02)  # settled: the lossless frame starts, one step per turn of the loop
    assert view.published == 1 and view.stream.still is None
    assert view.drawn == ["jpeg"] and view.format == "png"


def test_moves_during_the_lossless_frame_drop_it_and_are_answered_first(loop):
    view = View(loop, steps=50)
    view.drag(loop)
    view.stream.acknowledged(1)
    loop.now += 0.31
    loop.turn()  # the settle timer fires: the stepped frame begins
    loop.turn()  # its first step
    assert view.stream.still is not None
    view.drag(loop)  # a new drag while it is drawn
    assert view.closed == 1 and view.published == 0
    assert view.drawn == ["jpeg", "jpeg"]


def settle(view, loop):
    """A drag, its streamed frame acknowledged, and the lossless frame that follows."""
    view.drag(loop)
    view.stream.acknowledged(view.seq)
    loop.advance(0.31)
    assert view.format == "png"


def test_once_the_lossless_frame_is_sent_the_first_streamed_frame_is_warmed_while_nothing_else_is_due(loop):
    view = View(loop, warm=True)
    view.drag(loop)
    assert view.warmed == []  # not after a streamed frame
    view.stream.acknowledged(view.seq)
    loop.advance(0.31)
    sent = loop.now
    assert view.published == 1 and view.warmed == []
    loop.advance(streaming.WARM_DELAY + 0.01)
    assert view.warmed == [pytest.approx(sent + streaming.WARM_DELAY, abs=0.011)]
    loop.advance(5.0)
    assert len(view.warmed) == 1


def test_a_drag_begun_before_the_warm_up_is_answered_instead_and_its_lossless_frame_warms(loop):
    view = View(loop, warm=True)
    settle(view, loop)
    loop.advance(streaming.WARM_DELAY / 2)
    view.drag(loop)  # the user grabs again at once
    loop.advance(streaming.WARM_DELAY)
    assert view.warmed == [] and view.drawn == ["jpeg", "jpeg"]
    view.stream.acknowledged(view.seq)
    loop.advance(0.31 + streaming.WARM_DELAY)
    assert view.published == 2 and len(view.warmed) == 1


def test_a_warm_up_that_is_not_ready_is_tried_again_a_few_times(loop):
    view = View(loop, warm=True)
    view.ready = False  # its decimated copies are still being made
    settle(view, loop)
    loop.advance(10 * streaming.WARM_DELAY * streaming.WARM_TRIES)
    assert len(view.warmed) == streaming.WARM_TRIES
    view.ready = True
    settle(view, loop)
    loop.advance(10 * streaming.WARM_DELAY)
    assert len(view.warmed) == streaming.WARM_TRIES + 1


def test_no_more_than_max_unacked_frames_are_in_flight(loop):
    view = View(loop, max_unacked=2)
    for _ in range(3):
        view.drag(loop)
    assert view.drawn == ["jpeg", "jpeg"] and view.waits == 1
    view.stream.acknowledged(2)  # a view shows frame 2 and skips 1
    assert view.stream.in_flight == {}
    loop.advance()
    assert view.drawn == ["jpeg", "jpeg", "jpeg"]


def test_a_frame_nobody_acknowledges_is_given_up_after_the_timeout(loop, monkeypatch):
    monkeypatch.setattr(streaming, "ACK_TIMEOUT", 0.5)
    view = View(loop, max_unacked=1)
    view.drag(loop)
    view.drag(loop)
    assert view.drawn == ["jpeg"] and view.waits == 1
    loop.advance(0.51)  # the wait ends with the timeout; the interaction has settled by then
    assert view.published == 1 and view.stream.in_flight == {2: pytest.approx(0.5)}


def test_a_frame_drawn_between_the_steps_has_the_lossless_one_drawn_in_one_go(loop):
    view = View(loop, steps=5)
    view.drag(loop)
    view.stream.acknowledged(1)
    view.supersede = True
    loop.advance(0.31)
    assert view.published == 0 and view.drawn == ["jpeg", "png"] and view.stream.still is None


def test_outside_a_running_loop_every_change_is_drawn_at_once_and_lossless():
    class Stopped(FakeLoop):
        def is_running(self):
            return False

    view = View(Stopped())
    view.stream.interacting()
    view.stream.changed()
    view.stream.changed()
    assert view.drawn == ["png", "png"] and view.stream.in_flight == {}


def test_a_failed_stepped_frame_says_so_and_the_next_change_draws_again(loop):
    view = View(loop, steps=2)
    view.fail = True
    view.drag(loop)
    view.stream.acknowledged(1)
    loop.advance(0.31)
    assert view.errors == ["render failed: RuntimeError: out of memory"] and view.stream.still is None
    view.fail = False
    view.drag(loop)
    assert view.drawn == ["jpeg", "jpeg"]


def test_a_transition_steps_with_the_clock_and_streams_each_step(loop):
    view = View(loop, max_unacked=10)
    steps = []

    def step(t):
        steps.append(round(t, 6))
        view.stream.changed()

    view.stream.play(step, duration=0.4, interval=0.1)
    assert view.stream.playing
    loop.advance(0.45)
    assert steps == [0.0, 0.25, 0.5, 0.75, 1.0] and not view.stream.playing
    assert view.drawn == ["jpeg"] * 5, "a lossy frame for each step, as in a drag"
    view.stream.acknowledged(view.seq)
    loop.advance(0.5)
    assert view.published == 1, "the lossless frame once it has settled"


def test_a_transition_skips_steps_a_slow_frame_took_and_stops_when_asked(loop):
    view = View(loop)
    steps = []
    view.stream.play(steps.append, duration=1.0, interval=0.1)
    loop.advance(0.0)
    loop.now += 0.55  # a frame that took half the transition
    loop.advance(0.0)
    assert steps == [0.0, 0.55]
    view.stream.stop_playing()
    loop.advance(1.0)
    assert steps == [0.0, 0.55] and not view.stream.playing


def test_outside_a_running_loop_a_transition_goes_straight_to_its_end():
    view = View(None)
    steps = []
    view.stream.play(steps.append, duration=0.4, interval=0.1)
    assert steps == [1.0]


# -- the size of the streamed frames (FrameBudget) ---------------------------------------------------------------
def frames(budget, times, scale=0.5, fps=15.0):
    """Feed the budget a frame time per streamed frame (ms, or a function of the scale it was drawn at, either
    possibly a pair: ms on the clock and of CPU); the scales the frames were drawn at."""
    scales = []
    for t in times:
        scales.append(budget.scale(scale, fps))
        ms = t(scales[-1]) if callable(t) else t
        clock, cpu = ms if isinstance(ms, tuple) else (ms, None)
        budget.rendered(clock, fps, cpu)
    return scales


def test_frames_within_the_frame_rate_keep_the_interactive_scale():
    budget = streaming.FrameBudget()
    assert frames(budget, [20, 40, 60, 30]) == [0.5] * 4
    assert budget.fraction(15.0) == 1.0


def test_slow_frames_are_drawn_smaller_down_to_the_floor_and_faster_ones_larger_again():
    budget = streaming.FrameBudget()
    floor = 0.5 * streaming.FrameBudget.FLOOR
    # three times 1/15 s, with the pixels: after two such frames, as many steps of √2 in pixels as bring it
    # within, at most to the floor
    assert frames(budget, [lambda s: 200 * (s / 0.5) ** 2] * 4) == pytest.approx([0.5, 0.5, floor, floor])
    assert budget.fraction(15.0) == pytest.approx(streaming.FrameBudget.FLOOR**2)
    up = frames(budget, [10] * 14)  # now quick: a step up each KEEP frames, back to the scale set
    assert up[-1] == 0.5 and all(b >= a for a, b in itertools.pairwise(up)) and len(set(up)) == 5
    assert budget.scale(0.5, 0) == 0.5, "interactive_fps 0 holds the scale"


def test_frames_are_not_made_smaller_where_that_would_not_make_them_quicker():
    # 100 ms whatever the size (the cost of many structures, not of pixels): after one try, back up and kept
    budget = streaming.FrameBudget()
    scales = frames(budget, [lambda s: 95 + 5 * (s / 0.5) ** 2] * 40)
    assert min(scales) < 0.5 and scales[-25:] == [0.5] * 25, scales


def test_one_slow_frame_among_quick_ones_does_not_change_the_size():
    budget = streaming.FrameBudget()
    assert frames(budget, [900, 30, 30, 900, 30, 30]) == [0.5] * 6  # a shader compiled at its first draw


def test_the_size_settles_where_costs_per_structure_dominate():
    # 30 ms whatever the size, and 80 ms at the scale set falling with the pixels: 110 ms at 0.5, and within
    # 1/15 s two steps of √2 in pixels above the floor; the size must not swing between steps frame after frame
    budget = streaming.FrameBudget()
    scales = frames(budget, [lambda s: 30 + 80 * (s / 0.5) ** 2] * 30)
    assert len(set(scales[8:])) == 1 and 0.25 < scales[-1] < 0.5 and 30 + 80 * (scales[-1] / 0.5) ** 2 <= 1000 / 15


def test_noisy_frame_times_settle_on_a_size():
    # each frame's time a third off either way, as on a busy machine: the liver's (roughly) settle at the floor
    rng = random.Random(1)
    budget = streaming.FrameBudget()
    scales = frames(budget, [lambda s: (50 + 130 * (s / 0.5) ** 2) * rng.uniform(0.7, 1.4)] * 40)
    assert len(set(scales[20:])) <= 2 and scales[-1] == pytest.approx(0.25), scales
    # the protease's (roughly) with a tenth: back at the scale set for most of the frames
    budget = streaming.FrameBudget()
    scales = frames(budget, [lambda s: (68 + 7 * (s / 0.5) ** 2) * rng.uniform(0.9, 1.15)] * 40)
    assert scales[20:].count(0.5) >= 15, scales


def test_sizes_are_compared_by_their_cpu_time_where_the_clock_is_noisy():
    # the protease on a busy machine (roughly): 26-34 ms of CPU a frame whatever its size, 30-370 ms on the
    # clock; shrinking is tried once the clock says too slow, and given up
    rng = random.Random(3)
    budget = streaming.FrameBudget()
    cost = lambda s: (rng.choice([30, 45, 70, 110, 290]), 28 + 2 * (s / 0.5) ** 2 + rng.uniform(-2, 2))
    scales = frames(budget, [cost] * 60)
    assert scales[-30:].count(0.5) >= 27, scales


def test_frames_whose_cpu_time_tells_nothing_do_not_move_the_size_back():
    # at the floor, frames still drawn from the copies of a larger size (NaN: not what the floor costs), as
    # slow as those at the scale set: shrinking is not judged on them
    budget = streaming.FrameBudget()
    frames(budget, [lambda s: 200 * (s / 0.5) ** 2] * 4)
    floor = budget.scale(0.5, 15.0)
    assert floor < 0.5
    assert frames(budget, [(200.0, math.nan)] * 6) == [floor] * 6


def test_interactive_fps_zero_forgets_the_level():
    budget = streaming.FrameBudget()
    frames(budget, [300, 300, 300])
    assert budget.scale(0.5, 15.0) < 0.5
    budget.rendered(300, 0)
    assert budget.level == 0 and budget.scale(0.5, 15.0) == 0.5
