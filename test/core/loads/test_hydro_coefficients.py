"""Semi-empirical hull coefficients against hand values of their sources' formulas."""
from __future__ import annotations

import math

from hydroelastic_ros.core.loads import hydro_coefficients as hc
import pytest


def test_ittc57_at_re_1e7_is_0p003():
    # 0.075 / (7 - 2)^2
    assert hc.ittc57_friction(1e7) == pytest.approx(0.003, rel=1e-14)


def test_hoerner_form_factor_at_fineness_4():
    # 1 + 1.5 * 0.25^1.5 + 7 * 0.25^3 = 1 + 0.1875 + 0.109375
    assert hc.hoerner_form_factor(4.0) == pytest.approx(1.296875, rel=1e-14)


def test_base_drag_flat_tail_and_closed_tail():
    assert hc.base_drag_coefficient(1.0, 0.09) == pytest.approx(0.029 / 0.3, rel=1e-14)
    assert hc.base_drag_coefficient(0.0, 0.09) == 0.0


def test_axial_cd_of_a_closed_body_is_friction_times_form_factor():
    parts = hc.axial_drag_coefficient(length=4.0, diameter=1.0, wetted_area=10.0,
                                      base_diameter=0.0, reynolds=1e7)
    assert parts['cd'] == pytest.approx(0.003 * 1.296875 * 10.0 / (math.pi / 4), rel=1e-13)
    assert parts['base_cd'] == 0.0


def test_crossflow_eta_table_and_cdc():
    assert hc.crossflow_eta(5.0) == pytest.approx(0.62)
    assert hc.crossflow_eta(7.5) == pytest.approx(0.64)
    assert hc.crossflow_eta(2.0) == pytest.approx(0.62)       # held below l/d = 5
    assert hc.crossflow_cdc(10.0) == pytest.approx(0.66 * 1.2)


def test_helmbold_limits_and_a_hand_value():
    assert hc.helmbold_lift_slope(2.0) == pytest.approx(4 * math.pi / (2 + math.sqrt(8)))
    a = 1e-3      # slender wing (Jones): pi A / 2
    assert hc.helmbold_lift_slope(a) == pytest.approx(math.pi * a / 2, rel=1e-3)
    big = 1e4     # lifting line (Prandtl): 2 pi A / (A + 2) -> 2 pi
    assert hc.helmbold_lift_slope(big) == pytest.approx(2 * math.pi * big / (big + 2), rel=1e-4)


def test_jorgensen_slope_and_fin_cd0():
    assert hc.jorgensen_lift_slope(0.5, 0.5) == 2.0
    assert hc.jorgensen_lift_slope(0.0, 0.5) == 0.0
    tc = hc.FIN_THICKNESS_RATIO
    assert hc.fin_cd0(1e7) == pytest.approx(2 * 0.003 * (1 + 2 * tc + 60 * tc ** 4))


@pytest.mark.parametrize('fn,arg', [(hc.ittc57_friction, -1.0), (hc.hoerner_form_factor, 0.0),
                                    (hc.crossflow_eta, float('nan')),
                                    (hc.helmbold_lift_slope, float('inf'))])
def test_bad_arguments_raise(fn, arg):
    with pytest.raises(ValueError):
        fn(arg)
