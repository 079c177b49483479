"""Linear-loop metrics: margins, crossover, bandwidths, peaks and step response.

All frequency-domain metrics use the exact delay.  The loop gain is ``L = P C_y D``
(broken at the plant input; for a SISO loop the margins are the same at any break point).

* Gain crossovers ``|L(j w_c)| = 1`` and phase crossovers ``Im L = 0, Re L < 0`` are found
  on a dense log grid and refined with Brent's method.
* Phase margin: ``PM_i = 180 deg + arg L(j w_ci)`` wrapped to [-180, 180) at every gain
  crossover; the one of smallest magnitude is reported (as python-control does).  On a
  stable loop a negative value means a secondary crossover that phase *lead* would move
  onto -1 (resonant cascades).
* Gain margin (upper): ``-20 log10 |L|`` at the phase crossover with the largest ``|L| < 1``;
  lower gain margin (conditionally stable loops, e.g. integral action on a double
  integrator): the one with the smallest ``|L| > 1`` (a negative number of dB).
* Delay margin: ``min_i (PM_i mod 360 deg) / w_ci`` [s], the smallest extra delay that
  rotates a crossover onto -1, on a stable closed loop; an unstable loop has none: 0
  (``margins(..., stable=False)``), never the phase arithmetic of its crossovers.
* Bandwidths: ``w_BW`` where ``|T|`` first falls below ``1/sqrt 2`` (closed-loop bandwidth),
  ``w_B`` where ``|S|`` first rises to ``1/sqrt 2`` (Skogestad's sensitivity bandwidth).
* Step response of ``T`` (reference to output) through a (6, 6) Pade approximant of each
  delay (time responses need a rational model): rise time 10-90 %, time to 90 %,
  overshoot and 2 % settling time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.optimize import brentq

from quadctl.tuning.loops import Loop
from quadctl.tuning.norms import hinf_norm, log_grid
from quadctl.tuning.quasipoly import DelayTF
from quadctl.tuning.stability import rhp_root_count

PADE_ORDER_STEP = 6
"""Pade order of each delay in the step response (phase error < 1e-3 rad below 300 rad/s
for tau = 0.02 s)."""


@dataclass(frozen=True)
class Margins:
    """Classical stability margins of a loop gain.

    Attributes
    ----------
    crossover
        Gain crossover frequency w_c [rad/s] at which the phase margin is taken (nan if none).
    phase_margin
        Phase margin [deg] of smallest magnitude over the crossovers (nan without crossover).
    gain_margin
        Upper gain margin [dB] (inf if no phase crossover with ``|L| < 1``).
    phase_crossover
        Frequency of the upper gain margin [rad/s] (nan if none).
    gain_margin_low
        Lower gain margin [dB], negative (-inf if the gain can be lowered arbitrarily).
    delay_margin
        Extra loop delay tolerated [s] (inf without crossover on a stable loop; 0 if the
        closed loop is unstable).
    crossovers
        All gain crossover frequencies found [rad/s].
    """

    crossover: float
    phase_margin: float
    gain_margin: float
    phase_crossover: float
    gain_margin_low: float
    delay_margin: float
    crossovers: tuple[float, ...]


def _roots_of(f, w: np.ndarray, vals: np.ndarray) -> list[float]:  # noqa: ANN001
    """Zeros of ``f`` (callable of frequency) bracketed by sign changes of ``vals`` on ``w``."""
    out = []
    idx = np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)
    for i in idx:
        x = brentq(lambda lw: f(math.exp(lw)), math.log(w[i]), math.log(w[i + 1]), xtol=1e-12)
        out.append(math.exp(x))
    return out


def margins(loop_gain: DelayTF, w: np.ndarray, stable: bool = True) -> Margins:
    """Stability margins of ``L(s)`` on the frequency range of ``w`` [rad/s].

    Parameters
    ----------
    loop_gain
        The loop gain ``L(s)``, exact delays.
    w
        Increasing frequency grid [rad/s]; crossovers outside it are not seen.
    stable
        Whether the closed loop is stable (the caller's pole or Nyquist test). An
        unstable loop tolerates no extra delay: its delay margin is 0, whatever
        ``(PM mod 360 deg) / w_c`` would say.

    Returns
    -------
    Margins
    """

    def lval(x: float) -> complex:
        return complex(loop_gain.freqresp(np.array([x]))[0])

    lw = loop_gain.freqresp(w)
    wc = _roots_of(lambda x: math.log(abs(lval(x))), w, np.log(np.abs(lw)))
    # PM_i in [-180, 180): 180 deg + arg L(j w_ci), as python-control's stability_margins
    pms = [float(np.remainder(math.degrees(np.angle(lval(x))), 360.0) - 180.0) for x in wc]
    if wc:
        k = int(np.argmin(np.abs(pms)))
        crossover, pm = wc[k], pms[k]
        # extra delay that rotates crossover i onto -1: (PM_i mod 360 deg) / w_ci
        dm = min(math.radians(float(np.remainder(p, 360.0))) / x for p, x in zip(pms, wc))
    else:
        crossover, pm, dm = float("nan"), float("nan"), float("inf")
    if not stable:
        dm = 0.0
    im = lw.imag
    wp = [x for x in _roots_of(lambda x: lval(x).imag, w, im) if lval(x).real < 0]
    mags = [abs(lval(x)) for x in wp]
    upper = [(m, x) for m, x in zip(mags, wp) if m < 1.0]
    lower = [(m, x) for m, x in zip(mags, wp) if m > 1.0]
    if upper:
        m, x = max(upper)
        gm, wpc = -20.0 * math.log10(m), x
    else:
        gm, wpc = float("inf"), float("nan")
    gm_low = -20.0 * math.log10(min(lower)[0]) if lower else float("-inf")
    return Margins(crossover, pm, gm, wpc, gm_low, dm, tuple(wc))


@dataclass(frozen=True)
class StepMetrics:
    """Unit-step response of ``T`` (reference -> output).

    Attributes
    ----------
    rise_time
        Rise time [s]: time to first reach 90 % (0-90 %, the thesis's 4.2 reading and
        :func:`quadctl.sim.metrics.step_metrics`, the one definition); inf if never.
    overshoot
        Peak overshoot [%].
    settling_time
        2 % settling time [s] (inf if not settled within the simulated horizon).
    horizon
        Simulated time [s].
    """

    rise_time: float
    overshoot: float
    settling_time: float
    horizon: float


def step_metrics(t_cl: DelayTF, bandwidth: float, pade_order: int = PADE_ORDER_STEP) -> StepMetrics:
    """Step metrics of a stable ``T`` through a Pade approximant of each delay.

    Parameters
    ----------
    t_cl
        Complementary sensitivity ``T(s)`` (``T(0) = 1`` for these loops).
    bandwidth
        Closed-loop bandwidth [rad/s], used to pick the horizon (``60 / bandwidth``).
    pade_order
        Pade order of each delay.
    """
    num, den = t_cl.pade(pade_order)
    horizon = float(np.clip(60.0 / bandwidth, 2.0, 5000.0)) if bandwidth > 0 else 100.0
    t = np.linspace(0.0, horizon, 6001)
    _, y = signal.step((num, den), T=t)
    y = np.asarray(y, float)
    yf = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))

    from quadctl.sim.metrics import step_metrics as response_metrics

    m = response_metrics(t, y, 0.0, 0.0, yf)  # the one step-metric definition (0-90 % rise)
    rise = m["rise_time_s"] if math.isfinite(m["rise_time_s"]) else float("inf")
    ts = m["settling_time_s"] if math.isfinite(m["settling_time_s"]) else float("inf")
    return StepMetrics(rise, m["overshoot_pct"], ts, horizon)


@dataclass(frozen=True)
class LoopMetrics:
    """Everything :func:`loop_metrics` reports about one loop.

    Attributes
    ----------
    stable
        Closed-loop stability with the exact delay.
    reason
        The stability test's verdict (``"stable"``, ``"unstable"``, ...).
    margins
        Classical margins of ``L`` (None if unstable).
    bandwidth
        Closed-loop bandwidth w_BW of ``T`` [rad/s].
    bandwidth_s
        Sensitivity bandwidth w_B of ``S`` [rad/s].
    peak_so
        ``M_s = ||1/(1+L)||_inf`` [-].
    peak_t
        ``||T||_inf`` [-].
    step
        Step metrics of ``T`` (None if unstable).
    """

    stable: bool
    reason: str
    margins: Margins | None
    bandwidth: float
    bandwidth_s: float
    peak_so: float
    peak_t: float
    step: StepMetrics | None


def _first_level_crossing(mag: np.ndarray, w: np.ndarray, level: float, rising: bool) -> float:
    above = mag >= level
    idx = np.flatnonzero(above[1:] != above[:-1])
    for i in idx:
        if rising == bool(above[i + 1]):
            # interpolate in log-log
            x0, x1 = np.log(w[i]), np.log(w[i + 1])
            y0, y1 = np.log(mag[i]) - np.log(level), np.log(mag[i + 1]) - np.log(level)
            return float(np.exp(x0 - y0 * (x1 - x0) / (y1 - y0)))
    return float("nan")


def loop_metrics(loop: Loop, w: np.ndarray | None = None, with_step: bool = True) -> LoopMetrics:
    """Margins, bandwidths, peaks and step metrics of a loop (exact delays).

    Parameters
    ----------
    loop
        The loop.
    w
        Frequency grid [rad/s]; by default 1e-4 .. 1e4 rad/s at 200 points per decade.
    with_step
        Also compute the step response metrics.
    """
    if w is None:
        w = log_grid(1e-4, 1e4, 200)
    st = rhp_root_count(loop.phi, w)
    tmag = np.abs(loop.T.freqresp(w))
    smag = np.abs(loop.S.freqresp(w))
    bw = _first_level_crossing(tmag, w, 1.0 / math.sqrt(2.0), rising=False)
    bws = _first_level_crossing(smag, w, 1.0 / math.sqrt(2.0), rising=True)
    if not st.stable:
        return LoopMetrics(False, st.reason, None, bw, bws, float("inf"), float("inf"), None)
    mg = margins(loop.L, w)
    ms = hinf_norm(loop.So, None, w, stability=st).value
    mt = hinf_norm(loop.T, None, w, stability=st).value
    step = step_metrics(loop.T, bw if math.isfinite(bw) else 1.0) if with_step else None
    return LoopMetrics(True, st.reason, mg, bw, bws, ms, mt, step)
