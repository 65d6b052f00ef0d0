"""
One declared layout of the compiled stepper (core/dynamics/block_layout.py) and its checks.

The generated header must match the declaration; a library built for another layout must be
refused at load time (and the Python stepper used), never read with the wrong offsets.
"""
from __future__ import annotations

import ctypes
import dataclasses
import logging

from hydroelastic_ros.core.dynamics import block_layout as bl
from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.config import validate
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import numpy as np
import pytest


@pytest.fixture(scope='module')
def basis():
    # the bare hull: the potential-flow model without the shipped viscous loads
    return dataclasses.replace(load_basis(shipped(CASE_A)), hydrodynamics=None)


@pytest.fixture(autouse=True)
def _compiled_enabled(monkeypatch):
    monkeypatch.delenv(fast.ENV_DISABLE, raising=False)


@pytest.fixture
def fresh_loader(monkeypatch):
    """Forget the cached library for one test (restored afterwards)."""
    monkeypatch.setattr(fast, '_lib', None)
    monkeypatch.setattr(fast, '_lib_error', None)


def test_header_is_generated_from_the_declaration():
    with open(bl.header_path(), encoding='utf-8') as fh:
        text = fh.read()
    assert text == bl.c_header(), ('_blockstep_layout.h differs from '
                                   'core/dynamics/block_layout.py: '
                                   'run python -m hydroelastic_ros.core.dynamics.block_layout')


def test_built_library_matches_the_declaration():
    lib = fast.load_library()
    assert lib is not None, fast.unavailable_reason()
    fast.check_layout(lib)                               # raises on any difference


def test_header_changes_with_the_declaration():
    """The header test above can fail: another declaration gives another header."""
    other = bl.CoefficientLayout(head=tuple(('DQ', 7) if n == 'DQ' else (n, w)
                                            for n, w in bl.HEAD))
    assert bl.c_header(other) != bl.c_header()
    assert other.size(3) == bl.LAYOUT.size(3) + 1
    strips = bl.CoefficientLayout(per_strip=bl.PER_STRIP[::-1])
    assert bl.c_header(strips) != bl.c_header()


@pytest.mark.parametrize('change', ['offset', 'strip', 'fin', 'flag', 'struct'])
def test_mismatched_declaration_is_caught(change):
    lib = fast.load_library()
    values = bl.layout_values()
    if change == 'offset':                   # e.g. a per-mode array moved in Python only
        layout = bl.CoefficientLayout(per_mode=(('PSI_GRAVITY', 3), ('PSI_THRUST', 6))
                                      + bl.PER_MODE[2:])
        values = bl.layout_values(layout)
    elif change == 'strip':                  # the strip arrays reordered in Python only
        values = bl.layout_values(bl.CoefficientLayout(per_strip=bl.PER_STRIP[::-1]))
    elif change == 'fin':                    # a fin-table column added in Python only
        values = bl.layout_values(bl.CoefficientLayout(per_fin=(('XX', 1),) + bl.PER_FIN))
    elif change == 'flag':
        layout = bl.CoefficientLayout(flags=(('DL', 1), ('DQ', 2), ('RESTORE', 8),
                                             ('MODAL_GRAVITY', 4)))
        values = bl.layout_values(layout)
    else:                                    # a struct field added in Python only
        block = dict(bl.STRUCTS)['hydro_block']
        structs = (('hydro_block', (('version', 'i64'),) + block), bl.STRUCTS[1])
        values = bl.layout_values(structs=structs)
    assert values != bl.layout_values()
    with pytest.raises(fast.LayoutError, match='layout (mismatch|values)'):
        fast.check_layout(lib, values)


def test_extra_or_missing_values_are_caught():
    lib = fast.load_library()
    values = bl.layout_values()
    with pytest.raises(fast.LayoutError, match='layout values'):
        fast.check_layout(lib, values + [('EXTRA', 'EXTRA', 1)])

    class Old:                               # a library built before the layout check
        pass
    with pytest.raises(fast.LayoutError, match='hydro_layout'):
        fast.check_layout(Old())


def test_mismatch_refuses_the_library_and_python_runs(basis, monkeypatch, fresh_loader,
                                                      caplog):
    wrong = [(n, e, v + 8 if n == 'C_MODAL' else v) for n, e, v in bl.layout_values()]
    monkeypatch.setattr(fast, 'layout_values', lambda: wrong)
    with caplog.at_level(logging.WARNING, logger=fast.__name__):
        assert fast.load_library() is None
    c_modal = bl.LAYOUT.head_size
    assert f'C_MODAL = {c_modal} (declared {c_modal + 8})' in fast.unavailable_reason()
    assert any('Python stepper runs instead' in r.getMessage() for r in caplog.records)
    assert not fast.available()
    st = Stepper(basis, validate({}))
    assert st.compiled is None
    s = st.advance(st.initial_state(), np.array([100.0, 0, 0, 0, 0, 0]), 5)
    assert s.step == 5 and np.all(np.isfinite(s.nu))


def test_pack_places_every_entry_at_its_declared_offset(basis):
    st = Stepper(basis, validate({'max_modes': 5, 'linear_damping': [1.0] * 6}))
    coef, flags = bl.LAYOUT.pack(st)
    L, k = bl.LAYOUT, st.n_modes
    assert coef.shape == (L.size(k),) and not coef.flags.writeable
    assert coef[L.offset['DT']] == st.dt
    assert coef[L.offset['XT']] == st.thrust_x
    np.testing.assert_array_equal(coef[L.offset['M']:L.offset['M'] + 36], st.rigid.M.ravel())
    at = L.head_size + L.mode_offset['PSI_GRAVITY'] * k
    np.testing.assert_array_equal(coef[at:at + 3 * k], st.psi_gravity.ravel())
    at = L.head_size + L.mode_offset['G2'] * k
    np.testing.assert_array_equal(coef[at:at + k], st.zoh._g2)
    assert flags == L.flag['DL'] | L.flag['RESTORE'] | L.flag['MODAL_GRAVITY']


def test_ctypes_structs_follow_the_declaration():
    for name, fields in bl.STRUCTS:
        cls = bl.ctypes_struct(name)
        assert [f for f, _ in cls._fields_] == [f for f, _ in fields]
        assert ctypes.sizeof(cls) == 8 * len(fields)       # 8-byte members, no padding


def test_command_codes_are_the_statuses_in_order():
    from hydroelastic_ros.core.dynamics import commands
    assert bl.COMMAND_CODES == (('ACCEPTED', 0), ('CLAMPED', 1), ('NONFINITE', 2),
                                ('FRAME', 3))
    assert commands.COMMAND_STATUSES == (commands.ACCEPTED, commands.CLAMPED,
                                         commands.REJECTED_NONFINITE, commands.REJECTED_FRAME)
    text = bl.c_header()
    assert '#define HYDRO_CMD_CLAMPED 1\n' in text
    assert f'#define HYDRO_CMD_TIMEOUT_TOL {(1e-12).hex()} ' in text


def test_the_header_hash_covers_what_no_compiled_value_shows(monkeypatch):
    """The timeout tolerance is a double in the header only: the text's CRC changes."""
    base = bl.layout_values()
    monkeypatch.setattr(bl, 'TIMEOUT_TOLERANCE_S', 2e-12)
    other = bl.layout_values()
    assert other[:-1] == base[:-1] and other[-1][0] == 'hash'
    assert other[-1][2] != base[-1][2]
    assert f'HYDRO_CMD_TIMEOUT_TOL {(2e-12).hex()} ' in bl.c_header()
    lib = fast.load_library()
    with pytest.raises(fast.LayoutError, match='hash'):
        fast.check_layout(lib, other)


def test_the_timeout_test_is_commands_timed_out():
    """CommandPolicy.effective times out exactly where commands.timed_out says."""
    from hydroelastic_ros.core.dynamics.commands import (CommandPolicy, timed_out,
                                                         TIMEOUT_TOLERANCE_S)
    pol = CommandPolicy(max_force_n=1.0, max_torque_nm=1.0, command_timeout_s=0.5)
    pol.hold(np.ones(6), 1.0)
    edge = 1.0 + 0.5 + TIMEOUT_TOLERANCE_S
    for t in (1.5, np.nextafter(edge, 0), edge, np.nextafter(edge, 2), 1.5 + 2e-12):
        assert (not pol.effective(t).any()) == timed_out(t - 1.0, 0.5), t
    assert not timed_out(0.5, 0.5) and timed_out(0.5 + 2e-12, 0.5)
