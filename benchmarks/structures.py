"""What a structure costs: one mesh cut into pieces against the uncut mesh, atlases against their faces merged.

    python benchmarks/structures.py            # tiles and atlases, 512², samples 1 and 4 (~8 min)
    python benchmarks/structures.py --quick    # tiles only, 3 rounds (~2 min)
    python benchmarks/structures.py --passes   # also the per-pass split (Renderer.pass_times) of the last round

Scenes
* tiles: a wavy height field of 131,072 faces (a 257² grid), seen from straight above, whole and cut into 16 and
  64 square tiles that do not overlap on screen (each tile its own structure);
* atlases (from /work/shared/data): the HuBMAP liver (26 structures), the female pelvis (14) and the 17 SPL
  subcortical structures, against the same faces merged into one structure.

Every variant of a scene is drawn at each Γ in one round, the variants alternating (A, B, C, A, B, C, …), so the
ratios compare frames taken in the same machine state; the table gives each variant's median and its ratio to
the uncut or merged scene. Writes benchmarks/results/structures.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np
from _common import DATA, median, metadata, table, write_json, yardstick_ms

GAMMAS = (1.5, 2.5, 3.5, 5.0)
SIZE = 512


def height_field(n: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """A (n+1)² grid over [-1, 1]² with a few gentle waves: 2·n² faces, open, seen from above."""
    u = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(u, u, indexing="ij")
    z = 0.06 * np.sin(5 * x) * np.cos(4 * y) + 0.04 * np.sin(9 * x + 3 * y)
    vertices = np.stack([x, y, z], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + (n + 1), a + 1, a + n + 2
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return vertices, faces


def tiles(vertices, faces, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The mesh cut into k × k tiles by face centre (each a mesh of its own)."""
    centre = vertices[faces].mean(1)
    cx = np.clip(((centre[:, 0] + 1) / 2 * k).astype(int), 0, k - 1)
    cy = np.clip(((centre[:, 1] + 1) / 2 * k).astype(int), 0, k - 1)
    out = []
    for t in range(k * k):
        f = faces[cx * k + cy == t]
        used, inverse = np.unique(f, return_inverse=True)
        out.append((vertices[used], inverse.reshape(-1, 3)))
    return out


def scene_of(parts: dict, camera: dict):
    import sline_widget as sw

    scene = sw.Scene()
    for name, mesh in parts.items():
        scene.add(mesh, name=name)
    scene.camera.set(**camera)
    return scene


def merged(scene):
    """The scene's faces as one structure."""
    import sline_widget as sw

    vs, fs, offset = [], [], 0
    for s in scene:
        vs.append(s.mesh.vertices)
        fs.append(s.mesh.faces + offset)
        offset += len(s.mesh.vertices)
    out = sw.Scene()
    out.add(sw.Mesh.from_arrays(np.concatenate(vs), np.concatenate(fs), clean=False), name="merged")
    out.camera.set(**scene.camera.state())
    return out


def tile_scenes() -> tuple[dict, dict]:
    v, f = height_field()
    camera = {"azimuth": 0.0, "elevation": 89.0, "up": "z"}
    scenes = {"uncut": scene_of({"field": (v, f)}, camera)}
    for k in (4, 8):
        scenes[f"{k * k} tiles"] = scene_of({f"tile_{t}": p for t, p in enumerate(tiles(v, f, k))}, camera)
    for s in scenes.values():
        s.camera.fit(s)
    return scenes, {"baseline": "uncut"}


def atlas_scene(name: str):
    import sline_widget as sw

    scene = sw.Scene()
    if name == "liver":
        scene.add(DATA / "organs_hubmap" / "VH_M_Liver.glb")
    elif name == "pelvis":
        scene.add(DATA / "organs_hubmap" / "VH_F_Pelvis.glb")
    else:
        for path in sorted((DATA / "brain_atlas_spl_subcortical").glob("*.vtk")):
            scene.add(path)
    scene.camera.set(azimuth=30, elevation=15)
    return scene


def set_gamma(scene, gamma: float) -> None:
    for s in scene:
        s.gamma = gamma
        s.opacity = 1.0 if gamma >= 5 else 0.6


def bench(label: str, scenes: dict, baseline: str, samples: int, rounds: int, passes: bool, log) -> list[dict]:
    from sline_widget.rendering import get_renderer

    r = get_renderer()
    times = {(v, g): [] for v in scenes for g in GAMMAS}
    split = {}
    for v, s in scenes.items():  # warm: fields, buffers, targets, shader variants
        for g in GAMMAS:
            set_gamma(s, g)
            r.frame(s, SIZE, SIZE, samples=samples)
    for k in range(rounds):
        for g in GAMMAS:
            order = list(scenes)
            order = order[k % len(order):] + order[:k % len(order)]
            for v in order:
                set_gamma(scenes[v], g)
                r.ctx.finish()
                t = time.perf_counter()
                r.frame(scenes[v], SIZE, SIZE, samples=samples)
                times[(v, g)].append((time.perf_counter() - t) * 1e3)
    if passes and hasattr(r, "pass_times"):
        for v, s in scenes.items():
            for g in GAMMAS:
                set_gamma(s, g)
                with r.pass_times() as acc:
                    r.frame(s, SIZE, SIZE, samples=samples)
                split[(v, g)] = dict(acc)
    rows = []
    for v, s in scenes.items():
        for g in GAMMAS:
            ms, base = median(times[(v, g)]), median(times[(baseline, g)])
            row = {"scene": label, "variant": v, "structures": len(s), "faces": sum(len(x.mesh.faces) for x in s),
                   "gamma": g, "samples": samples, "ms": round(ms, 1), "ratio": round(ms / base, 2),
                   "all_ms": [round(x, 1) for x in times[(v, g)]]}
            if (v, g) in split:
                row["passes"] = {k: round(x, 1) for k, x in split[(v, g)].items()}
            rows.append(row)
            log(f"{label:7s} {v:9s} Γ {g:3.1f} samples {samples}: {ms:8.1f} ms  ×{ms / base:4.2f}"
                + (f"  {row['passes']}" if "passes" in row else ""))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="tiles only, 3 rounds")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--samples", type=int, nargs="+", default=[1, 4])
    p.add_argument("--atlases", nargs="*", default=["liver", "pelvis", "spl"])
    p.add_argument("--passes", action="store_true", help="also record the per-pass split")
    a = p.parse_args(argv)
    rounds = 3 if a.quick else a.rounds
    log = lambda m: print(m, flush=True)  # noqa: E731
    meta = {**metadata(), "yardstick_ms_start": yardstick_ms()}
    log(f"yardstick {meta['yardstick_ms_start']} ms")
    groups = [("tiles", *tile_scenes())]
    if not a.quick and DATA.exists():
        for name in a.atlases:
            s = atlas_scene(name)
            groups.append((name, {"structures": s, "merged": merged(s)}, {"baseline": "merged"}))
    rows = []
    for label, scenes, opts in groups:
        for samples in a.samples:
            rows += bench(label, scenes, opts["baseline"], samples, rounds, a.passes, log)
    meta["yardstick_ms_end"] = yardstick_ms()
    print(table(rows, [("scene", "scene"), ("variant", "variant"), ("structures", "n"), ("gamma", "Γ"),
                       ("samples", "samples"), ("ms", "ms"), ("ratio", "× base")]))
    print(f"yardstick {meta['yardstick_ms_start']} → {meta['yardstick_ms_end']} ms")
    path = write_json("structures", {"meta": meta, "rows": rows})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
