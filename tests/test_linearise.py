"""The linearised simulated loop against independent references and the simulator itself.

* a closed-form case: a PD law on roll with a one-sample delay, whose closed loop is the
  RK4 (4th-order Taylor) transition matrix of ``phi'' = (L + D p)/Ixx``, ``L' = (L_c - L)/tau``
  built here by hand: poles to 1e-9;
* the thesis's continuous-time exact-delay model (rotor damping off): crossover within
  1 % and phase margin within 1 deg at 1 kHz;
* an added delay moves the phase margin by ``w_c * delta`` and the delay margin by
  ``delta`` with the crossover unchanged;
* the linear model's step responses match the nonlinear simulation within 1 % of the
  step over the whole response, for every controller.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers import Controller, shipped_controller_names
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import quat_wxyz_to_euler_zyx
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import ControlOutput
from quadctl.dynamics.state import hover_state
from quadctl.references import AttitudeStep, Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.tuning import attitude_loop, axis_pid, loop_metrics
from quadctl.tuning.design import preset_gains
from quadctl.tuning.linearise import LinearisationError, linearise
from quadctl.tuning.sampled import _DiscreteResponse, analyse_axes

CONTROLLERS = tuple(shipped_controller_names())
TRIM = np.array([0.0, 0.0, -10.0])


@pytree_dataclass
class _PDGains:
    kp: float = 30.0
    kd: float = 8.0


def _pd_update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only):
    euler = quat_wxyz_to_euler_zyx(meas.quat_wxyz)
    moments = -vehicle.inertia * (gains.kp * (euler - ref.euler) + gains.kd * meas.omega_B)
    wrench = jnp.concatenate([jnp.reshape(vehicle.mass * GRAVITY, (1,)), moments])
    return ControlOutput(state=state, wrench=wrench, status=jnp.int32(0), euler_des=ref.euler)


PD = Controller(
    name="test-pd",
    description="PD on the Euler angles, per unit inertia (test)",
    gains_type=_PDGains,
    gains_source="test",
    init=lambda gains, vehicle: (),
    update=_pd_update,
)


def _rk4_transition(a: np.ndarray, h: float) -> np.ndarray:
    """One RK4 step of ``x' = A x`` is the 4th-order Taylor polynomial of ``exp(A h)``."""
    out, term = np.eye(a.shape[0]), np.eye(a.shape[0])
    for k in range(1, 5):
        term = term @ a * h / k
        out = out + term
    return out


@pytest.mark.slow
def test_pd_with_one_sample_delay_has_the_closed_form_poles(flyart):
    gains = _PDGains()
    cfg = SimConfig(dt=1e-3, sensor_delay=1e-3, attitude_only=True)
    lin = linearise(PD, flyart, gains, cfg, trim=None)
    ixx, d_p, tau, h = (
        float(flyart.inertia[0]),
        float(flyart.damping[0]),
        float(flyart.motor_time_constant),
        cfg.dt,
    )
    # roll axis, state (phi, p, L, L_cmd held): phi' = p, p' = (L + D p)/Ixx, L' = (L_cmd - L)/tau
    a = np.array(
        [[0, 1, 0, 0], [0, d_p / ixx, 1 / ixx, 0], [0, 0, -1 / tau, 1 / tau], [0, 0, 0, 0.0]]
    )
    phi = _rk4_transition(a, h)[:3]
    # closed loop (phi_k, p_k, L_k, phi_{k-1}, p_{k-1}); L_cmd,k = -Ixx (kp phi_{k-1} + kd p_{k-1})
    k_row = np.array([-ixx * gains.kp, -ixx * gains.kd])
    cl = np.zeros((5, 5))
    cl[:3, :3] = phi[:, :3]
    cl[:3, 3:] = np.outer(phi[:, 3], k_row)
    cl[3:, :2] = np.eye(2)
    expected = np.linalg.eigvals(cl)
    got = lin.poles()
    for p in expected[np.abs(expected) > 1e-6]:
        assert np.min(np.abs(got - p)) < 1e-9, p


@pytest.mark.slow
def test_trim_must_be_an_equilibrium(flyart):
    def offset_update(*a, **k):
        out = _pd_update(*a, **k)
        return dataclasses.replace(out, wrench=out.wrench + jnp.array([0.0, 0.01, 0.0, 0.0]))

    bad = dataclasses.replace(PD, name="test-pd-offset", update=offset_update)
    with pytest.raises(LinearisationError, match="not an equilibrium"):
        linearise(bad, flyart, _PDGains(), SimConfig(attitude_only=True))


@pytest.mark.parametrize("dense_core", [48, 0])  # delay line eliminated; plain Hessenberg
def test_frequency_response_matches_a_direct_solve(flyart, monkeypatch, dense_core):
    import quadctl.tuning.sampled as sampled

    monkeypatch.setattr(sampled, "DENSE_CORE", dense_core)
    lin = linearise("backstepping", flyart, config=SimConfig(attitude_only=True))
    b, c = lin.B[:, :4], lin.C[-4:, :]
    resp = _DiscreteResponse(lin.A, b, c, np.zeros((4, 4)), lin.dt)
    assert resp.dense == (dense_core > 0)
    w = np.array([0.3, 7.0, 150.0, 2000.0])
    got = resp.matrix(np.concatenate([w, w, w]))[: w.size]  # the vectorised path
    for k, wk in enumerate(w):
        z = np.exp(1j * wk * lin.dt)
        direct = c @ np.linalg.solve(z * np.eye(lin.A.shape[0]) - lin.A, b)
        assert np.max(np.abs(got[k] - direct)) <= 1e-9 * np.max(np.abs(direct))


@pytest.fixture(scope="module")
def no_damping(flyart):
    return dataclasses.replace(flyart, lift_slope=np.float64(0.0))


@pytest.mark.parametrize("axis", ["roll", "yaw"])
@pytest.mark.slow
def test_thesis_structure_agrees_with_the_continuous_exact_delay_model(no_damping, axis):
    cfg = SimConfig(dt=1e-3, sensor_delay=0.02, attitude_only=True)
    lin = linearise("backstepping", no_damping, config=cfg)
    got = {a.axis: a for a in analyse_axes(lin, "attitude")}[axis].margins
    pid = axis_pid("backstepping", axis, preset_gains("backstepping"))
    ref = loop_metrics(
        attitude_loop(pid, 0.02, float(no_damping.motor_time_constant)), with_step=False
    ).margins
    assert abs(got.crossover / ref.crossover - 1.0) < 0.01
    assert abs(got.phase_margin - ref.phase_margin) < 1.0


@pytest.mark.slow
def test_added_delay_moves_the_margins_as_predicted(flyart):
    res = {}
    for delay in (0.01, 0.015):
        lin = linearise(
            "backstepping", flyart, config=SimConfig(sensor_delay=delay, attitude_only=True)
        )
        res[delay] = analyse_axes(lin, "attitude")[0].margins
    a, b = res[0.01], res[0.015]
    assert b.crossover == pytest.approx(a.crossover, rel=1e-6)  # |L| unchanged by a delay
    assert b.phase_margin == pytest.approx(
        a.phase_margin - math.degrees(a.crossover * 0.005), abs=1e-4
    )
    assert b.delay_margin == pytest.approx(a.delay_margin - 0.005, abs=1e-7)


def _linear_step(lin, ref_name: str, out_name: str, amplitude: float, n: int) -> np.ndarray:
    b = lin.B[:, lin.input_names.index(ref_name)] * amplitude
    c = lin.C[lin.output_names.index(out_name), :]
    z, y = np.zeros(lin.A.shape[0]), np.empty(n)
    for k in range(n):
        y[k] = c @ z
        z = lin.A @ z + b
    return y


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.slow
def test_attitude_step_matches_the_simulation(flyart, name):
    step = math.radians(1.0)
    cfg = SimConfig(duration=3.0, attitude_only=True, log_dt=1e-3)
    lin = linearise(name, flyart, config=cfg)
    ref = AttitudeStep(amplitude=np.array([step, 0.0, 0.0]), step_time=np.float64(0.0), pos_E=TRIM)
    res = simulate(name, ref, vehicle=flyart, config=cfg, x0=hover_state(flyart, pos_E=TRIM),
                   gains="thesis")  # the preset, as linearise's default  # fmt: skip
    y = _linear_step(lin, "ref_phi", "phi", step, res.t.size)
    assert int(res.status) == 0
    assert np.max(np.abs(res.euler[:, 0] - y)) <= 0.01 * step


@pytest.mark.parametrize("name", CONTROLLERS)
@pytest.mark.slow
def test_position_step_matches_the_simulation(flyart, name):
    step = 0.01  # m
    cfg = SimConfig(duration=3.0, log_dt=1e-3)
    lin = linearise(name, flyart, config=cfg)
    res = simulate(name, Hover(pos_E=TRIM + np.array([step, 0.0, 0.0])), vehicle=flyart, config=cfg,
                   x0=hover_state(flyart, pos_E=TRIM), gains="thesis")  # fmt: skip
    y = _linear_step(lin, "ref_x", "x", step, res.t.size)
    assert int(res.status) == 0
    assert np.max(np.abs(res.pos_E[:, 0] - TRIM[0] - y)) <= 0.01 * step


@pytest.mark.slow
def test_sampled_tune_stabilises_the_geometric_yaw(flyart):
    """Table 3.8's yaw gains with the thesis's e_R are unstable on the simulated loop (10 ms).

    The structured H-inf tune on the linearised loop finds stable gains with gamma <= ~1.
    (``attitude_error = 0``: with the default large-angle e_R, half as stiff near hover, the
    Table 3.8 yaw loop is stable.)
    """
    from quadctl.controllers import get_controller
    from quadctl.tuning.sampled_tune import tune_sampled_axis, weighted_norms
    from quadctl.tuning.weights import thesis_weights

    ctrl = get_controller("geometric")
    table_3_8 = dataclasses.replace(ctrl.default_gains(), attitude_error=np.float64(0.0))
    weights = thesis_weights("backstepping", "attitude")
    r = tune_sampled_axis(ctrl, flyart, table_3_8, "yaw", ("kR3", "kw3"), weights,
                          n_starts=1, maxfev=40)  # fmt: skip
    assert not r.before.stable and r.after.stable
    assert r.after.margins.phase_margin > 20.0 and r.after.margins.gain_margin > 6.0
    assert r.gamma == max(r.gammas.values()) < 1.1
    from quadctl.tuning.sampled import frequency_grid

    grid = frequency_grid(1e-3, per_decade=40)
    # unstable: no norm
    assert weighted_norms(ctrl, flyart, table_3_8, SimConfig(), "yaw", weights, grid) is None
