"""Plots in the form of the paper's Fig. 7 (dry vs wet mode shapes) and Fig. 8 (C_a(x))."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.modal.dofs import NDOF_NODE, W
from ..core.modal.wet_modes import ModalResult


def _figure():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _w(shape: np.ndarray) -> np.ndarray:
    w = shape[W::NDOF_NODE]
    return w / w[np.argmax(np.abs(w))]


def plot_modes(result: ModalResult, problem, out_dir: str | Path) -> list[Path]:
    """Write ``mode_shapes.png`` and ``added_mass_distribution.png``; return their paths."""
    plt = _figure()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    x = result.nodes_x
    L = x[-1] - x[0]
    xi = (x - x[0]) / L
    dry = {m.name: m for m in result.dry}
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    # (a) rigid rotation: about the dry cg and about the wet centre of the heave-pitch block
    A = result.added.rigid
    xw = -A[2, 4] / (result.mass + A[2, 2])
    axes[0].plot(xi, (x - 0.0) / np.max(np.abs(x)), label='dry (about cg)')
    axes[0].plot(xi, (x - xw) / np.max(np.abs(x - xw)), '--', label='wet')
    axes[0].set_title('(a) rigid rotation')
    for k in range(1, 4):
        ax = axes[k]
        wet = next((m for m in result.wet if m.kind == 'bending_z' and m.number == k), None)
        if wet is None:
            continue
        d = dry.get(wet.name)
        wd = _w(d.shape) if d is not None else None
        ww = _w(wet.shape)
        if wd is not None:
            if np.dot(wd, ww) < 0:
                ww = -ww
            ax.plot(xi, wd, label=f'dry {d.freq_hz:.1f} Hz')
        ax.plot(xi, ww, '--', label=f'wet {wet.freq_hz:.1f} Hz')
        ax.set_title(f'({"abcd"[k]}) bending {k}')
    for ax in axes:
        ax.axhline(0, color='0.7', lw=0.5)
        ax.set_xlabel('x / L (tail → nose)')
        ax.legend(fontsize=7)
    fig.tight_layout()
    p1 = out / 'mode_shapes.png'
    fig.savefig(p1, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for name, (xb, ca) in result.ca_distribution.items():
        ax.plot((xb - x[0]) / L, ca, 'o-', ms=3, label=name)
    ax.set_xlabel('x / L (tail → nose)')
    ax.set_ylabel('C_a(x)')
    ax.set_ylim(0, 1.2)
    ax.set_title('sectional added-mass coefficient of the wet bending modes')
    ax.legend()
    fig.tight_layout()
    p2 = out / 'added_mass_distribution.png'
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    return [p1, p2]


#: Modes of a family plot: the first of each kind (three of bending).
FAMILY_PLOT_MODES = ('bend_z_1', 'bend_z_2', 'bend_z_3', 'axial_1', 'torsion_1')


def plot_family(family, out_dir: str | Path, *, paper: bool = True) -> list[Path]:
    """
    Write ``family_frequencies.png``: wet frequency against wetted fraction.

    The first modes of each kind (bending 1–3, axial 1, torsion 1; bending_y equals
    bending_z by axisymmetry), the dry values at s = 0, and with ``paper`` the seed paper's
    Case A (s = 1) and Case B (s = 0.5) frequencies of Table 1 as open markers.
    """
    from .paper import TABLE1
    plt = _figure()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = family.wetted_fraction
    names = list(family.wet_names)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for name in FAMILY_PLOT_MODES:
        if name not in names:
            continue
        ax = axes[0] if name.startswith('bend') else axes[1]
        j = names.index(name)
        line, = ax.plot(s, family.wet_freq_hz[:, j], '.-', label=name)
        if paper and name in TABLE1:
            dry, _, fa, _, _, fb, _, _ = TABLE1[name]
            ax.plot([0.0], [dry], 's', mfc='none', color=line.get_color())
            ax.plot([1.0], [fa], 'o', mfc='none', ms=8, color=line.get_color())
            ax.plot([0.5], [fb], '^', mfc='none', ms=8, color=line.get_color())
    for ax, what in zip(axes, ('bending', 'axial and torsion')):
        if paper:
            ax.plot([], [], 's', mfc='none', color='k', label='paper dry (s = 0)')
            ax.plot([], [], 'o', mfc='none', color='k', label='paper Case A (s = 1)')
            ax.plot([], [], '^', mfc='none', color='k', label='paper Case B (s = 0.5)')
        ax.set_xlabel('wetted fraction s (tail wetted)')
        ax.set_ylabel('wet frequency (Hz)')
        ax.set_title(f'{what}, free surface {family.free_surface}')
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    p = out / 'family_frequencies.png'
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p]
