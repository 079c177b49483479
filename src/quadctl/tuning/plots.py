"""Singular-value plots of S, T and KS against the inverse weights (thesis Figs. 3.6-3.12).

For a SISO loop the singular value is the magnitude, so each panel shows ``|F(j w)|`` in dB
against ``1/|W(j w)|`` (the bound) and ``gamma/|W(j w)|`` (the bound scaled by the achieved
gamma), on a logarithmic frequency axis in rad/s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadctl.runtime.outdir import save_figure
from quadctl.tuning.loops import Loop
from quadctl.tuning.norms import log_grid
from quadctl.tuning.weights import WeightSet

_TITLES = {
    "S": "Sensitivity S (reference to error)",
    "T": "Complementary sensitivity T (reference to output)",
    "KS": "Control sensitivity KS (reference to control)",
}
_UNITS = {
    "attitude": {"S": "[dB]", "T": "[dB]", "KS": "[dB re 1 rad/s^2 per rad]"},
    "position": {"S": "[dB]", "T": "[dB]", "KS": "[dB re 1 m/s^2 per m]"},
}


def plot_sigma(
    loop: Loop,
    weights: WeightSet,
    path: str | Path,
    *,
    title: str,
    kind: str = "attitude",
    gammas: dict[str, float] | None = None,
    reference: Loop | None = None,
    cascade: Loop | None = None,
    w: np.ndarray | None = None,
) -> Path:
    """Write a PNG with one panel per requirement: sigma(F) against 1/|W| (dB vs rad/s).

    Parameters
    ----------
    loop
        The tuned loop.
    weights
        Its weights (requirements without a weight get no bound line).
    path
        Output file (PNG).
    title
        Figure title.
    kind
        ``"attitude"`` or ``"position"`` (units of KS).
    gammas
        Achieved gamma per requirement; adds the dotted ``gamma/|W|`` line.
    reference
        Optional second loop (e.g. the thesis gains), drawn thin and grey.
    cascade
        Optional: the tuned position loop closed around the real attitude loop (x/y),
        drawn dash-dotted, to show what the unit-gain tuning model hides.
    w
        Frequency grid [rad/s].

    Returns
    -------
    Path
        The written file.
    """
    from quadctl.sim.plots import file_figures

    plt = file_figures()
    if w is None:
        freqs = [sp.w for sp in weights.specs.values() if sp is not None] or [1.0]
        w = log_grid(min(freqs) * 1e-2, max(freqs) * 1e2, 150)
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 9.0), sharex=True)
    for ax, name in zip(axes, ("S", "T", "KS")):
        f = np.abs(loop.closed_loop(name).freqresp(w))
        ax.semilogx(w, 20 * np.log10(f), lw=2.0, color="C0", label=f"sigma({name}), tuned")
        if reference is not None:
            fr = np.abs(reference.closed_loop(name).freqresp(w))
            ax.semilogx(
                w, 20 * np.log10(fr), lw=1.0, color="0.45", label=f"sigma({name}), thesis gains"
            )
        if cascade is not None:
            fc = np.abs(cascade.closed_loop(name).freqresp(w))
            ax.semilogx(
                w,
                20 * np.log10(fc),
                "-.",
                lw=1.2,
                color="C2",
                label=f"sigma({name}), tuned, real cascade",
            )
        wt = getattr(weights, name)
        if wt is not None:
            inv = 1.0 / wt.mag(w)
            ax.semilogx(
                w,
                20 * np.log10(inv),
                "--",
                color="C3",
                lw=1.5,
                label=f"1/|W_{name[0] if name != 'KS' else 'K'}|",
            )
            if gammas and name in gammas and np.isfinite(gammas[name]):
                g = gammas[name]
                ax.semilogx(
                    w,
                    20 * np.log10(g * inv),
                    ":",
                    color="C3",
                    lw=1.0,
                    label=f"gamma/|W| (gamma = {g:.3f})",
                )
        lo, hi = ax.get_ylim()
        ax.set_ylim(max(lo, hi - 100.0), hi)  # keep 100 dB: the roll-off tail is not the point
        ax.set_title(_TITLES[name], fontsize=10)
        ax.set_ylabel(f"magnitude {_UNITS[kind][name]}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("frequency [rad/s]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    p = Path(path)
    save_figure(fig, p, dpi=110)
    plt.close(fig)
    return p
