"""The widget's streaming statistics: what each frame cost in the kernel and what the browser reported of it
(latency from input to display, transit, display times), summarised as medians for `SlineWidget.stats`."""

from __future__ import annotations

import itertools
import math
import statistics
import time
from collections import deque

_SERIES = (
    "render_ms",
    "encode_ms",
    "bytes",
    "streamed_faces",
    "streamed_width",
    "latency_ms",
    "oldest_latency_ms",
    "round_trip_ms",
    "shown_ms",
    "kernel_ms",
    "transit_ms",
    "display_ms",
    "input_ms",
)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


class FrameStats:
    """Counters and the last 10,000 values of each series."""

    def __init__(self, keep: int = 10000):
        self.frames = self.acked = self.inputs = self.waits = self.messages = 0
        self.series: dict[str, deque] = {k: deque(maxlen=keep) for k in _SERIES}

    def input(self, sent_at) -> None:
        """A front-end input applied; `sent_at` is the browser's clock (meaningful on this machine)."""
        self.inputs += 1
        if _finite(sent_at):
            self.series["input_ms"].append(time.time() * 1e3 - sent_at)

    def frame(
        self,
        render_ms: float,
        encode_ms: float,
        nbytes: int,
        streamed_faces: int | None,
        kernel_ms: float | None,
        streamed_width: int | None = None,
    ) -> None:
        s = self.series
        self.frames += 1
        s["render_ms"].append(render_ms)
        s["encode_ms"].append(encode_ms)
        s["bytes"].append(nbytes)
        if streamed_faces is not None:
            s["streamed_faces"].append(streamed_faces)
        if streamed_width is not None:
            s["streamed_width"].append(streamed_width)
        if kernel_ms is not None:
            s["kernel_ms"].append(kernel_ms)

    def ack(self, content: dict, round_trip_ms: float) -> None:
        """A view's acknowledgement of a frame, with what it measured; nonsense values are dropped."""
        s = self.series
        self.acked += 1
        s["round_trip_ms"].append(round_trip_ms)
        for key, series in (("latencies", "latency_ms"), ("oldest_latencies", "oldest_latency_ms")):
            values = content.get(key)
            if isinstance(values, list):
                s[series].extend(float(x) for x in values if _finite(x) and x >= 0)
        for key in ("transit_ms", "display_ms"):
            if _finite(content.get(key)):
                s[key].append(float(content[key]))
        if content.get("format") == "jpeg" and _finite(content.get("shown_ms")):
            s["shown_ms"].append(float(content["shown_ms"]))

    def summary(self, in_flight: int) -> dict:
        s = self.series
        med = lambda xs: round(statistics.median(xs), 2) if xs else None
        lat = sorted(s["latency_ms"])
        shown = list(s["shown_ms"])
        # frames per second within bursts: gaps over 1 s (between two drags) are not counted
        gaps = [b - a for a, b in itertools.pairwise(shown) if 0 < b - a < 1000]
        return {
            "frames": self.frames,
            "acked": self.acked,
            "inputs": self.inputs,
            "waits": self.waits,
            "messages": self.messages,
            "in_flight": in_flight,
            "latency_ms": med(lat),
            "latency_p90_ms": round(lat[int(0.9 * (len(lat) - 1))], 2) if lat else None,
            "oldest_latency_ms": med(s["oldest_latency_ms"]),
            "fps": round(1000 * len(gaps) / sum(gaps), 2) if gaps else None,
            "render_ms": med(s["render_ms"]),
            "encode_ms": med(s["encode_ms"]),
            "streamed_faces": med(s["streamed_faces"]),
            "streamed_width": med(s["streamed_width"]),
            "input_ms": med(s["input_ms"]),
            "kernel_ms": med(s["kernel_ms"]),
            "transit_ms": med(s["transit_ms"]),
            "display_ms": med(s["display_ms"]),
            "round_trip_ms": med(s["round_trip_ms"]),
            "frame_kb": round(statistics.median(s["bytes"]) / 1024, 1) if s["bytes"] else None,
        }
