"""Γ → the transition values and thresholds of every Sline stage (paper Eqs. 7–10, 12; docs/algorithms.md §5–7).

One small pure module shared by the renderer (as shader uniforms) and the tests. Angles are in radians;
``t_d`` is dimensionless and is divided by F² where it is used, so thresholds do not depend on the units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GAMMA_MIN, GAMMA_MAX = 0.0, 5.0
STAGE_NAMES = ("silhouette", "contours", "suggestive", "hatching", "shaded")  # at Γ = 0, 1, 2, 3 and 4–5

# [choice] docs/algorithms.md §5: not given in the paper, chosen on the shared data
THETA_C_MIN = math.radians(15.0)
T_D_MIN = 1.0
# Eq. 8's width, in screen units: a share of the frame's height, times the structure's `line_width` factor.
# [choice] docs/algorithms.md §4: the paper's width · F made a ligand's lines sub-pixel and a large part's
# 4–10 px and heavier as the camera zoomed in; in screen units every structure's lines are alike, keep their
# width in pixels while zooming and scale with the output, so a 2400-px export is a 512-px frame's picture
# drawn finer, not with thinner lines. 0.003 is the 1.4–1.5 px a structure filling a 512² frame had.
LINE_WIDTH = 0.003
# [choice] docs/algorithms.md §5: a suggestive contour whose chain is shorter on screen than the first of these
# (in line widths) is not drawn, and fades in up to the second: Eq. 9's thresholds leave marching-cubes meshes
# (the SPL parcels) a dust of fragments a few pixels long
SUGGESTIVE_FADE = (5.0, 10.0)
# line-search hatching (§3.4): cell size cs in units of F, the contact factor β, the damping τ_w of
# Algorithm 1, how far the search reaches in cell sizes, the share of each power-of-two level of the cell
# size over which the seeds fade to the next level's (the paper's proposal against popping; 0 switches at
# once), the strokes' core in line widths (`line_pixels`) and the share of the reach over which a stroke
# narrows to its tip. [choice] docs/algorithms.md §6: none but β is given in the paper; these read well on the
# shared organ, brain and protein surfaces.
HATCH = {"cell": 1 / 30, "beta": 1.8, "tau_w": 0.1, "reach": 1.5, "level_fade": 0.5, "width": 1.25, "taper": 1.0}
HATCH_STYLES = ("lines", "stipple")
# the Γ of a structure loaded from a file unless one is given: contours with a trace of suggestive contours, the
# chains of the README's first picture (`sline-widget demo`), not the plain Phong of Γ = 5
FILE_GAMMA = 1.2


def line_pixels(full_height: int, factor: float = 1.0) -> float:
    """The line width in pixels (Eq. 8's `width`, at T = 1) in a frame `full_height` pixels high, for a structure
    of `line_width` `factor`."""
    return LINE_WIDTH * full_height * factor


def check_gamma(value, what: str = "gamma") -> float:
    """Γ as a float clamped to [0, 5]; NaN or something that is not a number is an error."""
    if isinstance(value, bool) or (not isinstance(value, (int, float)) and not hasattr(value, "__float__")):
        raise ValueError(f"{what} must be a number in [0, 5], got {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number in [0, 5], got {value!r}") from None
    if math.isnan(value):
        raise ValueError(f"{what} is NaN; give a number in [0, 5]")
    return min(max(value, GAMMA_MIN), GAMMA_MAX)


def _clamp01(x: float) -> float:
    return min(max(x, 0.0), 1.0)


@dataclass(frozen=True)
class Stages:
    """Everything one structure's Γ decides.

    T_S, T_C, T_SC, T_H, T_P : transition values in [0, 1] (Eq. 7)
    fade : for Γ > 4 the illustrative layers fade out; O_pm = (1 − fade)·O_p + fade (Eq. 12)
    theta_c_sc, t_d : suggestive-contour gates, conditions 3 and 2 (Eq. 9); t_d is divided by F²
    theta_c_h, theta_c_p : angular windows of hatching (Eq. 10) and Phong opacity (Eq. 11)
    T_P_eq11 : the T_P that Eq. 11's O_p is evaluated at: √T_P up to Γ = 4, then 1 (see `stages`)
    solid : how far a structure of opacity 1 is opaque whatever O_pm says: Γ − 3 in [0, 1], so from Γ = 4 on
        nothing behind it shows through (see `stages`)
    """

    gamma: float
    T_S: float
    T_C: float
    T_SC: float
    T_H: float
    T_P: float
    fade: float
    theta_c_sc: float
    t_d: float
    theta_c_h: float
    theta_c_p: float
    T_P_eq11: float
    solid: float

    @property
    def silhouettes(self) -> bool:
        return self.T_S > 0

    @property
    def contours(self) -> bool:
        return self.T_C > 0

    @property
    def suggestive(self) -> bool:
        return self.T_SC > 0 and self.theta_c_sc < math.pi / 2

    @property
    def hatching(self) -> bool:
        return self.T_H > 0

    @property
    def fills(self) -> bool:
        """Whether the structure covers what is behind it at all (Phong or hatching)."""
        return self.T_P > 0 or self.T_H > 0 or self.fade > 0

    @property
    def plain_phong(self) -> bool:
        """Γ = 5: exactly the plain Phong render, no other pass."""
        return self.fade >= 1.0


def stages(gamma, theta_c_min: float = THETA_C_MIN, t_d_min: float = T_D_MIN, t_d_max: float | None = None) -> Stages:
    """The stage values of Γ (clamped to [0, 5]).

    t_d_max : Eq. 9 as printed reads t_d = (1 − T_SC)·t_d,min + t_d,min, a lerp from 2·t_d,min down to
        t_d,min; it is exposed in case a "max" was lost in the paper's typesetting (docs/algorithms.md §7).
    """
    g = check_gamma(gamma)
    if g <= 4.0:
        T_S, T_C, T_SC, T_H, T_P, fade = 1.0, _clamp01(g), _clamp01(g - 1), _clamp01(g - 2), _clamp01(g - 3), 0.0
    else:
        fade = _clamp01(g - 4)
        T_S = T_C = T_SC = T_H = T_P = 1.0 - fade
    t_d_max = 2.0 * t_d_min if t_d_max is None else t_d_max
    half_pi = math.pi / 2
    # [choice] Eq. 12 weights the Γ = 4 Phong opacity: above Γ = 4, O_p keeps T_P = 1 (its window and w_k) and
    # the falling T_P only weights it, so O_pm = T_P·O_p + (1 − T_P) moves linearly to 1. Evaluated at the
    # falling T_P, Eq. 11 narrows Phong's window again while Eq. 12 raises its floor, and the picture changed
    # ~5× faster just before Γ = 5 than just after Γ = 4 (benchmarks/sweep.py on the cortex).
    # [choice] below Γ = 4, Eq. 11 at √T_P: evaluated at T_P itself, the Phong fade-in changes the picture
    # ever faster through the stage (per 0.02 of Γ 0.03 → 0.57 of 255 on the cortex, 0.01 → 0.65 on the liver,
    # benchmarks/sweep.py) and then drops to the even 0.33–0.38 of the last stage; at √T_P it runs at about
    # 0.35 throughout on both and on into Γ > 4 without a kink. Γ = 3 and Γ = 4 stay as they were.
    T_P_eq11 = 1.0 if fade > 0 else math.sqrt(T_P)
    # [choice] Eq. 12 keeps O_pm = 0.5 + 0.5·O_p at Γ 4.5: a focus of opacity 1 stays see-through up to Γ = 5.
    # Here its fill becomes opaque as Phong fades in, O_pm → mix(O_pm, 1, solid·opacity) with solid = Γ − 3,
    # so from Γ = 4 on nothing behind it shows through and the sweep has no jump; below Γ = 4 the paper's
    # see-through blend stays, weakened toward Γ = 4, and a lower opacity keeps more of it.
    solid = _clamp01(g - 3)
    return Stages(
        gamma=g,
        T_S=T_S,
        T_C=T_C,
        T_SC=T_SC,
        T_H=T_H,
        T_P=T_P,
        fade=fade,
        theta_c_sc=half_pi - (half_pi - theta_c_min) * T_SC,
        t_d=(1 - T_SC) * t_d_max + T_SC * t_d_min,
        theta_c_h=half_pi * (1 - T_H),
        theta_c_p=half_pi * (1 - T_P_eq11),
        T_P_eq11=T_P_eq11,
        solid=solid,
    )


def stage_name(gamma) -> str:
    """The label a slider shows at Γ: the stage coming in (0 silhouette, (0, 1] contours, (1, 2] suggestive,
    (2, 3] hatching, above 3 shaded)."""
    g = check_gamma(gamma)
    return STAGE_NAMES[0 if g == 0 else min(math.ceil(g), 4)]
