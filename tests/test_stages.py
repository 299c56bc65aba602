import math

import numpy as np
import pytest

from sline_widget.stages import check_gamma, stage_name, stages


def T(s):
    return (s.T_S, s.T_C, s.T_SC, s.T_H, s.T_P)


def test_parameter_mapping_of_algorithms_8():
    assert T(stages(1.5)) == (1, 1, 0.5, 0, 0)
    assert T(stages(4.5)) == (0.5,) * 5
    s5 = stages(5)
    assert T(s5) == (0,) * 5 and s5.fade == 1 and s5.plain_phong


def test_eq7_below_four():
    for g in np.linspace(0, 4, 41):
        s = stages(g)
        assert s.T_S == 1 and s.fade == 0
        assert pytest.approx(min(max(g, 0), 1)) == s.T_C
        assert pytest.approx(min(max(g - 1, 0), 1)) == s.T_SC
        assert pytest.approx(min(max(g - 2, 0), 1)) == s.T_H
        assert pytest.approx(min(max(g - 3, 0), 1)) == s.T_P


def test_no_suggestive_contours_up_to_gamma_one():
    for g in (0, 0.5, 1.0):
        s = stages(g)
        assert s.theta_c_sc == pytest.approx(math.pi / 2) and not s.suggestive
    assert stages(1.01).suggestive


def test_eq9_and_eq10_thresholds():
    s = stages(2.0, theta_c_min=math.radians(15), t_d_min=1.0)
    assert s.theta_c_sc == pytest.approx(math.radians(15)) and s.t_d == pytest.approx(1.0)
    assert stages(1.0).t_d == pytest.approx(2.0)  # t_d = (2 − T_SC)·t_d,min
    assert stages(1.0, t_d_max=5.0).t_d == pytest.approx(5.0)
    assert stages(2.5).theta_c_h == pytest.approx(math.pi / 4)
    # below Γ = 4 Eq. 11 is evaluated at √T_P, so the Phong fade-in changes the picture evenly
    assert stages(3.25).T_P == 0.25 and stages(3.25).T_P_eq11 == pytest.approx(0.5)
    assert stages(3.25).theta_c_p == pytest.approx(math.pi / 4)
    assert stages(3.0).T_P_eq11 == 0.0 and stages(4.0).T_P_eq11 == 1.0
    # above Γ = 4 Eq. 12 weights the Γ = 4 Phong opacity: Eq. 11 stays at T_P = 1 while T_P falls
    assert stages(4.5).T_P == 0.5 and stages(4.5).T_P_eq11 == 1.0 and stages(4.5).theta_c_p == 0.0


def test_which_passes_gamma_needs():
    assert not stages(0).fills and stages(0).silhouettes and not stages(0).contours
    assert stages(1).contours and not stages(1).suggestive and not stages(1).fills
    assert stages(2.5).hatching and stages(2.5).fills
    assert stages(3.5).fills


def test_gamma_is_clamped_and_checked():
    assert check_gamma(-2) == 0 and check_gamma(9) == 5 and check_gamma(np.float32(2.5)) == 2.5
    for bad in (float("nan"), "2", None, True, [1]):
        with pytest.raises(ValueError, match="gamma"):
            check_gamma(bad)


def test_stage_names_for_sliders():
    assert [stage_name(g) for g in (0, 1, 2, 3, 4, 5)] == [
        "silhouette",
        "contours",
        "suggestive",
        "hatching",
        "shaded",
        "shaded",
    ]
    assert [stage_name(g) for g in (0.01, 0.5, 1.5, 2.5, 3.5)] == [
        "contours",
        "contours",
        "suggestive",
        "hatching",
        "shaded",
    ]
