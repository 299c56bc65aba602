"""The live widget in a real browser: drag-to-frame latency and frames per second during a continuous drag.

    python benchmarks/widget.py            # protease (~130k faces) at 512×512, 6 s drags: interactive_scale 0.5
                                           # with and without level of detail, then 0.75 and 1
    python benchmarks/widget.py --quick    # the default setting (0.5), 3 s drag
    python benchmarks/widget.py --quick --seconds 6   # the default setting, a drag of 6 s
    python benchmarks/widget.py --hatched  # chain A at Γ = 3.5 (hatching and the Phong fade-in) instead of 1.5
    python benchmarks/widget.py --liver    # an organ atlas instead: the 26 structures of the HuBMAP liver
                                           # (../shared/data), all at Γ = 3.5: depth peeling of 26 layers
    python benchmarks/widget.py --liver --quick --regrab   # and three times: let go, grab again 1 s later
    python benchmarks/widget.py --liver --quick --fps 15 0 15 0   # interactive_fps 15 (the default: frames
                                           # made smaller where they are slow) against 0 (the scale held), in turn
    python benchmarks/widget.py --liver --quick --scale 0.5 0.25 --fps 0   # fixed scales

regrab : after a drag the view is let go, and 1 s later (while the lossless frame is drawn, on the liver) a new
    drag begins; the time from its first move to the first streamed frame shown
JupyterLab on 127.0.0.1 and Debian's Chromium driven by Playwright (the harness of tests/test_browser.py).
Scene: `sw.examples.protease()` with both chains at Γ = 1.5 (silhouette, contours and suggestive contours) and
the inhibitor at Γ = 5 (Phong), ~130k faces; with --hatched, chain A at Γ = 3.5 adds the hatching and the
translucent Phong fill, so every stage is on screen; in a 512×512 view at
devicePixelRatio 1. After a warm-up drag (GPU uploads, curvature fields), `w.reset_stats()`, then the mouse is
held down and moved in a circle at 60 events per second; after release the lossless frame is awaited and
`w.stats` is read from the kernel.

latency : from a pointer event to the display of the first frame that shows it (measured in the browser, the
    display time taken one animation frame after the image decoded), median and 90th percentile over all events
    (each of the events the browser merged, `getCoalescedEvents`); "oldest" is the median over frames of the
    latency of the oldest event each frame answers (the events gathered into one message wait longest)
fps : frames shown per second during the drag (browser display times)
render_ms / encode_ms : per streamed frame in the kernel; frame px: the streamed frames' median width
first frame : from running the set-up cell to its first frame shown (a fresh kernel: imports, mesh loading,
    curvature, shader compiles)
module : the kernel's sline_widget (this checkout's only where PYTHONPATH names its src/ or it is installed)

The host is shared: `load` is the 1-minute load average after each drag (2 cores; other work on the machine
slows the kernel's llvmpipe frames and the browser alike), `yardstick` how long a pure-Python loop took just
before the drag (_common.yardstick_ms: ≈ 160 ms when this machine is fast, up to ≈ 280 when it is slow).
Writes benchmarks/results/widget.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from _common import DATA, metadata, table, write_json, yardstick_ms

SIZE = 512
SETUP = """import json, sline_widget as sw
scene = sw.examples.protease()
for s in scene:
    if s.kind == "chain":
        s.gamma = {gamma_a} if s.name.endswith("_A") else 1.5
faces = sum(len(s.mesh.faces) for s in scene)"""
LIVER = """import json, sline_widget as sw
scene = sw.Scene()
scene.add({path!r})
for s in scene:
    s.gamma = 3.5
faces = sum(len(s.mesh.faces) for s in scene)"""
WIDGET = """
w = sw.SlineWidget(scene, width={size}, height={size}, panel=False)
w"""
# (interactive_scale, jpeg_quality, interactive_faces, interactive_fps); the first is the default (level of
# detail: 40k faces on llvmpipe; frames made smaller where they take over 1/15 s), then the default scale held
# (fps 0), the same without level of detail, and larger scales held
SETTINGS = [(0.5, 80, None, 15.0), (0.5, 80, None, 0), (0.5, 80, 0, 0), (0.75, 80, None, 0), (1.0, 80, None, 0)]
CELLS = [
    "w.reset_stats()",
    # the kernel's sline_widget: the one of this checkout only where PYTHONPATH points at its src/
    'print("STATS", json.dumps({"faces": faces, "module": sw.__file__, "stats": w.stats}))',
]


def setting_cell(scale, quality, faces, fps) -> str:
    return (
        f"w.interactive_scale = {scale}; w.jpeg_quality = {quality}; w.interactive_faces = {faces}; "
        f"w.interactive_fps = {fps}"
    )


def drag_circle(page, view, seconds: float, rate: float = 60.0, radius: float = 120.0):
    view.scroll_into_view_if_needed()
    box = view.bounding_box()
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x0 + radius, y0)
    page.mouse.down()
    t0 = time.perf_counter()
    n = 0
    while (t := time.perf_counter() - t0) < seconds:
        a = 2 * math.pi * t / 3.0  # one turn every 3 s: the scene turns steadily
        page.mouse.move(x0 + radius * math.cos(a), y0 + radius * math.sin(a))
        n += 1
        time.sleep(max(0.0, t0 + n / rate - time.perf_counter()))
    page.mouse.up()
    return n


def regrab(page, view, tb) -> float:
    """Drag, let go, and 1 s later begin a new drag: ms from its first move to the first streamed frame."""
    drag_circle(page, view, 1.5)
    time.sleep(1.0)
    box = view.bounding_box()
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    seq = tb.frame_seq(page)
    page.mouse.move(x0, y0)
    page.mouse.down()
    t0 = time.perf_counter()
    for i in range(1, 600):
        page.mouse.move(x0 + 3 * i % 200, y0)
        if tb.frame_seq(page) > seq and view.get_attribute("data-frame-format") == "jpeg":
            break
        time.sleep(1 / 60)
    answered = (time.perf_counter() - t0) * 1e3
    page.mouse.up()
    tb.wait_settled(page, tb.frame_seq(page), timeout=60_000)
    return round(answered)


def main():
    import test_browser as tb
    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seconds", type=float, help="length of each drag (default 6, 3 with --quick)")
    ap.add_argument("--hatched", action="store_true", help="chain A at Γ 3.5: hatching on screen as well")
    ap.add_argument("--liver", action="store_true", help="the HuBMAP liver's 26 structures at Γ 3.5 instead")
    ap.add_argument("--regrab", action="store_true", help="also: grab again 1 s after letting go, three times")
    ap.add_argument("--scale", type=float, nargs="+", help="these interactive_scale values instead (default LOD)")
    ap.add_argument("--fps", type=float, nargs="+", help="these interactive_fps values instead (0: the scale held)")
    ap.add_argument("--faces", type=int, help="interactive_faces with --scale and --fps (default: automatic)")
    args = ap.parse_args()
    gamma_a = 3.5 if args.hatched else 1.5
    liver = DATA / "organs_hubmap" / "VH_M_Liver.glb"
    if args.liver and not liver.exists():
        sys.exit(f"--liver needs {liver} (../shared/data)")
    setup = LIVER.format(path=str(liver)) if args.liver else SETUP.format(gamma_a=gamma_a)
    settings = SETTINGS[:1] if args.quick else SETTINGS
    if args.scale or args.fps:
        settings = [(scale, 80, args.faces, fps) for scale in args.scale or [0.5] for fps in args.fps or [15.0]]
    cells = [setup + WIDGET.format(size=SIZE), *CELLS, *[setting_cell(*s) for s in settings]]  # set-up: cell 0
    seconds = args.seconds or (3.0 if args.quick else 6.0)

    rows = []
    root = Path(tempfile.mkdtemp(prefix="sline-bench-"))
    proc, url = tb.start_lab(root, cells, name="bench.ipynb")
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=tb.CHROMIUM, args=tb.ARGS)
            errors: list = []
            page = tb.open_notebook(browser, url, errors)
            t0 = time.perf_counter()
            tb.run_cell(page, 0, timeout=180_000)
            view = page.locator(".sline-widget .sline-view")
            page.locator(".sline-widget img.sline-frame").wait_for(timeout=120_000)
            first_frame_s = round(time.perf_counter() - t0, 1)
            seq = tb.frame_seq(page)
            drag_circle(page, view, 1.5)  # warm-up: uploads, curvature fields, shader variants
            tb.wait_settled(page, seq, timeout=120_000)
            for n, (scale, quality, detail, fps) in enumerate(settings):
                tb.run_cell(page, 3 + n)
                tb.run_cell(page, 1)
                seq = tb.frame_seq(page)
                yardstick = yardstick_ms()
                events = drag_circle(page, view, seconds)
                tb.wait_settled(page, seq, timeout=60_000)
                out = tb.run_cell(page, 2)
                data = json.loads(out[out.index("STATS") + 5 :].strip())
                st = data["stats"]
                rows.append(
                    {
                        "faces": data["faces"],
                        "view": f"{SIZE}x{SIZE}",
                        "interactive_scale": scale,
                        "jpeg_quality": quality,
                        "interactive_faces": "auto" if detail is None else detail,
                        "interactive_fps": fps,
                        "drag_s": seconds,
                        "events": events,
                        "load_1min": round(os.getloadavg()[0], 2),
                        "module": data["module"],
                        "yardstick_ms": yardstick,
                        **st,
                    }
                )
            regrabs = [regrab(page, view, tb) for _ in range(3)] if args.regrab else []
            browser.close()
    finally:
        tb.stop_lab(proc)

    cols = [
        ("interactive_scale", "scale"),
        ("interactive_faces", "LOD faces"),
        ("interactive_fps", "aim fps"),
        ("events", "events"),
        ("inputs", "inputs"),
        ("frames", "frames"),
        ("fps", "fps"),
        ("latency_ms", "latency ms"),
        ("latency_p90_ms", "p90 ms"),
        ("oldest_latency_ms", "oldest ms"),
        ("streamed_faces", "faces drawn"),
        ("streamed_width", "frame px"),
        ("render_ms", "render ms"),
        ("encode_ms", "encode ms"),
        ("input_ms", "input→kernel ms"),
        ("kernel_ms", "in kernel ms"),
        ("transit_ms", "transit ms"),
        ("display_ms", "display ms"),
        ("round_trip_ms", "sent→ack ms"),
        ("frame_kb", "frame KiB"),
        ("waits", "waits"),
        ("messages", "messages"),
        ("load_1min", "load"),
        ("yardstick_ms", "yardstick ms"),
    ]
    goal_ms = 150 if args.liver else 120  # issue 16: the liver's goal is 150 ms
    scene = "HuBMAP liver (26 structures at Γ 3.5)" if args.liver else f"protease (chain A at Γ {gamma_a})"
    print(
        f"\n{scene}, {rows[0]['faces']} faces, {SIZE}×{SIZE} view, continuous drag of {seconds:g} s "
        f"(goal: ≥ 10 fps, median latency ≤ {goal_ms} ms)\n"
    )
    print(table(rows, cols))
    print(f"\nfirst cell run to first frame shown: {first_frame_s} s")
    if regrabs:
        print(f"\ngrabbed again 1 s after letting go: first streamed frame after {regrabs} ms")
    path = write_json(
        "widget_liver" if args.liver else "widget_hatched" if args.hatched else "widget",
        {
            "benchmark": "widget drag in JupyterLab + Chromium",
            "machine": metadata(),
            "scene": scene
            if args.liver
            else f"sw.examples.protease(), chain A at gamma {gamma_a}, B at 1.5, ligand at 5",
            "goal": {"fps_min": 10, "latency_median_ms_max": goal_ms},
            "browser_errors": errors,
            "first_frame_s": first_frame_s,
            "rows": rows,
            "regrab_ms": regrabs,
            "notes": __doc__,
        },
    )
    print(f"\nwrote {path}")


if __name__ == "__main__":
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    main()
