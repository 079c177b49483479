"""Margins, bandwidth and sensitivity peaks of the linearised simulated loop, per axis.

Each axis's loop is broken at the wrench channel that drives it, the other channels
closed (:meth:`quadctl.tuning.linearise.LinearLoop.loop_gain`):

=================  =====================  =======================  ==================
loop               axis                   broken at                tracked output
=================  =====================  =======================  ==================
attitude (4.2.1)   roll, pitch, yaw       L, M, N                  phi, theta, psi
position           x, y, z, yaw           M, L, T, N               x, y, z, psi
=================  =====================  =======================  ==================

(``x`` is realised through pitch and ``y`` through roll, so breaking M in position mode
gives the whole x cascade as the actuator sees it.) The frequency responses are taken on
the unit circle, ``z = exp(j w dt)``, up to the Nyquist frequency ``pi/dt``; the margins
use :func:`quadctl.tuning.metrics.margins` (the same crossover and phase-crossover
search as the thesis model). Disk margin (balanced, skew 0; Seiler, Packard and
Gahinet, IEEE CSM 2020): ``alpha = 1 / max_w |S - T| / 2`` ... precisely
``alpha = 1 / ||S - 1/2||_inf`` with the input sensitivity ``S = 1/(1 + L)``; it
guarantees simultaneous gain changes in ``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]``
and phase changes of ``± 2 atan(alpha/2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from quadctl.runtime.outdir import save_figure
from quadctl.sim.config import SimConfig
from quadctl.tuning.linearise import LinearLoop, linearise
from quadctl.tuning.metrics import Margins, margins
from quadctl.vehicle.params import VehicleParams

LOOPS = {
    "attitude": (
        ("roll", "L", "ref_phi", "phi"),
        ("pitch", "M", "ref_theta", "theta"),
        ("yaw", "N", "ref_psi", "psi"),
    ),
    "position": (
        ("x", "M", "ref_x", "x"),
        ("y", "L", "ref_y", "y"),
        ("z", "T", "ref_z", "z"),
        ("yaw", "N", "ref_psi", "psi"),
    ),
}
"""Per loop: (axis, broken channel, reference input, tracked output)."""

POINTS_PER_DECADE = 100


@dataclass(frozen=True)
class UnstablePole:
    """A closed-loop pole outside the unit circle, as a continuous-time equivalent."""

    growth_rate: float
    """``Re(ln z)/dt`` [1/s] (>= 0): the amplitude grows as ``exp(growth_rate t)``."""
    frequency: float
    """``|Im(ln z)|/dt`` [rad/s]: the frequency of the growing oscillation (0: monotonic)."""


@dataclass(frozen=True)
class AxisAnalysis:
    """Linear metrics of one axis of the sampled loop.

    Attributes
    ----------
    loop, axis, channel
        Loop name, axis and the wrench channel where it is broken.
    stable
        Every closed-loop pole of this axis's loop (the states its channel reaches and
        its command sees) strictly inside the unit circle.
    unstable_poles
        The unstable poles this axis's channel sees (largest growth rate first).
    margins
        Classical margins of ``L`` (crossover [rad/s], phase margin [deg], gain margins
        [dB], delay margin [s]).
    disk_alpha, disk_gain_margin, disk_phase_margin
        Balanced disk margin ``alpha`` [-], its gain margin [dB] and phase margin [deg].
    peak_s, peak_t
        ``||S||_inf`` and ``||T||_inf`` of the input sensitivity at the broken channel [-].
    bandwidth
        Closed-loop bandwidth [rad/s]: where ``|ref -> output|`` first falls below
        ``1/sqrt 2`` of its static gain (nan if it never does below Nyquist).
    """

    loop: str
    axis: str
    channel: str
    stable: bool
    unstable_poles: tuple[UnstablePole, ...]
    margins: Margins
    disk_alpha: float
    disk_gain_margin: float
    disk_phase_margin: float
    peak_s: float
    peak_t: float
    bandwidth: float


def frequency_grid(dt: float, lo: float = 1e-2, per_decade: int = POINTS_PER_DECADE) -> np.ndarray:
    """Log grid from ``lo`` to just below the Nyquist frequency ``pi/dt`` [rad/s]."""
    hi = 0.999 * math.pi / dt
    n = max(int(per_decade * math.log10(hi / lo)), 50)
    return np.geomspace(lo, hi, n)


def structural_reduction(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Return the states both reachable from ``b`` and seen by ``c`` through ``a``.

    Graph reachability on the pattern of entries above ``1e-13`` times the largest
    (round-off of exactly cancelling terms counts as zero): the other states do not
    affect the input-output map, e.g. delay-line entries of unused channels. The
    answer depends on the three patterns only; the last few are remembered (a tuner
    asks again for every gain set of one loop structure).
    """
    adj = np.abs(a) > 1e-13 * np.max(np.abs(a))
    reach = np.any(np.abs(b) > 1e-13 * max(np.max(np.abs(b)), 1e-300), axis=1)
    seen = np.any(np.abs(c) > 1e-13 * max(np.max(np.abs(c)), 1e-300), axis=0)
    key = (adj.shape, np.packbits(adj).tobytes(), reach.tobytes(), seen.tobytes())
    hit = _REDUCTIONS.get(key)
    if hit is None:
        hit = _REDUCTIONS[key] = _reachable_and_seen(adj, reach, seen)
        while len(_REDUCTIONS) > 64:
            _REDUCTIONS.pop(next(iter(_REDUCTIONS)))
    return hit.copy()


_REDUCTIONS: dict[tuple[Any, ...], np.ndarray] = {}


def _reachable_and_seen(adj: np.ndarray, reach: np.ndarray, seen: np.ndarray) -> np.ndarray:
    while True:
        nxt = reach | np.any(adj[:, reach], axis=1)
        if np.array_equal(nxt, reach):
            break
        reach = nxt
    while True:
        nxt = seen | np.any(adj[seen, :], axis=0)
        if np.array_equal(nxt, seen):
            break
        seen = nxt
    return np.flatnonzero(reach & seen)


def nilpotent_split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split the states into a core and a part whose block ``N`` of ``a`` is nilpotent.

    The nilpotent part is every state with a zero diagonal entry that lies on no cycle of
    the exact sparsity graph among such states: a permutation makes ``N`` strictly
    triangular, so ``N^k = 0`` exactly for some ``k <= len(part)``. The delay line (a
    shift register fed by the plant state) is of this kind; the plant, the motors and
    integrators (non-zero diagonals) form the core. The split depends on the pattern
    only; the last few are remembered.
    """
    pattern = a != 0.0
    key = (pattern.shape, np.packbits(pattern).tobytes())
    hit = _SPLITS.get(key)
    if hit is None:
        hit = _SPLITS[key] = _nilpotent_split(pattern)
        while len(_SPLITS) > 64:
            _SPLITS.pop(next(iter(_SPLITS)))
    return hit[0].copy(), hit[1].copy()


_SPLITS: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray]] = {}


def _nilpotent_split(pattern: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import scipy.sparse
    from scipy.sparse.csgraph import connected_components

    cand = np.flatnonzero(~np.diag(pattern))
    if cand.size == 0:
        return np.arange(pattern.shape[0]), cand
    sub = scipy.sparse.csr_matrix(pattern[np.ix_(cand, cand)])
    _, label = connected_components(sub, directed=True, connection="strong")
    nil = cand[np.bincount(label)[label] == 1]
    return np.setdiff1d(np.arange(pattern.shape[0]), nil), nil


DENSE_CORE = 48
"""Largest core (:func:`nilpotent_split`) solved by batched dense LU at every frequency;
a larger one is solved in Hessenberg form."""


class _DiscreteResponse:
    """Frequency response of ``(A, B, C, D, dt)`` at ``z = exp(j w dt)``.

    The states that cannot affect the map are dropped (:func:`structural_reduction`).
    The rest are split into a small core and a nilpotent part ``N`` (the delay line,
    :func:`nilpotent_split`), which is eliminated exactly: ``(zI - N)^-1 = sum_k N^k
    z^-(k+1)`` is a finite sum, so with ``R(z)`` that sum the core obeys

        (zI - A_cc - A_cn R A_nc) x_c = (B_c + A_cn R B_n) u,
        y = (C_c + C_n R A_nc) x_c + (D + C_n R B_n) u

    (Schur complement of ``zI - N``). The products ``[A_cn; C_n] N^k [A_nc, B_n]`` are
    formed once; each frequency then costs a solve of the core's size (a dozen or two
    states instead of a hundred or more). A core above :data:`DENSE_CORE` states is
    solved without the split, in Hessenberg form by Gaussian elimination with
    adjacent-row pivoting, all frequencies together (O(n^2) per frequency).
    """

    def __init__(
        self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, dt: float
    ) -> None:
        import scipy.linalg

        keep = structural_reduction(a, b, c)
        a, b, c = a[np.ix_(keep, keep)], b[keep, :], c[:, keep]
        self.d, self.dt = np.asarray(d), dt
        core, nil = nilpotent_split(a)
        self.dense = core.size <= DENSE_CORE
        if not self.dense:
            h, q = scipy.linalg.hessenberg(a, calc_q=True)
            self.h, self.b, self.c = h, q.T @ b, c @ q
            return
        n_c = core.size
        p = np.hstack([a[np.ix_(nil, core)], b[nil]])
        q = np.vstack([a[np.ix_(core, nil)], c[:, nil]])
        n = a[np.ix_(nil, nil)]
        terms = []
        while np.any(p) and len(terms) <= nil.size:  # N^k = 0 beyond the nilpotency index
            terms.append(q @ p)
            p = n @ p
        self.terms = np.stack(terms) if terms else np.zeros((0,) + (q.shape[0], p.shape[1]))
        self.n_c = n_c
        self.a_cc, self.b_c, self.c_c = a[np.ix_(core, core)], b[core], c[:, core]

    def matrix(self, w: np.ndarray) -> np.ndarray:
        """Response ``(len(w), n_out, n_in)`` at ``z = exp(j w dt)``."""
        z = np.exp(1j * np.atleast_1d(np.asarray(w, float)) * self.dt)
        if not self.dense:
            return self._hessenberg(z)
        k, n_c = self.terms.shape[0], self.n_c
        powers = np.cumprod(np.broadcast_to((1.0 / z)[:, None], (z.size, k)), axis=1)  # z^-(k+1)
        flat = self.terms.reshape(k, int(np.prod(self.terms.shape[1:])))  # k = 0: no delay line
        s = (powers @ flat).reshape((z.size,) + self.terms.shape[1:])
        m = -(self.a_cc + s[:, :n_c, :n_c])
        idx = np.arange(n_c)
        m[:, idx, idx] += z[:, None]
        x = np.linalg.solve(m, self.b_c + s[:, :n_c, n_c:])
        return (self.c_c + s[:, n_c:, :n_c]) @ x + self.d + s[:, n_c:, n_c:]

    def _hessenberg(self, z: np.ndarray) -> np.ndarray:
        n = self.h.shape[0]
        out = np.empty((z.size, self.c.shape[0], self.b.shape[1]), complex)
        if z.size < 4:  # single points (margin refinement): one LAPACK solve each
            for k, zk in enumerate(z):
                out[k] = self.c @ np.linalg.solve(zk * np.eye(n) - self.h, self.b) + self.d
            return out
        chunk = max(1, int(2e6 // max(n * n, 1)))
        for i in range(0, z.size, chunk):
            x = _hessenberg_solve(self.h, self.b, z[i : i + chunk])
            out[i : i + chunk] = np.einsum("ij,kjm->kim", self.c, x) + self.d
        return out


def _hessenberg_solve(h: np.ndarray, b: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Solve ``(z_k I - H) X_k = B`` for every ``z_k`` (``H`` upper Hessenberg)."""
    n = h.shape[0]
    m = np.broadcast_to(-h, (z.size, n, n)).astype(complex)
    idx = np.arange(n)
    m[:, idx, idx] += z[:, None]
    r = np.broadcast_to(b, (z.size,) + b.shape).astype(complex)
    rows = np.arange(z.size)
    for k in range(n - 1):
        swap = np.abs(m[:, k + 1, k]) > np.abs(m[:, k, k])
        if np.any(swap):
            sw = rows[swap]
            m[sw, k : k + 2, k:] = m[sw, k + 1 : k - 1 if k else None : -1, k:]
            r[sw, k : k + 2] = r[sw, k + 1 : k - 1 if k else None : -1]
        f = m[:, k + 1, k] / m[:, k, k]
        m[:, k + 1, k:] -= f[:, None] * m[:, k, k:]
        r[:, k + 1] -= f[:, None] * r[:, k]
    x = np.empty_like(r)
    for k in range(n - 1, -1, -1):
        acc = r[:, k] - np.einsum("zj,zjm->zm", m[:, k, k + 1 :], x[:, k + 1 :])
        x[:, k] = acc / m[:, k, k][:, None]
    return x


def _closed_loop_response(
    lin: LinearLoop, w: np.ndarray, inputs: list[str], outputs: list[str]
) -> np.ndarray:
    iu = [lin.input_names.index(n) for n in inputs]
    iy = [lin.output_names.index(n) for n in outputs]
    resp = _DiscreteResponse(lin.A, lin.B[:, iu], lin.C[iy, :], lin.D[np.ix_(iy, iu)], lin.dt)
    return resp.matrix(w)


class _LoopGain:
    """``L(e^{j w dt})`` of one broken channel, for :func:`quadctl.tuning.metrics.margins`.

    On the analysis grid it is ``1/S - 1`` of the closed loop's input sensitivity (already
    computed); elsewhere (the crossover refinement) it is evaluated from ``L``'s own
    realisation.
    """

    def __init__(self, lin: LinearLoop, channel: str, w: np.ndarray, s_in: np.ndarray) -> None:
        ss = lin.loop_gain((channel,))
        self.resp = _DiscreteResponse(ss.A, ss.B, ss.C, ss.D, lin.dt)
        self.w, self.values = w, 1.0 / s_in - 1.0

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        w = np.atleast_1d(w)
        if w.shape == self.w.shape and np.array_equal(w, self.w):
            return self.values
        return self.resp.matrix(w)[:, 0, 0]


def unstable_poles(
    lin: LinearLoop, channel: str | None = None, tol: float = 1e-9
) -> tuple[UnstablePole, ...]:
    """Closed-loop poles with ``|z| > 1 + tol``, as growth rate and frequency.

    With ``channel``, only the poles that the channel's input sensitivity sees: modal
    residue ``(c v_i)(w_i^H b)/(w_i^H v_i)`` above ``1e-8`` of the largest one (right and
    left eigenvectors ``v_i``, ``w_i`` of the states the channel reaches and sees).
    """
    import scipy.linalg

    if channel is None:
        vals = np.linalg.eigvals(lin.A)
        vals = vals[np.abs(vals) > 1.0 + tol]
    else:
        b = lin.B[:, [lin.input_names.index(f"u_{channel}")]]
        c = lin.C[[lin.output_names.index(f"cmd_{channel}")], :]
        keep = structural_reduction(lin.A, b, c)
        if keep.size == 0:
            return ()
        a_red = lin.A[np.ix_(keep, keep)]
        if np.all(np.abs(np.linalg.eigvals(a_red)) <= 1.0 + tol):  # stable: no residues needed
            return ()
        vals, left, right = scipy.linalg.eig(a_red, left=True, right=True)
        res = np.abs((c[:, keep] @ right).ravel() * (left.conj().T @ b[keep]).ravel())
        res /= np.maximum(np.abs(np.einsum("ij,ij->j", left.conj(), right)), 1e-300)
        vals = vals[(np.abs(vals) > 1.0 + tol) & (res > 1e-8 * np.max(res))]
    s = np.log(vals.astype(complex)) / lin.dt
    poles = {(round(float(p.real), 6), round(abs(float(p.imag)), 6)) for p in s}
    return tuple(UnstablePole(g, f) for g, f in sorted(poles, reverse=True))


def _disk(s_mag_minus_half: float) -> tuple[float, float, float]:
    alpha = 1.0 / s_mag_minus_half
    if alpha >= 2.0:
        return alpha, float("inf"), 90.0
    gm = 20.0 * math.log10((2.0 + alpha) / (2.0 - alpha))
    return alpha, gm, math.degrees(2.0 * math.atan(alpha / 2.0))


def _bandwidth(mag: np.ndarray, w: np.ndarray) -> float:
    dc = mag[0]
    below = np.flatnonzero(mag < dc / math.sqrt(2.0))
    if below.size == 0 or below[0] == 0:
        return float("nan")
    i = int(below[0])
    x0, x1 = math.log(w[i - 1]), math.log(w[i])
    y0, y1 = math.log(mag[i - 1] / dc), math.log(mag[i] / dc)
    lvl = -0.5 * math.log(2.0)
    return float(math.exp(x0 + (lvl - y0) * (x1 - x0) / (y1 - y0)))


def analyse_axes(lin: LinearLoop, loop: str, w: np.ndarray | None = None) -> list[AxisAnalysis]:
    """Per-axis metrics of a linearised loop (``loop``: ``"attitude"`` or ``"position"``)."""
    with threadpool_limits(limits=1, user_api="blas"):  # small matrices: threads only cost
        return _analyse_axes(lin, loop, frequency_grid(lin.dt) if w is None else w)


def _analyse_axes(lin: LinearLoop, loop: str, w: np.ndarray) -> list[AxisAnalysis]:
    axes = LOOPS[loop]
    u = [f"u_{ch}" for _, ch, _, _ in axes]
    cmd = [f"cmd_{ch}" for _, ch, _, _ in axes]
    refs = [r for _, _, r, _ in axes]
    outs = [o for _, _, _, o in axes]
    g = _closed_loop_response(lin, w, u + refs, cmd + outs)
    out = []
    for k, (axis, ch, _, _) in enumerate(axes):
        s_in = 1.0 + g[:, k, k]  # input sensitivity u -> cmd + u
        t_in = 1.0 - s_in
        tr = np.abs(g[:, len(axes) + k, len(axes) + k])
        poles = unstable_poles(lin, ch, tol=-1e-12)  # on or outside the unit circle
        mg = margins(_LoopGain(lin, ch, w, s_in), w, stable=not poles)  # unstable: DM 0
        alpha, dgm, dpm = _disk(float(np.max(np.abs(s_in - 0.5))))
        out.append(
            AxisAnalysis(
                loop=loop,
                axis=axis,
                channel=ch,
                stable=not poles,
                unstable_poles=poles,
                margins=mg,
                disk_alpha=alpha,
                disk_gain_margin=dgm,
                disk_phase_margin=dpm,
                peak_s=float(np.max(np.abs(s_in))),
                peak_t=float(np.max(np.abs(t_in))),
                bandwidth=_bandwidth(tr, w),
            )
        )
    return out


def loop_config(base: SimConfig, loop: str) -> SimConfig:
    """Return ``base`` in the mode of ``loop`` (attitude-only for ``"attitude"``)."""
    import dataclasses

    return dataclasses.replace(base, attitude_only=(loop == "attitude"))


def analyse(
    controller: Any,
    vehicle: str | VehicleParams = "flyart",
    gains: Any = None,
    config: SimConfig | None = None,
    loops: tuple[str, ...] = ("attitude", "position"),
) -> dict[str, list[AxisAnalysis]]:
    """Linearise the simulated loop (per loop mode) and analyse every axis of it."""
    base = config or SimConfig()
    return {
        lp: analyse_axes(linearise(controller, vehicle, gains, loop_config(base, lp)), lp)
        for lp in loops
    }


def _dm(delay_margin: float, stable: bool) -> str:
    """Format the DM cell [ms], 8 wide: ``none`` for an unstable loop (no delay margin)."""
    return f"{1e3 * delay_margin:8.1f}" if stable else f"{'none':>8s}"


def format_axes(results: dict[str, list[AxisAnalysis]], header: str) -> str:
    """Plain-text table of :func:`analyse` results (one row per loop and axis)."""
    lines = [header, ""]
    cols = (
        f"{'loop':9s}{'axis':6s}{'open':>5s}{'stable':>8s}{'w_c':>8s}{'PM':>8s}{'GM':>8s}"
        f"{'DM':>8s}{'disk a':>8s}{'dGM':>7s}{'dPM':>7s}{'|S|max':>8s}{'|T|max':>8s}{'BW':>8s}"
    )
    lines += [cols, f"{'':17s}{'':>5s}{'':>8s}{'rad/s':>8s}{'deg':>8s}{'dB':>8s}{'ms':>8s}"
              f"{'-':>8s}{'dB':>7s}{'deg':>7s}{'-':>8s}{'-':>8s}{'rad/s':>8s}"]  # fmt: skip
    notes = []
    for loop, axes in results.items():
        for a in axes:
            m = a.margins
            lines.append(
                f"{loop:9s}{a.axis:6s}{a.channel:>5s}{'yes' if a.stable else 'NO':>8s}"
                f"{m.crossover:8.3f}{m.phase_margin:8.2f}{m.gain_margin:8.2f}"
                f"{_dm(m.delay_margin, a.stable)}{a.disk_alpha:8.3f}{a.disk_gain_margin:7.2f}"
                f"{a.disk_phase_margin:7.2f}{a.peak_s:8.2f}{a.peak_t:8.2f}{a.bandwidth:8.3f}"
            )
            for p in a.unstable_poles:
                notes.append(
                    f"{loop} {a.axis}: unstable closed-loop pole, growth {p.growth_rate:.4g} 1/s "
                    f"at {p.frequency:.4g} rad/s ({p.frequency / (2 * math.pi):.3g} Hz)"
                )
    if notes:
        lines += [""] + list(dict.fromkeys(notes))
    lines += ["", "PM/GM/DM: phase, gain and delay margins of the loop broken at the 'open' "
              "channel (others closed; DM none: the closed loop is unstable, it has no delay "
              "margin); disk a: balanced disk margin with its gain (dGM) and "
              "phase (dPM) margins; |S|, |T|: input sensitivity peaks; BW: reference-to-output "
              "closed-loop bandwidth (-3 dB)."]  # fmt: skip
    return "\n".join(lines)


def plot_axes(lin: LinearLoop, loop: str, out_dir: Any, title: str) -> list[Any]:
    """Write Bode, Nyquist and singular-value PNGs of a loop into ``out_dir``.

    Bode and Nyquist of each axis's loop gain; the singular values of the MIMO input
    sensitivity and complementary sensitivity. Returns the paths written.
    """
    from pathlib import Path

    from quadctl.sim.plots import file_figures

    plt = file_figures()
    out = Path(out_dir)
    w = frequency_grid(lin.dt)
    axes = LOOPS[loop]
    chans = [ch for _, ch, _, _ in axes]
    g = _closed_loop_response(lin, w, [f"u_{c}" for c in chans], [f"cmd_{c}" for c in chans])
    s_mimo = np.eye(len(chans))[None] + g
    paths = []
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    figq, ax_n = plt.subplots(figsize=(7, 7))
    for k, (axis, ch, _, _) in enumerate(axes):
        lval = 1.0 / s_mimo[:, k, k] - 1.0
        ax_m.semilogx(w, 20 * np.log10(np.abs(lval)), label=f"{axis} (open at {ch})")
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(lval))), label=axis)
        ax_n.plot(lval.real, lval.imag, label=axis)
        ax_n.plot(lval.real, -lval.imag, ":", color=ax_n.lines[-1].get_color())
    ax_m.axhline(0, color="k", lw=0.6)
    ax_p.axhline(-180, color="k", lw=0.6)
    ax_m.set_ylabel("|L| [dB]")
    ax_p.set_ylabel("arg L [deg]")
    ax_p.set_xlabel("frequency [rad/s]")
    ax_m.legend()
    ax_m.set_title(f"{title}: loop gains, {loop} loop")
    fig.tight_layout()
    paths.append(out / f"{loop}_bode.png")
    save_figure(fig, paths[-1], dpi=110)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    ax_n.plot(circle.real, circle.imag, color="0.7", lw=0.6)
    ax_n.plot([-1], [0], "k+", ms=12)
    ax_n.set_xlim(-3, 2)
    ax_n.set_ylim(-3, 2)
    ax_n.set_aspect("equal")
    ax_n.set_xlabel("Re L")
    ax_n.set_ylabel("Im L")
    ax_n.legend()
    ax_n.set_title(f"{title}: Nyquist, {loop} loop")
    figq.tight_layout()
    paths.append(out / f"{loop}_nyquist.png")
    save_figure(figq, paths[-1], dpi=110)
    figs, ax_s = plt.subplots(figsize=(8, 5))
    sv_s = np.linalg.svd(s_mimo, compute_uv=False)
    sv_t = np.linalg.svd(np.eye(len(chans))[None] - s_mimo, compute_uv=False)
    ax_s.semilogx(w, 20 * np.log10(sv_s[:, 0]), label="max sigma(S_i)")
    ax_s.semilogx(w, 20 * np.log10(sv_t[:, 0]), label="max sigma(T_i)")
    ax_s.semilogx(w, 20 * np.log10(sv_s[:, -1]), "--", label="min sigma(S_i)")
    ax_s.set_xlabel("frequency [rad/s]")
    ax_s.set_ylabel("singular value [dB]")
    ax_s.legend()
    ax_s.set_title(f"{title}: MIMO input sensitivities ({', '.join(chans)}), {loop} loop")
    figs.tight_layout()
    paths.append(out / f"{loop}_sigma.png")
    save_figure(figs, paths[-1], dpi=110)
    for f in (fig, figq, figs):
        plt.close(f)
    return paths
