"""Render a fixed check set of frames to an .npz, to compare two versions of the renderer pixel by pixel.

    PYTHONPATH=/path/to/old/src python benchmarks/check_frames.py old.npz
    python benchmarks/check_frames.py new.npz
    python benchmarks/check_frames.py --compare old.npz new.npz

The set: the fsaverage5 pial cortex, the HuBMAP liver (26 structures), the protease (embedded), the SPL
structures and 16 tiles of a height field, at Γ 0 … 5 (uniform and mixed), two views, single-sampled and with
4× MSAA, 256², and the stage layers of two of them. Needs /work/shared/data for all but the protease and tiles.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np
from _common import DATA

GAMMAS = (0.0, 1.0, 1.5, 2.5, 3.5, 4.5, 5.0)
VIEWS = ({"azimuth": 30, "elevation": 15}, {"azimuth": 200, "elevation": -50})


def scenes():
    from structures import height_field, tiles

    import sline_widget as sw

    out = {"protease": sw.examples.protease()}
    if DATA.exists():
        s = sw.Scene()
        s.add(DATA / "brain_cortex_fsaverage5" / "pial_left.gii.gz")
        out["cortex"] = s
        s = sw.Scene()
        s.add(DATA / "organs_hubmap" / "VH_M_Liver.glb")
        out["liver"] = s
        s = sw.Scene()
        for p in sorted((DATA / "brain_atlas_spl_subcortical").glob("*.vtk"))[:8]:
            s.add(p)
        out["spl"] = s
    v, f = height_field(128)
    s = sw.Scene()
    for t, part in enumerate(tiles(v, f, 4)):
        s.add(part, name=f"tile_{t}")
    out["tiles"] = s
    return out


def frames():
    from sline_widget.rendering import get_renderer

    r = get_renderer()
    for name, scene in scenes().items():
        members = list(scene)
        for view in VIEWS:
            scene.camera.set(**view)
            scene.camera.fit(scene)
            for g in GAMMAS:
                for i, s in enumerate(members):
                    s.gamma = g if name != "liver" or i % 3 else min(g + 1.0, 5.0)  # mixed Γ on the liver
                    s.opacity = 1.0 if i % 4 else 0.6
                for samples in (1, 4):
                    key = f"{name}/{view['azimuth']}/{g}/{samples}"
                    yield key, r.frame(scene, 256, 256, samples=samples)
            if view is VIEWS[0] and name in ("liver", "tiles"):
                for s in members:
                    s.gamma = 3.5
                _img, layers = r.frame(scene, 256, 256, samples=1, layers=True)
                for k, v in layers.items():
                    yield f"{name}/layer/{k}", v


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+")
    p.add_argument("--compare", action="store_true")
    a = p.parse_args(argv)
    if not a.compare:
        np.savez_compressed(a.paths[0], **dict(frames()))
        return 0
    old, new = np.load(a.paths[0]), np.load(a.paths[1])
    worst = 0
    for k in old.files:
        d = np.abs(old[k].astype(int) - new[k].astype(int))
        worst = max(worst, int(d.max()))
        if d.max():
            print(f"{k}: max {d.max()}, {(d.max(-1) if d.ndim == 3 else d).astype(bool).sum()} pixels differ")
    print(
        f"{len(old.files)} frames, {sum(np.array_equal(old[k], new[k]) for k in old.files)} identical, "
        f"largest difference {worst}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
