"""Embedded example scenes, ready to render with no download."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..scene import Scene, to_rgb
from ..stages import FILE_GAMMA


def data_path(name: str) -> Path:
    """Path of a bundled sample file (``1hvr.pdb``: HIV-1 protease with inhibitor XK2, PDB, CC0)."""
    path = Path(str(resources.files(__package__).joinpath("data").joinpath(name)))
    if not path.exists():
        raise FileNotFoundError(
            f"no bundled sample {name!r}; there is: {sorted(p.name for p in path.parent.iterdir())}"
        )
    return path


def protease(context_gamma: float = FILE_GAMMA, focus_gamma: float = 5.0) -> Scene:
    """HIV-1 protease (PDB 1HVR) as context and its inhibitor XK2 as focus — the embedded default scene.

    The two protease chains are drawn as contours (Γ = 1.2: contours and the first suggestive contours), each
    in its own ink, so the shaded inhibitor in the binding cleft shows through them.
    """
    scene = Scene()
    parts = scene.add(data_path("1hvr.pdb"), gamma=context_gamma)
    chains = [s for s in parts if s.kind == "chain"]
    ligands = [s for s in parts if s.kind == "ligand"]
    for s, (fill, ink) in zip(chains, (("#9db7d5", "#2f4f7a"), ("#d9b99b", "#7a4f24"))):
        s.color, s.line_color = to_rgb(fill), to_rgb(ink)
    for s in ligands:
        s.color, s.gamma = to_rgb("#d62728"), focus_gamma
    scene.camera.set(azimuth=90.0, elevation=10.0)
    scene.camera.fit(scene)
    return scene
