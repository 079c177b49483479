"""Time-domain tuning through the differentiable simulator, with margin constraints.

docs/design.md, section 5 ("gradients through whole rollouts for time-domain tuning with
margin constraints"); docs/tuning.md, section 11.

The gains ``p`` named by the caller are tuned to minimise a tracking loss over a set of
flights (:class:`TrajectoryCase`: a reference, an initial state, a disturbance, a loop
mode), each flown by the simulator's own rollout (:func:`quadctl.sim.loop.build_rollout`):

    J(p) = (1/S) sum_s  MSE_s(p) / MSE_s(p_0)                          (normalised loss)
    MSE_s = mean over the log of ||x - x_d||^2   [m^2]   (position cases)
          = mean over the log of ||wrap(eta - eta_d)||^2   [rad^2]   (attitude-only cases)

so every case starts at 1 whatever its units. The parameters are ``theta = log p`` (gains
stay positive) and ``dJ/dtheta`` is the exact derivative of the whole rollout by
automatic differentiation, in forward mode (one ``jax.jvp`` per tuned gain, about the cost
of two rollouts each) or in reverse mode (one ``jax.value_and_grad`` for every gain, the
periods of each log sample under ``jax.checkpoint``: a few rollouts' cost whatever the
number of gains, but a longer compilation). The update is Adam (``optax.adam``) on
``theta``.

Tuning must not buy tracking with fragility. Each proposed update is first projected onto
the phase and gain margins linearised in ``theta`` (:func:`margin_sensitivities`,
:func:`project_step`), so that it slides along an active margin. Then the loop is
linearised at hover with the new gains (:func:`quadctl.tuning.linearise.linearise`, the
discrete-time Jacobian of the same control period) and the update is accepted only if
every axis of the checked loops is stable with phase margin >=
``MarginLimits.phase_margin_deg`` and gain margin >= ``MarginLimits.gain_margin_db``
(upper and, where one exists, lower); otherwise it is halved, up to ``max_backtracks``
times, and dropped if it still fails (a reject step).
A rollout that leaves status OK (diverged, hit the ground) is rejected the same way.

The gradient is exact for the simulated loop as written, including the jnp.where of the
ground contact and the saturations (their derivative is that of the branch taken); it is
checked against central finite differences in ``tests/test_trajectory_tuning.py``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from quadctl.controllers import get_controller
from quadctl.controllers.base import Controller
from quadctl.core.lie import quat_wxyz_to_euler_zyx
from quadctl.core.status import Status
from quadctl.dynamics.rigid_body import Disturbance, no_disturbance
from quadctl.dynamics.state import PlantState
from quadctl.sensors.sensors import SensorNoise
from quadctl.sim.config import SimConfig, check_work
from quadctl.sim.loop import FlightInputs, build_rollout
from quadctl.tuning.errors import TuningError
from quadctl.tuning.linearise import linearise
from quadctl.tuning.sampled import AxisAnalysis, analyse_axes, frequency_grid, loop_config
from quadctl.vehicle.params import VehicleParams, load_vehicle

DIFFTUNE_INITIAL_GAINS = {
    "kx": 16.0,
    "ky": 16.0,
    "kz": 16.0,
    "kvx": 5.6,
    "kvy": 5.6,
    "kvz": 5.6,
    "kR1": 8.81,
    "kR2": 8.81,
    "kR3": 8.81,
    "kw1": 2.54,
    "kw2": 2.54,
    "kw3": 2.54,
}
"""DiffTune's initial gains (Cheng et al. 2024, after Lee et al. 2010), the same on each axis
(the DiffTune benchmark's starting point, ``benchmarks/bench_difftune.py``)."""

DEFAULT_SCENARIOS = ("figure8", "pitch-step", "disturbance")
"""Scenarios of ``quadctl tune --method trajectory`` when none are named."""


@dataclass(frozen=True)
class TrajectoryCase:
    """One flight of the loss: what to fly and how.

    Attributes
    ----------
    name
        Label in reports.
    reference
        Reference pytree with ``at(t) -> Reference``.
    config
        ``SimConfig`` of the flight (duration, rates, delay, loop mode).
    x0
        Initial plant state; None: the flying start of :func:`quadctl.sim.api.flying_start`.
    disturbance
        External force/moment; None: none.
    """

    name: str
    reference: Any
    config: SimConfig
    x0: PlantState | None = None
    disturbance: Disturbance | None = None


def scenario_cases(
    names: tuple[str, ...], vehicle: VehicleParams, duration: float | None = None,
    base: SimConfig | None = None,
) -> list[TrajectoryCase]:  # fmt: skip
    """Cases from named scenarios (:data:`quadctl.sim.scenarios.SCENARIOS`).

    ``duration`` [s] overrides each scenario's own (short flights tune faster); ``base``
    gives the rates and the delay (default ``SimConfig()``).
    """
    from quadctl.sim.scenarios import build_scenario

    cfg0 = base or SimConfig()
    cases = []
    for n in names:
        sc = build_scenario(n, vehicle, duration=duration)
        cfg = dataclasses.replace(cfg0, duration=sc.duration, attitude_only=sc.attitude_only)
        cases.append(TrajectoryCase(n, sc.reference, cfg, sc.x0, sc.disturbance))
    return cases


@dataclass(frozen=True)
class MarginLimits:
    """The constraints on the linearised loop (:mod:`quadctl.tuning.sampled`)."""

    phase_margin_deg: float = 30.0
    """Smallest phase margin of every checked axis [deg]."""
    gain_margin_db: float = 6.0
    """Smallest gain margin of every checked axis [dB] (upper, and lower where finite)."""
    loops: tuple[str, ...] | None = None
    """Loops linearised at hover and checked (``"attitude"``, ``"position"``); None: the
    loops the cases fly (``"position"`` for position cases: broken at each actuator
    channel it holds the attitude loop inside; ``"attitude"`` for attitude-only cases)."""


@dataclass(frozen=True)
class MarginCheck:
    """Worst margins of the checked loops and whether they meet the limits.

    Attributes
    ----------
    ok
        Every axis stable and within :class:`MarginLimits`.
    phase_margin, gain_margin
        Smallest phase margin [deg] and gain margin [dB] over the axes (nan if an axis has
        no crossover: it then does not limit).
    worst_phase, worst_gain
        ``"loop axis"`` where each minimum is.
    unstable
        ``"loop axis"`` of every unstable axis.
    axes
        The per-axis analyses.
    """

    ok: bool
    phase_margin: float
    gain_margin: float
    worst_phase: str
    worst_gain: str
    unstable: tuple[str, ...]
    axes: tuple[AxisAnalysis, ...] = field(repr=False)

    def summary(self) -> str:
        """One line: ``PM 41.2 deg (position x), GM 9.1 dB (attitude yaw)``."""
        s = (f"PM {self.phase_margin:.1f} deg ({self.worst_phase}), "
             f"GM {self.gain_margin:.1f} dB ({self.worst_gain})")  # fmt: skip
        return s + (f"; UNSTABLE: {', '.join(self.unstable)}" if self.unstable else "")


def _axis_gain_margin(a: AxisAnalysis) -> float:
    gm = a.margins.gain_margin
    low = a.margins.gain_margin_low
    return min(gm, -low) if math.isfinite(low) else gm


def margin_check(
    controller: Controller, vehicle: VehicleParams, gains: Any,
    config: SimConfig, limits: MarginLimits,
) -> MarginCheck:  # fmt: skip
    """Linearise the loops of ``limits.loops`` at hover and compare with ``limits``.

    The frequency grid has 40 points per decade (as the sampled H-inf tuner's), refined
    at the crossovers by :func:`quadctl.tuning.metrics.margins`.
    """
    loops = limits.loops or ("attitude", "position")
    w = frequency_grid(config.control_period, per_decade=40)
    axes = tuple(
        a
        for lp in loops
        for a in analyse_axes(linearise(controller, vehicle, gains, loop_config(config, lp)), lp, w)
    )
    unstable = tuple(f"{a.loop} {a.axis}" for a in axes if not a.stable)
    pm = [(a.margins.phase_margin, f"{a.loop} {a.axis}") for a in axes]
    gm = [(_axis_gain_margin(a), f"{a.loop} {a.axis}") for a in axes]
    pm_f = [p for p in pm if math.isfinite(p[0])] or [(math.nan, "-")]
    gm_f = [g for g in gm if not math.isnan(g[0])] or [(math.inf, "-")]
    worst_pm, worst_gm = min(pm_f), min(gm_f)
    ok = (
        not unstable
        and not worst_pm[0] < limits.phase_margin_deg
        and not worst_gm[0] < limits.gain_margin_db
    )
    return MarginCheck(ok, worst_pm[0], worst_gm[0], worst_pm[1], worst_gm[1], unstable, axes)


@dataclass(frozen=True)
class LinearisedMargin:
    """One margin constraint ``value >= limit`` and its gradient in ``theta = log p``."""

    label: str
    """``"PM loop axis"`` or ``"GM loop axis"``."""
    slack: float
    """``value - limit`` [deg] or [dB]."""
    grad: np.ndarray
    """``d value / d theta`` [deg] or [dB] per unit of ``log p``."""


def _loop_value(lin: Any, channel: str, w: float) -> complex:
    """``L(exp(j w dt))`` of the loop broken at ``channel`` (python-control convention)."""
    ss = lin.loop_gain((channel,))
    z = np.exp(1j * w * lin.dt)
    x = np.linalg.solve(z * np.eye(ss.A.shape[0]) - ss.A, ss.B[:, 0])
    return complex(ss.C[0] @ x + ss.D[0, 0])


def margin_sensitivities(
    loss: TrajectoryLoss, theta: np.ndarray, check: MarginCheck, config: SimConfig,
    limits: MarginLimits, h: float = 1e-5,
) -> list[LinearisedMargin]:  # fmt: skip
    """Phase and upper gain margins of every checked axis, linearised in ``theta``.

    By the implicit function theorem at the crossover ``w_c`` (``|L| = 1``) and the phase
    crossover ``w_p`` (``arg L = -180 deg``) of :func:`quadctl.tuning.metrics.margins`:

        dPM/dtheta = d(arg L)/dtheta - d(arg L)/dw * (d ln|L|/dtheta) / (d ln|L|/dw)
        dGM/dtheta = -(20/ln 10) [d ln|L|/dtheta - d ln|L|/dw * (d arg L/dtheta) / (d arg L/dw)]

    with ``L``'s partial derivatives by forward differences: in ``theta`` (step ``h``, one
    re-linearisation per gain: the Jacobian is compiled once and cheap) and in ``w``
    (relative step 1e-6).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # small matrices: threads only cost
        return _margin_sensitivities(loss, theta, check, config, limits, h)


def _margin_sensitivities(
    loss: TrajectoryLoss, theta: np.ndarray, check: MarginCheck, config: SimConfig,
    limits: MarginLimits, h: float,
) -> list[LinearisedMargin]:  # fmt: skip
    loops = tuple(dict.fromkeys(a.loop for a in check.axes))
    cfgs = {lp: loop_config(config, lp) for lp in loops}
    ctrl, veh = loss.controller, loss.vehicle

    def lins(th: np.ndarray) -> dict[str, Any]:
        return {lp: linearise(ctrl, veh, loss.gains(th), cfgs[lp]) for lp in loops}

    base = lins(theta)
    pert = [lins(theta + h * np.eye(theta.size)[i]) for i in range(theta.size)]
    out = []
    for a in check.axes:
        for kind, w, limit in (
            ("PM", a.margins.crossover, limits.phase_margin_deg),
            ("GM", a.margins.phase_crossover, limits.gain_margin_db),
        ):
            if not (math.isfinite(w) and w > 0):
                continue
            l0 = _loop_value(base[a.loop], a.channel, w)
            rw = _loop_value(base[a.loop], a.channel, w * (1 + 1e-6)) / l0
            dphi_w, dm_w = np.angle(rw) / (1e-6 * w), math.log(abs(rw)) / (1e-6 * w)
            r = np.array([_loop_value(p[a.loop], a.channel, w) / l0 for p in pert])
            dphi, dm = np.angle(r) / h, np.log(np.abs(r)) / h
            if kind == "PM":
                grad = np.degrees(dphi - dphi_w * dm / dm_w)
                value = a.margins.phase_margin
            else:
                grad = -20.0 / math.log(10.0) * (dm - dm_w * dphi / dphi_w)
                value = a.margins.gain_margin
            if np.all(np.isfinite(grad)):
                out.append(LinearisedMargin(f"{kind} {a.loop} {a.axis}", value - limit, grad))
    return out


def project_step(step: np.ndarray, constraints: list[LinearisedMargin], buffer: float = 1.0
                 ) -> np.ndarray:  # fmt: skip
    """Return the step nearest ``step`` that keeps each linearised margin ``buffer`` above.

    ``min ||s - step||^2`` s.t. ``slack_i + grad_i . s >= buffer`` (SLSQP on a small
    quadratic programme); ``step`` itself if it already does.
    """
    from scipy.optimize import minimize

    if not constraints:
        return step
    g = np.stack([c.grad for c in constraints])
    b = np.array([buffer - c.slack for c in constraints])  # g s >= b
    if np.all(g @ step >= b):
        return step
    res = minimize(
        lambda x: float(np.sum((x - step) ** 2)), step, jac=lambda x: 2.0 * (x - step),
        constraints=[{"type": "ineq", "fun": lambda x: g @ x - b, "jac": lambda x: g}],
        method="SLSQP", options={"maxiter": 100, "ftol": 1e-12},
    )  # fmt: skip
    return np.asarray(res.x) if np.all(np.isfinite(res.x)) else 0.0 * step


def _tracking_mse(log: Any, attitude_only: bool) -> jax.Array:
    """Mean squared tracking error of a rollout's log [m^2] or [rad^2]."""
    if attitude_only:
        d = jax.vmap(quat_wxyz_to_euler_zyx)(log.x.quat_wxyz) - log.ref_euler
        e = jnp.arctan2(jnp.sin(d), jnp.cos(d))  # wrapped to (-pi, pi]
    else:
        e = log.x.pos_E - log.ref_pos_E
    return jnp.mean(jnp.sum(e * e, axis=-1))


GRADIENT_MODES = ("forward", "reverse")
"""How :class:`TrajectoryLoss` differentiates a rollout (module docstring)."""


@functools.lru_cache(maxsize=32)
def _case_fn(controller: Controller, cfg: SimConfig, mode: str) -> Any:
    """Jitted ``(value_grad, value)`` of one case's MSE in the log-scale of every gain.

    ``value(s, x0, vehicle, base, ref, dist) -> (mse, status)`` flies the gains
    ``base * exp(s)`` (``s`` one entry per leaf of the gain pytree, 0 for the gains not
    tuned); ``value_grad(s, idx, ...) -> (mse, d mse/d s[idx], status)``. The tuned set
    enters as data, so one compilation serves every choice of gains.
    """
    if mode not in GRADIENT_MODES:
        raise TuningError(f"gradient mode must be one of {GRADIENT_MODES}, got '{mode}'")

    def make_mse(rollout: Any) -> Any:
        def mse(
            s: jax.Array, x0: Any, vehicle: VehicleParams, base: Any, ref: Any, dist: Any
        ) -> Any:
            leaves, tree = jax.tree_util.tree_flatten(base)
            gains = jax.tree_util.tree_unflatten(
                tree, [leaf * jnp.exp(s[i]) for i, leaf in enumerate(leaves)]
            )
            noise, key = SensorNoise(), jax.random.PRNGKey(0)
            carry, log = rollout(FlightInputs(x0, vehicle, gains, ref, dist, noise, key))
            return _tracking_mse(log, cfg.attitude_only), carry.status

        return mse

    mse = make_mse(build_rollout(controller, cfg, False))
    if mode == "forward":
        # one jvp per tuned gain, one after the other: a jvp of the scan keeps the
        # simulator's loop as fast as the rollout's, a vmap of a dozen (jacfwd) does not
        def value_jvp(s: jax.Array, tangent: jax.Array, *args: Any) -> Any:
            (v, status), (dv, _) = jax.jvp(lambda x: mse(x, *args), (s,), (tangent,))
            return v, dv, status

        jvp = jax.jit(value_jvp)

        def value_grad(s: jax.Array, idx: np.ndarray, *args: Any) -> Any:
            eye = np.eye(s.size)
            out = [jvp(s, jnp.asarray(eye[i]), *args) for i in idx]
            return out[0][0], jnp.stack([o[1] for o in out]), out[0][2]
    else:
        # one backward sweep for every gain; each log sample's periods are checkpointed
        # (the sweep keeps the loop state per sample and recomputes the rest)
        vg = jax.jit(jax.value_and_grad(make_mse(build_rollout(controller, cfg, False, True)),
                                        has_aux=True))  # fmt: skip

        def value_grad(s: jax.Array, idx: np.ndarray, *args: Any) -> Any:
            (v, status), g = vg(s, *args)
            return v, g[jnp.asarray(idx)], status

    return value_grad, jax.jit(mse)


class TrajectoryLoss:
    """The normalised loss ``J(theta)`` over ``cases`` and its gradient.

    Parameters
    ----------
    controller, vehicle, base_gains
        The controller (name or ``Controller``), vehicle and the gain set whose fields
        ``names`` are tuned (the others stay).
    names
        Gain fields to tune.
    cases
        The flights of the loss.
    mode
        ``"forward"``: one ``jax.jvp`` per tuned gain; ``"reverse"``: one backward sweep
        (``jax.value_and_grad``) for all of them (same values to round-off).
    """

    def __init__(
        self, controller: str | Controller, vehicle: str | VehicleParams, base_gains: Any,
        names: tuple[str, ...], cases: list[TrajectoryCase], mode: str = "forward",
    ) -> None:  # fmt: skip
        from quadctl.runtime.compilation_cache import enable_compilation_cache
        from quadctl.sim.api import _as_f64, flying_start

        enable_compilation_cache()  # before the first compilation, as simulate does
        self.controller = get_controller(controller) if isinstance(controller, str) else controller
        self.vehicle = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
        self.base = self.controller.default_gains() if base_gains is None else base_gains
        fields = {f.name for f in dataclasses.fields(self.base)}
        unknown = [n for n in names if n not in fields]
        if unknown or not names:
            raise TuningError(
                f"gains {unknown or list(names)} are not fields of {type(self.base).__name__}; "
                f"choose from {sorted(fields)}"
            )
        if len(set(names)) != len(names):
            raise TuningError(f"gain names repeated in {list(names)}")
        if not cases:
            raise TuningError("trajectory tuning needs at least one case (scenario)")
        self.names, self.cases, self.mode = tuple(names), list(cases), mode
        with jax.enable_x64(True):
            self._args = []
            for c in self.cases:
                check_work(c.config, 1)
                x0 = flying_start(self.vehicle, c.reference) if c.x0 is None else c.x0
                dist = no_disturbance() if c.disturbance is None else c.disturbance
                self._args.append(_as_f64((x0, self.vehicle, self.base, c.reference, dist)))
        leaves = jax.tree_util.tree_leaves(self.base)
        paths = [
            jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(self.base)[0]
        ]
        self._n = len(leaves)
        self._idx = np.array([paths.index(f".{n}") for n in self.names])
        self._fns = [_case_fn(self.controller, c.config, mode) for c in self.cases]
        self.scale = None
        """Each case's MSE at the first evaluation (the normalisation)."""

    def theta0(self) -> np.ndarray:
        """``log`` of the starting gains."""
        vals = np.array([float(getattr(self.base, n)) for n in self.names])
        if not np.all(np.isfinite(vals) & (vals > 0)):
            bad = {n: float(v) for n, v in zip(self.names, vals) if not (np.isfinite(v) and v > 0)}
            raise TuningError(f"the tuned gains must start finite and > 0, got {bad}")
        return np.log(vals)

    def gains(self, theta: np.ndarray) -> Any:
        """Return the full gain set at ``theta``."""
        return dataclasses.replace(
            self.base, **{n: np.float64(math.exp(v)) for n, v in zip(self.names, theta)}
        )

    def _scales(self, theta: np.ndarray) -> jax.Array:
        """Log-scale of every gain leaf relative to the starting set at ``theta``."""
        s = np.zeros(self._n)
        s[self._idx] = np.asarray(theta, float) - self.theta0()
        return jnp.asarray(s, jnp.float64)

    def value(self, theta: np.ndarray) -> tuple[float, np.ndarray, bool]:
        """``(J, per-case MSE, all flights status OK)`` at ``theta`` (no gradient)."""
        mses, ok = [], True
        with jax.enable_x64(True):
            th = self._scales(theta)
            for (_, value), args in zip(self._fns, self._args):
                v, status = value(th, *args)
                mses.append(float(v))
                ok &= int(status) == int(Status.OK)
        mses_a = np.array(mses)
        loss = float(np.mean(mses_a / self.scale))
        return loss, mses_a, bool(ok and math.isfinite(loss))

    def evaluate(self, theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, bool]:
        """``(J, dJ/dtheta, per-case MSE, all flights status OK)`` at ``theta``."""
        mses, grads, ok = [], [], True
        with jax.enable_x64(True):
            th = self._scales(theta)
            for (value_grad, _), args in zip(self._fns, self._args):
                v, g, status = value_grad(th, self._idx, *args)
                mses.append(float(v))
                grads.append(np.asarray(g))
                ok &= int(status) == int(Status.OK)
        mses_a = np.array(mses)
        if self.scale is None:
            self.scale = np.where(mses_a > 0, mses_a, 1.0)
        loss = float(np.mean(mses_a / self.scale))
        grad = np.mean(np.stack(grads) / self.scale[:, None], axis=0)
        return loss, grad, mses_a, bool(ok and np.all(np.isfinite(grad)) and math.isfinite(loss))


@dataclass(frozen=True)
class TrajectoryStep:
    """One iteration: the loss and margins at the iterate, what the update did."""

    loss: float
    rms: tuple[float, ...]
    """Per-case RMS tracking error [m] or [rad] at the iterate."""
    margins: str
    note: str


@dataclass(frozen=True)
class TrajectoryTuning:
    """Outcome of :func:`tune_trajectory`.

    Attributes
    ----------
    gains, params
        The tuned gain set and the tuned values by name (the last accepted iterate).
    loss_before, loss_after
        Normalised loss ``J`` at the start (1 by construction) and at the result.
    rms_before, rms_after
        Per-case RMS tracking error [m] (position) or [rad] (attitude), by case name.
    margins_before, margins_after
        :class:`MarginCheck` at the start and at the result.
    history
        One :class:`TrajectoryStep` per gradient step.
    n_gradients, seconds, seconds_compile
        Gradient evaluations, wall-clock time [s] in all and of the first evaluation
        (which compiles).
    seconds_flights, seconds_margins
        Wall-clock time [s] of the rollouts with their gradients (the first included) and
        of the linearisations, margin checks and sensitivities.
    """

    gains: Any
    params: dict[str, float]
    loss_before: float
    loss_after: float
    rms_before: dict[str, float]
    rms_after: dict[str, float]
    margins_before: MarginCheck
    margins_after: MarginCheck
    history: tuple[TrajectoryStep, ...]
    n_gradients: int
    seconds: float
    seconds_compile: float
    seconds_flights: float
    seconds_margins: float


def tune_trajectory(
    controller: str | Controller,
    vehicle: str | VehicleParams,
    base_gains: Any,
    names: tuple[str, ...],
    cases: list[TrajectoryCase],
    steps: int = 10,
    learning_rate: float = 0.2,
    limits: MarginLimits | None = None,
    margin_config: SimConfig | None = None,
    mode: str = "forward",
    max_backtracks: int = 3,
    project: bool = True,
    margin_buffer: float = 1.0,
) -> TrajectoryTuning:
    """Tune ``names`` by gradient steps on the tracking loss, under margin constraints.

    Parameters
    ----------
    controller, vehicle, base_gains
        Controller (name or ``Controller``), vehicle, starting gain set (None: preset).
    names
        Gain fields to tune (e.g. ``("kx", "ky", "kz")``).
    cases
        Flights of the loss (:func:`scenario_cases` or your own :class:`TrajectoryCase`).
    steps
        Gradient evaluations (each followed by one Adam update) [-].
    learning_rate
        Adam step on ``log p`` [-] (0.2: about 20 % per step at first).
    limits
        Margin constraints (default :class:`MarginLimits`); checked on every proposed update.
    margin_config
        Rates and delay of the linearisation (default: the first case's config).
    mode
        ``"forward"`` or ``"reverse"`` (:class:`TrajectoryLoss`).
    max_backtracks
        Halvings of a rejected update before it is dropped.
    project
        Project each update onto the margins linearised in the gains
        (:func:`margin_sensitivities`, :func:`project_step`) before it is checked, so that
        a step slides along an active margin instead of being rejected.
    margin_buffer
        How far above its limit the projection aims [deg] or [dB] (the margins are not
        linear in the gains; the exact check decides).

    Returns
    -------
    TrajectoryTuning

    Raises
    ------
    TuningError
        Unknown gain names, no cases, non-positive starting gains, starting gains that do
        not fly every case with status OK or do not meet the margin limits, ``steps < 1``.
    """
    import optax

    t0 = time.perf_counter()
    lim = _checked_settings(steps, learning_rate, limits, cases)
    prob = TrajectoryLoss(controller, vehicle, base_gains, names, cases, mode)
    mcfg = margin_config or dataclasses.replace(cases[0].config, duration=10.0)
    theta = prob.theta0()
    loss, grad, mses, ok = prob.evaluate(theta)
    timed = _Timer(flights=time.perf_counter() - t0)
    if not ok:
        raise TuningError(
            "the starting gains do not fly every case with status OK (or the loss is not "
            "finite): start from gains that fly"
        )
    check0 = timed(
        "margins", margin_check, prob.controller, prob.vehicle, prob.gains(theta), mcfg, lim
    )
    _check_start_margins(check0, lim)
    start = _Point(theta, loss, grad, mses, check0)
    end, history, n_grad = _descend(
        prob, start, optax.adam(learning_rate), steps, mcfg, lim, timed,
        margin_buffer if project else None, max_backtracks,
    )  # fmt: skip
    theta, loss, mses, check = end.theta, end.loss, end.mses, end.check
    loss0, mses0 = start.loss, start.mses
    names_ = [c.name for c in prob.cases]
    t_compile = timed.compile_s
    return TrajectoryTuning(
        gains=prob.gains(theta),
        params={n: float(math.exp(v)) for n, v in zip(prob.names, theta)},
        loss_before=loss0,
        loss_after=loss,
        rms_before=dict(zip(names_, np.sqrt(mses0).tolist())),
        rms_after=dict(zip(names_, np.sqrt(mses).tolist())),
        margins_before=check0,
        margins_after=check,
        history=tuple(history),
        n_gradients=n_grad,
        seconds=time.perf_counter() - t0,
        seconds_compile=t_compile,
        seconds_flights=timed.seconds["flights"],
        seconds_margins=timed.seconds["margins"],
    )


@dataclass(frozen=True)
class _Point:
    """Where the descent stands: log-gains, loss, gradient, per-case MSEs, margin check."""

    theta: np.ndarray
    loss: float
    grad: np.ndarray
    mses: np.ndarray
    check: MarginCheck


def _descend(
    prob: TrajectoryLoss,
    start: _Point,
    opt: Any,
    steps: int,
    mcfg: SimConfig,
    lim: MarginLimits,
    timed: _Timer,
    margin_buffer: float | None,
    max_backtracks: int,
) -> tuple[_Point, list[TrajectoryStep], int]:
    """Take ``steps`` Adam updates (``opt``), each kept only if it meets the margins and flies.

    Returns the last accepted point, every step's row and the number of gradients taken.
    """
    with jax.enable_x64(True):
        state = opt.init(jnp.asarray(start.theta, jnp.float64))
    at, history, n_grad = start, [], 1
    for k in range(steps):
        with jax.enable_x64(True):
            updates, state = opt.update(jnp.asarray(at.grad, jnp.float64), state)
        cand, c, note = _propose(
            prob, at.theta, np.asarray(updates, np.float64), at.check, mcfg, lim, timed,
            margin_buffer, max_backtracks,
        )  # fmt: skip
        row = TrajectoryStep(at.loss, tuple(np.sqrt(at.mses).tolist()), at.check.summary(), note)
        if cand is None:
            history.append(dataclasses.replace(row, note="rejected (margins)"))
            continue
        if k == steps - 1:  # the result's loss: no gradient needed
            c_loss, c_mses, c_ok = timed("flights", prob.value, cand)
            c_grad = at.grad
        else:
            c_loss, c_grad, c_mses, c_ok = timed("flights", prob.evaluate, cand)
            n_grad += 1
        if not c_ok:
            history.append(dataclasses.replace(row, note="rejected (flight not OK)"))
            continue
        history.append(row)
        at = _Point(cand, c_loss, c_grad, c_mses, c)
    return at, history, n_grad


class _Timer:
    """Run a step and add its wall time [s] to ``seconds["margins"]`` or ``["flights"]``."""

    def __init__(self, flights: float) -> None:
        self.compile_s = flights
        """The first evaluation (compilation included) [s]."""
        self.seconds = {"margins": 0.0, "flights": flights}
        """Time spent in each kind of step [s]."""

    def __call__(self, what: str, fn: Any, *args: Any) -> Any:
        t = time.perf_counter()
        out = fn(*args)
        self.seconds[what] += time.perf_counter() - t
        return out


def _checked_settings(
    steps: int, learning_rate: float, limits: MarginLimits | None, cases: list[TrajectoryCase]
) -> MarginLimits:
    """Check the step count and rate; return the limits, on the loops the cases fly if unset."""
    if not (isinstance(steps, int) and steps >= 1):
        raise TuningError(f"steps must be a positive integer, got {steps!r}")
    if not (math.isfinite(learning_rate) and learning_rate > 0):
        raise TuningError(f"learning_rate must be positive and finite, got {learning_rate!r}")
    lim = limits or MarginLimits()
    if lim.loops is None:
        flown = {"attitude" if c.config.attitude_only else "position" for c in cases}
        lim = dataclasses.replace(lim, loops=tuple(sorted(flown)))
    return lim


def _check_start_margins(check0: MarginCheck, lim: MarginLimits) -> None:
    """Refuse starting gains that do not meet the margin limits."""
    if not check0.ok:
        raise TuningError(
            f"the starting gains do not meet the margin limits (PM >= {lim.phase_margin_deg:g} "
            f"deg, GM >= {lim.gain_margin_db:g} dB on the {'/'.join(lim.loops)} loop): "
            f"{check0.summary()}; start from gains that do, or lower the limits"
        )


def _propose(
    prob: TrajectoryLoss,
    theta: np.ndarray,
    step: np.ndarray,
    check: MarginCheck,
    mcfg: SimConfig,
    lim: MarginLimits,
    timed: _Timer,
    margin_buffer: float | None,
    max_backtracks: int,
) -> tuple[np.ndarray | None, MarginCheck | None, str]:
    """Return the candidate ``theta + step`` that meets the margins, its check and a note.

    The Adam ``step`` on the log-gains is first projected onto the linearised margins
    (``margin_buffer`` [deg] or [dB] above them; None: no projection), then halved up to
    ``max_backtracks`` times until the exact check passes; no candidate if it never does.
    """
    note = "accepted"
    if margin_buffer is not None:
        projected = project_step(
            step,
            timed("margins", margin_sensitivities, prob, theta, check, mcfg, lim),
            margin_buffer,
        )
        if not np.allclose(projected, step, rtol=1e-9, atol=1e-12):
            step, note = projected, "projected (margins)"
    c = None
    for _ in range(max_backtracks + 1):
        c = timed(
            "margins", margin_check, prob.controller, prob.vehicle, prob.gains(theta + step),
            mcfg, lim,
        )  # fmt: skip
        if c.ok:
            return theta + step, c, note
        step, note = 0.5 * step, note + ", halved"
    return None, c, note
