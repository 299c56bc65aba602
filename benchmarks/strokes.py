"""Hatching strokes as pen work (issue 17, paper §3.4 and Fig. 6b): the shape of the strokes in the hatching layer.

    python benchmarks/strokes.py               # capsule from below at 1200² and 2048², cortex at 1200²
    python benchmarks/strokes.py --quick       # capsule at 1200² only
    python benchmarks/strokes.py --tag before  # results/strokes_before.json (compare two checkouts by PYTHONPATH)

Meshes: the HuBMAP male liver's `VH_M_liver_capsule` alone (the other structures of VH_M_Liver.glb removed,
camera fitted to it) seen from below (azimuth 200°, elevation −50°), and the fsaverage5 left pial surface
(azimuth 270°, elevation 10°), both at Γ = 3 (hatching fully on, no Phong), 4× MSAA, the hatching layer
(`sw.render(..., layers=True)`, ink coverage) measured. The ink is divided by its local maximum (a 4 × stroke
width window), so the hatch opacity O_h, which varies over the surface, does not count as the strokes' profile.

* profile — from points on stroke centre lines (maxima of the ink across the local stroke direction, from the
  ink's structure tensor), the ink sampled across the stroke and averaged: `core` is the share of that ink
  within the core of the line-width rule (HATCH["width"] · line_pixels, ±half of it + ½ px of anti-aliasing),
  `halo` the share beyond it out to 3 widths: ink in cores, not in halos.
* grey — the share of all ink in pixels between 15 % and 85 % of the local maximum: halo bands and terraced grey
  levels (an anti-aliased edge of a thin stroke holds some too).
* stairs — the share of stroke-edge points with a stair step: where the ink crosses half its local maximum,
  the sub-pixel crossing positions of three consecutive rows (columns, for edges nearer horizontal) bend by
  more than half a pixel. An anti-aliased edge moves smoothly from row to row; an aliased one in whole pixels.
* spacing — the coefficient of variation (std / mean) of the distances between neighbouring stroke centres along
  lines across the strokes: even spacing gives a low value.

Writes benchmarks/results/strokes[_TAG].json and, per render, strokes[_TAG]_<name>.png (the hatching layer, ink
dark) and a crop of it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from _common import DATA, RESULTS, metadata, table, write_json

PIAL = DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz"
LIVER = DATA / "organs_hubmap" / "VH_M_Liver.glb"
LIVER_PART = "VH_M_liver_capsule"


def scene_of(which: str):
    import sline_widget as sw

    scene = sw.Scene()
    if which == "capsule":
        scene.add(str(LIVER))
        for n in list(scene.names):
            if n != LIVER_PART:
                scene.remove(n)
        scene[LIVER_PART].gamma = 3.0
        scene.camera.fit(scene)
        scene.camera.set(azimuth=200, elevation=-50)
    else:
        scene.add(str(PIAL), gamma=3.0)
        scene.camera.set(azimuth=270, elevation=10)
    return scene


def stroke_width(size: int) -> float:
    """The strokes' core in pixels by the line-width rule, in a frame `size` high."""
    from sline_widget.stages import HATCH, line_pixels

    return HATCH.get("width", 1.25) * line_pixels(size)


def normalised(ink: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """The ink (0–1) divided by its local maximum, and that maximum."""
    from scipy import ndimage

    x = ink.astype(np.float64) / 255
    m = ndimage.maximum_filter(x, size=max(int(4 * width) | 1, 5))
    return np.where(m > 0, x / np.maximum(m, 1e-9), 0.0), m


def orientation(x: np.ndarray, sigma: float) -> np.ndarray:
    """The unit direction across the strokes (the dominant gradient direction of the smoothed structure
    tensor), (h, w, 2) as (dy, dx)."""
    from scipy import ndimage

    gy, gx = ndimage.sobel(x, 0), ndimage.sobel(x, 1)
    jyy, jxx, jxy = (ndimage.gaussian_filter(a, sigma) for a in (gy * gy, gx * gx, gx * gy))
    theta = 0.5 * np.arctan2(2 * jxy, jxx - jyy)  # angle of the dominant gradient from the x axis
    return np.stack([np.sin(theta), np.cos(theta)], -1)


def _nearest(pos: np.ndarray, ys: np.ndarray, xs: np.ndarray, dy: int) -> np.ndarray:
    """For each crossing (ys, xs), the position of a crossing of the same kind in the row dy away within a
    pixel of it (NaN where there is none)."""
    best = np.full(len(ys), np.nan)
    yy = ys + dy
    ok = (yy >= 0) & (yy < pos.shape[0])
    for dx in (0, -1, 1):
        xx = np.clip(xs + dx, 0, pos.shape[1] - 1)
        cand = np.where(ok, pos[np.clip(yy, 0, pos.shape[0] - 1), xx], np.nan)
        take = np.isnan(best) & ~np.isnan(cand)
        best[take] = cand[take]
    return best


def stairs(n: np.ndarray, m: np.ndarray, level: float = 0.5, floor: float = 0.2) -> tuple[float, int]:
    """(share of edge points with a stair step, number of edge points) of the level set `level` of the
    normalised ink `n`, where the local maximum `m` is at least `floor`."""
    found = total = 0
    for img, mm in ((n, m), (n.T, m.T)):  # rows (near-vertical edges), then columns
        a, b = img[:, :-1], img[:, 1:]
        for cross in ((a < level) & (b >= level), (a >= level) & (b < level)):
            cross &= (mm[:, :-1] >= floor) & (mm[:, 1:] >= floor)
            pos = np.full(a.shape, np.nan)
            with np.errstate(invalid="ignore", divide="ignore"):
                frac = (level - a) / (b - a)
            ys, xs = np.nonzero(cross)
            pos[ys, xs] = xs + frac[ys, xs]
            up, here, down = _nearest(pos, ys, xs, -1), pos[ys, xs], _nearest(pos, ys, xs, 1)
            ok = ~np.isnan(up) & ~np.isnan(down) & (np.abs(down - up) <= 2)  # steeper edges: the other pass
            bend = np.abs(up - 2 * here + down)[ok]
            found += int((bend > 0.5).sum())
            total += int(ok.sum())
    return (found / total if total else float("nan")), total


def across(n: np.ndarray, m: np.ndarray, width: float, floor: float = 0.2, step: int = 6):
    """Ink sampled across the strokes from a grid of points: (mean profile over offsets −R…R at stroke centres,
    offsets, coefficient of variation of the spacings between neighbouring stroke centres, number of spacings)."""
    from scipy import ndimage

    normal = orientation(n, max(width, 2.0))
    half = int(np.ceil(max(12 * width, 24)))
    t = np.arange(-half, half + 1, 0.5)
    ys, xs = np.mgrid[step // 2 : n.shape[0] : step, step // 2 : n.shape[1] : step]
    keep = m[ys, xs] >= floor
    ys, xs = ys[keep], xs[keep]
    d = normal[ys, xs]
    py = ys[:, None] + t[None, :] * d[:, 0:1]
    px = xs[:, None] + t[None, :] * d[:, 1:2]
    lines = ndimage.map_coordinates(n, [py.ravel(), px.ravel()], order=1, mode="constant").reshape(py.shape)
    # stroke centres: maxima above half the local maximum, at least a stroke width apart
    peak = (lines[:, 1:-1] >= 0.5) & (lines[:, 1:-1] >= lines[:, :-2]) & (lines[:, 1:-1] > lines[:, 2:])
    r = int(np.ceil(3 * width)) * 2  # in half-pixel samples: ±3 widths
    centre = len(t) // 2
    profiles, spacings = [], []
    for i in range(len(lines)):
        idx = np.nonzero(peak[i])[0] + 1
        if len(idx) == 0:
            continue
        merged = [idx[0]]
        for j in idx[1:]:
            if (j - merged[-1]) * 0.5 >= width:
                merged.append(j)
        idx = np.array(merged)
        spacings += list(np.diff(idx) * 0.5)
        near = idx[np.argmin(np.abs(idx - centre))]  # the stroke nearest the grid point, once per point
        if r <= near < len(t) - r:
            profiles.append(lines[i, near - r : near + r + 1])
    prof = np.mean(profiles, axis=0) if profiles else np.zeros(2 * r + 1)
    offs = np.arange(-r, r + 1) * 0.5
    sp = np.array(spacings)
    cv = float(sp.std() / sp.mean()) if len(sp) > 1 else float("nan")
    return prof, offs, cv, len(sp)


def measure(ink: np.ndarray, size: int) -> dict:
    w = stroke_width(size)
    n, m = normalised(ink, w)
    share, edges = stairs(n, m)
    prof, offs, cv, count = across(n, m, w)
    core = np.abs(offs) <= w / 2 + 0.5
    total = prof.sum()
    visible = m >= 0.2
    x = ink.astype(np.float64) / 255
    grey = visible & (n > 0.15) & (n < 0.85)
    return {
        "stroke_width_px": w,
        "ink_mean": float(x.mean()),
        "profile_core_share": float(prof[core].sum() / total) if total else float("nan"),
        "profile_halo_share": float(prof[~core].sum() / total) if total else float("nan"),
        "profile": {"offsets_px": offs.tolist(), "ink": [round(float(v), 4) for v in prof]},
        "grey_share": float(x[grey].sum() / max(x[visible].sum(), 1e-9)),
        "stair_share": share,
        "edge_points": edges,
        "spacing_cv": cv,
        "spacings": count,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the capsule at 1200² only")
    ap.add_argument("--tag", default="", help="suffix of the output files")
    args = ap.parse_args()
    from PIL import Image

    import sline_widget as sw

    cases = [("capsule", 1200)] if args.quick else [("capsule", 1200), ("capsule", 2048), ("cortex", 1200)]
    suffix = f"_{args.tag}" if args.tag else ""
    RESULTS.mkdir(parents=True, exist_ok=True)
    rows, out = [], {"meta": metadata(), "sline_widget": sw.__file__, "cases": []}
    for which, size in cases:
        scene = scene_of(which)
        t = time.perf_counter()
        _, layers = sw.render(scene, size, size, layers=True)
        seconds = time.perf_counter() - t
        ink = layers["hatching"]
        res = {"mesh": which, "size": size, "render_s": seconds, **measure(ink, size)}
        path = RESULTS / f"strokes{suffix}_{which}_{size}.png"
        Image.fromarray(255 - ink).save(path)
        res["image"] = str(path)
        out["cases"].append(res)
        rows.append(
            {
                "render": f"{which} {size}²",
                "width": f"{res['stroke_width_px']:.1f}",
                "core": f"{res['profile_core_share']:.2f}",
                "halo": f"{res['profile_halo_share']:.2f}",
                "grey": f"{res['grey_share']:.2f}",
                "stairs": f"{res['stair_share']:.3f}",
                "cv": f"{res['spacing_cv']:.2f}",
                "ink": f"{1000 * res['ink_mean']:.1f}",
            }
        )
    print(f"hatching strokes at Γ = 3 ({sw.__file__})")
    columns = [("render", "render"), ("width", "width px"), ("core", "core"), ("halo", "halo"), ("grey", "grey")]
    columns += [("stairs", "stairs"), ("cv", "spacing cv"), ("ink", "ink‰")]
    print(table(rows, columns))
    print("core/halo: shares of the mean across-stroke ink within/beyond the line-width rule's core;")
    print("grey: ink in pixels at 15–85 % of the local maximum; stairs: edge points with a stair step.")
    path = write_json(f"strokes{suffix}", out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
