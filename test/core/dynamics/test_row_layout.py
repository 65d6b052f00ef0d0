"""The row codec of core/dynamics/state.py: one layout of state rows and flat output rows."""
from __future__ import annotations

from hydroelastic_ros.core.dynamics.state import (OUTPUT_FIELDS, Outputs, row_layout, RowLayout,
                                                  State, STATE_FIELDS, state_row_width)
import numpy as np
import pytest


@pytest.mark.parametrize('k', [0, 1, 5, 12])
def test_slices_tile_the_rows_in_order(k):
    lay = row_layout(k)
    sizes = lay.sizes()
    assert tuple(sizes) == OUTPUT_FIELDS
    assert list(sizes.values()) == [3, 4, 6, k, k, k, 3]
    at = 0
    for name in OUTPUT_FIELDS:
        sl = getattr(lay, name)
        assert sl.start == at and sl.step is None
        at = sl.stop
        if name == 'eta_dot':
            assert at == lay.width == 13 + 2 * k == state_row_width(k)
    assert at == lay.output_width == 16 + 3 * k
    assert row_layout(k) is lay and lay == RowLayout(k)


def test_pack_and_views_round_trip():
    k = 4
    lay = row_layout(k)
    rng = np.random.default_rng(3)
    s = State(step=7, p=rng.normal(size=3), q=rng.normal(size=4), nu=rng.normal(size=6),
              eta=rng.normal(size=k), eta_dot=rng.normal(size=k))
    row = lay.pack(s)
    assert row.shape == (lay.width,)
    assert np.array_equal(row, np.concatenate([getattr(s, f) for f in STATE_FIELDS]))
    back = lay.state(row, 7)
    for f in STATE_FIELDS:
        assert np.array_equal(getattr(back, f), getattr(s, f)) and \
            getattr(back, f).base is row                       # views, not copies
    buf = np.zeros(lay.width)
    lay.store(buf, s)
    assert np.array_equal(buf, row)
    out = Outputs(p=s.p, q=s.q, nu=s.nu, eta=s.eta, eta_dot=s.eta_dot,
                  generalized_force=rng.normal(size=k), tip_deflection=rng.normal(size=3))
    flat = lay.pack_outputs(out)
    assert np.array_equal(flat[:lay.width], row) and flat.shape == (lay.output_width,)
    o2 = lay.outputs(flat)
    for f in OUTPUT_FIELDS:
        assert np.array_equal(getattr(o2, f), getattr(out, f)), f
    rows = np.stack([flat, 2 * flat])                           # columns of stacked rows
    assert np.array_equal(rows[:, lay.tip_deflection][1], 2 * out.tip_deflection)


def test_a_negative_number_of_modes_is_refused():
    with pytest.raises(ValueError, match='number of modes'):
        RowLayout(-1)
