"""Temporal coherence of the hatching: how much the hatch layer changes per degree of camera orbit, relative to
how much plain Phong shading changes over the same orbit.

    python benchmarks/flicker.py              # cortex + liver capsule, 40 steps of 0.5° at 512²
    python benchmarks/flicker.py --quick      # cortex only, 12 steps
    python benchmarks/flicker.py --no-liver

and, for zooming, the jump of the hatching across a power-of-two step of the seed grid with the seeds fading
between the levels and without (`zoom_jump`).

Meshes: the fsaverage5 left pial surface as it is (20480 faces; lateral view, azimuth −90°), and the HuBMAP male
liver's `VH_M_liver_capsule` alone (the other structures of VH_M_Liver.glb removed, camera fitted to it).

At every view (start + k·step azimuth, k = 0 … steps) two renders with layers (`sw.render(..., layers=True)`,
512², 4× MSAA): the structure at Γ = 3 (hatching fully on, no Phong yet) and the same view at Γ = 5 (plain
Phong). Per step k → k+1, mean over all pixels of |ΔX|/255 for

* hatch   — the Γ = 3 hatching layer (ink coverage);
* lines   — max(silhouette, contours, suggestive) layers at Γ = 3;
* Phong   — the Γ = 5 shading layer (coverage: changes only where the outline moves), and the Γ = 5 frame's
            luminance (the shaded picture itself, light follows the camera: what a viewer sees change).

flicker = mean(hatch change) / mean(Phong change): 1 means the hatching changes as much per degree as the shading
does; > 1 that it changes more (thin strokes moving with the surface already give > 1: a stroke a few px wide
that slides by 1–2 px changes all its pixels, smooth shading hardly any) — so also reported:

* blurred — the same ratio after a Gaussian blur (σ = 3 px) of both layers, which keeps changes of local ink
  density (strokes appearing/vanishing, patterns swimming over the surface) and drops sub-stroke motion;
* pop     — the share of ink pixels (coverage > 0.5) of frame k+1 lying farther than `pop_px` from every ink
  pixel of frame k (and vice versa, averaged): strokes that appeared or vanished instead of moving. `pop_px` is
  2 × the largest screen motion of a mesh vertex in one step + 1 px, so a stroke glued to the surface is never
  counted. The same for the line layers.

Writes benchmarks/results/flicker.json and, per mesh, flicker_<mesh>_strip.png (4 consecutive hatch layers, ink
dark), flicker_<mesh>_strip_zoom.png (a 3× crop of them) and flicker_<mesh>_diff.png (k vs k+1: black both, red
only k, blue only k+1).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import itertools

import numpy as np
from _common import DATA, RESULTS, metadata, table, write_json

PIAL = DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz"
LIVER = DATA / "organs_hubmap" / "VH_M_Liver.glb"
LIVER_PART = "VH_M_liver_capsule"
SIGMA = 3.0


def load_avg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def scene_of(which: str):
    import sline_widget as sw

    scene = sw.Scene()
    if which == "cortex":
        scene.add(str(PIAL), name="cortex")
        scene.camera.fit(scene)
        scene.camera.azimuth = -90.0  # lateral view of the left hemisphere
        name = "cortex"
    else:
        scene.add(str(LIVER))
        for n in list(scene.names):
            if n != LIVER_PART:
                scene.remove(n)
        scene.camera.fit(scene)
        name = LIVER_PART
    return scene, name


def luminance(img: np.ndarray) -> np.ndarray:
    return img[..., :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)


def pop_share(a: np.ndarray, b: np.ndarray, radius: float) -> float | None:
    """Share of b's ink pixels farther than `radius` px from every ink pixel of a."""
    from scipy.ndimage import distance_transform_edt

    ia, ib = a > 127, b > 127
    if not ib.any():
        return None
    if not ia.any():
        return 1.0
    dist = distance_transform_edt(~ia)
    return float((dist[ib] > radius).mean())


def run_mesh(which: str, size: int, steps: int, step_deg: float, log) -> tuple[dict, dict]:
    from scipy.ndimage import gaussian_filter

    import sline_widget as sw

    scene, name = scene_of(which)
    s = scene[name]
    mesh = s.mesh
    # warm-up: curvature fields, buffers, framebuffers, shader variants
    for g in (3.0, 5.0):
        s.gamma = g
        sw.render(scene, size, size, layers=True)
    start = scene.camera.state()
    views = []
    t0 = time.perf_counter()
    for k in range(steps + 1):
        scene.camera.set(**start)
        scene.camera.orbit(k * step_deg)
        s.gamma = 3.0
        img3, lay3 = sw.render(scene, size, size, layers=True)
        s.gamma = 5.0
        img5, lay5 = sw.render(scene, size, size, layers=True)
        pts = scene.camera.project(mesh.vertices, size, size)
        views.append(
            {
                "hatch": lay3["hatching"],
                "lines": np.maximum.reduce([lay3["silhouette"], lay3["contours"], lay3["suggestive"]]),
                "phong_layer": lay5["shading"],
                "phong_luma": luminance(img5),
                "frame3": img3,
                "pts": pts,
            }
        )
    render_s = time.perf_counter() - t0

    motion = [float(np.linalg.norm(views[k + 1]["pts"] - views[k]["pts"], axis=1).max()) for k in range(steps)]
    pop_px = 2 * max(motion) + 1
    keys = ("hatch", "lines", "phong_layer", "phong_luma")
    change = {k: [] for k in keys}
    blurred = {k: [] for k in keys}
    pops = {"hatch": [], "lines": []}
    for k in range(steps):
        a, b = views[k], views[k + 1]
        for key in keys:
            x, y = a[key].astype(np.float32), b[key].astype(np.float32)
            change[key].append(float(np.abs(y - x).mean() / 255))
            blurred[key].append(float(np.abs(gaussian_filter(y, SIGMA) - gaussian_filter(x, SIGMA)).mean() / 255))
        for key, out in pops.items():
            ps = [p for p in (pop_share(a[key], b[key], pop_px), pop_share(b[key], a[key], pop_px)) if p is not None]
            out.append(float(np.mean(ps)) if ps else None)
    mean = {k: float(np.mean(v)) for k, v in change.items()}
    bmean = {k: float(np.mean(v)) for k, v in blurred.items()}
    ink = {k: float((views[0][k] > 127).mean()) for k in ("hatch", "lines")}
    res = {
        "mesh": which,
        "structure": name,
        "faces": len(mesh.faces),
        "vertices": len(mesh.vertices),
        "size": size,
        "steps": steps,
        "step_deg": step_deg,
        "gamma": 3.0,
        "camera_start": start,
        "render_s": render_s,
        "load_average": load_avg(),
        "screen_motion_px_per_step": {"max": max(motion), "median_of_max": float(np.median(motion))},
        "pop_px": pop_px,
        "ink_share_of_image": ink,
        "mean_change": mean,
        "mean_change_blurred": bmean,
        "flicker_hatch_vs_phong_luma": mean["hatch"] / mean["phong_luma"],
        "flicker_hatch_vs_phong_layer": mean["hatch"] / mean["phong_layer"],
        "flicker_lines_vs_phong_luma": mean["lines"] / mean["phong_luma"],
        "flicker_lines_vs_phong_layer": mean["lines"] / mean["phong_layer"],
        "flicker_blurred_hatch_vs_phong_luma": bmean["hatch"] / bmean["phong_luma"],
        "flicker_blurred_lines_vs_phong_luma": bmean["lines"] / bmean["phong_luma"],
        "pop_share": {k: float(np.mean([p for p in v if p is not None])) for k, v in pops.items()},
        "per_step": {"change": change, "change_blurred": blurred, "pop": pops},
    }
    files = save_images(which, views, steps, pop_px)
    res["files"] = files
    log(
        f"  {which}: {len(mesh.faces)} faces, {steps} steps of {step_deg}°, renders {render_s:.0f} s, "
        f"max screen motion {max(motion):.1f} px/step, load {load_avg()}"
    )
    return res, views


def _interleave(images, sep):
    out = []
    for im in images:
        out += [im, sep]
    return out[:-1]


def save_images(which, views, steps, pop_px) -> list[str]:
    from PIL import Image

    RESULTS.mkdir(parents=True, exist_ok=True)
    k0 = min(steps // 2, max(steps - 3, 0))
    ids = [min(k0 + i, steps) for i in range(4)]
    hatch = [255 - views[k]["hatch"] for k in ids]  # ink dark on white
    gap = lambda h: np.full((h, 6), 128, np.uint8)
    h, w = hatch[0].shape
    strip = np.hstack(_interleave(hatch, gap(h)))
    paths = [
        RESULTS / f"flicker_{which}_strip.png",
        RESULTS / f"flicker_{which}_strip_zoom.png",
        RESULTS / f"flicker_{which}_diff.png",
    ]
    Image.fromarray(strip).save(paths[0])
    # a crop at the densest ink: the 160² window with the most ink in the first of the four
    ink = views[ids[0]]["hatch"].astype(np.float64)
    c = 160
    integ = np.pad(ink.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    sums = integ[c:, c:] - integ[:-c, c:] - integ[c:, :-c] + integ[:-c, :-c]
    y, x = np.unravel_index(np.argmax(sums), sums.shape)
    crops = [np.kron(im[y : y + c, x : x + c], np.ones((3, 3), np.uint8)) for im in hatch]
    Image.fromarray(np.hstack(_interleave(crops, gap(3 * c)))).save(paths[1])
    a, b = views[ids[0]]["hatch"] > 127, views[ids[1]]["hatch"] > 127
    diff = np.full((h, w, 3), 255, np.uint8)
    diff[a & b] = 0
    diff[a & ~b] = (220, 0, 0)
    diff[~a & b] = (0, 0, 220)
    Image.fromarray(diff).save(paths[2])
    return [str(p) for p in paths] + [f"views {ids}, zoom window x {x}, y {y}, {c}² ×3"]


def zoom_jump(size: int = 480, fades=(0.5, 0.0)) -> list[dict]:
    """Coherence across a power-of-two step of the seed grid while zooming (paper §3.4.5): the cortex at
    Γ = 3 at x = log2(distance / fit) = 0.925 … 1.045 in steps of 0.03 (the cell doubles at x = 1), each
    hatch layer magnified about the centre to its size at x = 1 and blurred (σ = 1 px), so the middle 120 px
    show the same piece of cortex; jump = the change over the step across x = 1 / the mean of the others.
    Once with the seeds fading to the next level (`HATCH["level_fade"]`), once switching at once (0)."""
    from scipy import ndimage

    import sline_widget as sw
    from sline_widget.rendering import renderer as R
    from sline_widget.stages import HATCH

    scene, name = scene_of("cortex")
    scene[name].gamma = 3.0
    s = scene[name]
    fit = s.mesh.feature_size / np.sin(np.radians(scene.camera.fov) / 2)
    centre, _ = R.bounding_sphere(s)
    xs = np.round(np.arange(0.925, 1.046, 0.03), 3)
    rows, saved = [], HATCH["level_fade"]
    try:
        for fade in fades:
            HATCH["level_fade"] = fade
            crops, ms = [], []
            for x in xs:
                scene.camera.distance *= 2**x * fit / float(np.linalg.norm(scene.camera.eye - centre))
                t = time.perf_counter()
                _, layers = sw.render(scene, size, size, layers=True)
                ms.append((time.perf_counter() - t) * 1e3)
                m, c = 2**x / 2, (size - 1) / 2
                same = ndimage.affine_transform(
                    layers["hatching"].astype(float), np.diag([1 / m, 1 / m]), offset=(c - c / m, c - c / m), order=1
                )
                h = size // 2
                crops.append(ndimage.gaussian_filter(same[h - 60 : h + 60, h - 60 : h + 60], 1.0))
            d = [float(np.abs(a - b).mean()) for a, b in itertools.pairwise(crops)]
            k = int(np.searchsorted(xs, 1.0)) - 1  # the step from below x = 1 to above it
            others = [v for i, v in enumerate(d) if i != k]
            rows.append(
                {"level_fade": fade, "steps": d, "jump": d[k] / float(np.mean(others)), "render_ms_with_layers": ms}
            )
    finally:
        HATCH["level_fade"] = saved
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="cortex only, 12 steps")
    ap.add_argument("--steps", type=int, default=None, help="orbit steps (default 40; quick 12)")
    ap.add_argument("--step", type=float, default=0.5, help="degrees of azimuth per step")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--no-liver", action="store_true")
    args = ap.parse_args(argv)
    steps = args.steps or (12 if args.quick else 40)
    meshes = ["cortex"] + ([] if args.quick or args.no_liver or not LIVER.exists() else ["liver"])
    log = lambda m: print(m, flush=True)
    t_start = time.perf_counter()
    load_start = load_avg()
    log(f"load average at start: {load_start}")
    results = [run_mesh(m, args.size, steps, args.step, log)[0] for m in meshes]
    meta = metadata()

    f3 = lambda x: "" if x is None else f"{x:.3f}"
    f2 = lambda x: "" if x is None else f"{x:.2f}"
    log(
        f"\nflicker at Γ = 3, {steps} steps of {args.step}° azimuth, {args.size}², 4× MSAA; {meta['gl_renderer']}; "
        f"load average {load_start} → {load_avg()}"
    )
    rows = []
    for r in results:
        m = r["mean_change"]
        rows.append(
            {
                "mesh": f"{r['mesh']} ({r['faces']})",
                "dh": f"{m['hatch'] * 1e3:.2f}",
                "dl": f"{m['lines'] * 1e3:.2f}",
                "dp": f"{m['phong_luma'] * 1e3:.2f}",
                "dc": f"{m['phong_layer'] * 1e3:.2f}",
                "fh": f2(r["flicker_hatch_vs_phong_luma"]),
                "fhc": f2(r["flicker_hatch_vs_phong_layer"]),
                "fl": f2(r["flicker_lines_vs_phong_luma"]),
                "flc": f2(r["flicker_lines_vs_phong_layer"]),
                "bh": f2(r["flicker_blurred_hatch_vs_phong_luma"]),
                "bl": f2(r["flicker_blurred_lines_vs_phong_luma"]),
                "ph": f3(r["pop_share"]["hatch"]),
                "pl": f3(r["pop_share"]["lines"]),
                "mo": f"{r['screen_motion_px_per_step']['max']:.1f}",
            }
        )
    log(
        table(
            rows,
            [
                ("mesh", "mesh"),
                ("dh", "Δhatch‰"),
                ("dl", "Δlines‰"),
                ("dp", "ΔPhong luma‰"),
                ("dc", "ΔPhong layer‰"),
                ("fh", "hatch/luma"),
                ("fhc", "hatch/layer"),
                ("fl", "lines/luma"),
                ("flc", "lines/layer"),
                ("bh", "blurred hatch/luma"),
                ("bl", "blurred lines/luma"),
                ("ph", "hatch pop"),
                ("pl", "lines pop"),
                ("mo", "max px/step"),
            ],
        )
    )
    log(
        "Δ: mean |frame-to-frame change| per step, ‰ of full scale, over the whole image. hatch/luma = flicker "
        "= mean Δhatch / mean ΔPhong (the Γ = 5 frame's luminance); /layer uses the Γ = 5 shading *coverage* "
        "layer instead (changes only at the moving outline, so it overstates).\n"
        "ratio 1: the hatching changes as much per degree as the shading; > 1: more (the hatching flickers/moves "
        "more than the shading). Thin strokes that move rigidly with the surface already give > 1, hence the "
        f"blurred ratio (σ = {SIGMA:g} px: ink-density changes only) and pop (share of ink pixels with no ink of the "
        "previous/next view within 2 × max vertex motion + 1 px: strokes appearing or vanishing rather than "
        "moving; 0 = all strokes move with the surface)."
    )
    for r in results:
        log(f"  images: {', '.join(r['files'])}")
    zoom = zoom_jump()
    log(
        "\nzoom across a power-of-two step of the seed grid (cortex, Γ = 3): change over the step / the other "
        "3 % zoom steps (1 = no jump)"
    )
    log(
        table(
            [{"fade": f"{z['level_fade']:g}", "jump": f"{z['jump']:.2f}"} for z in zoom],
            [("fade", "level_fade"), ("jump", "jump")],
        )
    )
    wall = time.perf_counter() - t_start
    log(f"wall {wall:.0f} s")
    out = write_json(
        "flicker",
        {
            "benchmark": "flicker",
            "quick": args.quick,
            **meta,
            "load_average_start": load_start,
            "load_average_end": load_avg(),
            "sigma_px": SIGMA,
            "results": results,
            "zoom": zoom,
            "wall_s": wall,
        },
    )
    log(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
