"""Run status judged from the logged run (lost_control, unstable), and honest metrics.

Metrics that mean what they say: unwrapped angles, the run's own duration, nothing after the event.

The criteria are checked on synthetic runs whose event times are known in closed form,
then on a real case (integral backstepping spinning on a 30 deg yaw step).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadctl.core.lie import eulers_to_quats, quats_to_euler_zyx, wrap_angle
from quadctl.core.status import Status
from quadctl.sim.assess import DEFAULT_CRITERIA, assess
from quadctl.sim.result import SimResult

DT = 0.005


def _run(
    t,
    euler=None,
    ref_euler=None,
    pos_E=None,
    ref_pos_E=None,
    omega_B=None,
    status=0,
    t_event=math.inf,
    saturation=None,
    attitude_only=True,
):
    """Return a single-run SimResult from a few time histories (the others zero)."""
    n = t.size
    z3 = np.zeros((n, 3))
    euler = z3 if euler is None else euler
    quat = eulers_to_quats(euler)
    return SimResult(
        t=t,
        pos_E=z3 if pos_E is None else pos_E,
        vel_E=z3,
        quat_wxyz=quat,
        omega_B=z3 if omega_B is None else omega_B,
        euler=euler,
        rotor_speed=np.zeros((n, 4)),
        meas_pos_E=z3,
        meas_vel_E=z3,
        meas_quat_wxyz=quat,
        meas_omega_B=z3,
        meas_euler=euler,
        ref_pos_E=z3 if ref_pos_E is None else ref_pos_E,
        ref_vel_E=z3,
        ref_euler=z3 if ref_euler is None else ref_euler,
        euler_des=z3 if ref_euler is None else ref_euler,
        wrench=np.zeros((n, 4)),
        throttle=np.zeros((n, 4)),
        saturation=np.zeros(n) if saturation is None else saturation,
        status=np.asarray(status),
        t_event=np.asarray(t_event),
        saturation_time=np.asarray(0.0),
        meta={"config": {"attitude_only": attitude_only, "dt": 1e-3}},
    )


def test_yaw_spin_in_attitude_mode_leaves_the_envelope():
    # yaw spins at -3 rad/s, reference +30 deg: the error angle 30 deg + 3 t passes 90 deg at
    # t = (pi/3) / 3 = 0.349 s; the event is the first sample beyond it (within DT)
    t = np.arange(0, 4, DT)
    euler = np.zeros((t.size, 3))
    euler[:, 2] = -3.0 * t
    ref = np.zeros_like(euler)
    ref[:, 2] = math.radians(30.0)
    omega = np.zeros_like(euler)
    omega[:, 2] = -3.0
    a = assess(_run(t, euler, ref, omega_B=omega), attitude_only=True)
    assert a.status == Status.LOST_CONTROL
    assert a.t_event == pytest.approx((math.pi / 3) / 3.0, abs=DT)
    assert "envelope" in a.reason


def test_yaw_rotation_at_hover_in_position_mode():
    # position held exactly, level, yawing at 2 rad/s about the vertical: one full turn
    # beyond the (constant) reference after pi s
    t = np.arange(0, 5, DT)
    euler = np.zeros((t.size, 3))
    euler[:, 2] = wrap_angle(2.0 * t)  # wrapped on purpose: the criterion integrates the rate
    omega = np.zeros_like(euler)
    omega[:, 2] = 2.0
    a = assess(_run(t, euler, omega_B=omega, attitude_only=False), attitude_only=False)
    assert a.status == Status.LOST_CONTROL and "yaw rotation" in a.reason
    assert a.t_event == pytest.approx(math.pi, abs=2 * DT)


def test_tilt_beyond_limit_held_in_position_mode():
    # on the reference position, rolled to 95 deg from t = 1 s: lost control 1 s later
    t = np.arange(0, 4, DT)
    euler = np.zeros((t.size, 3))
    euler[t >= 1.0, 0] = math.radians(95.0)
    a = assess(_run(t, euler, attitude_only=False), attitude_only=False)
    assert a.status == Status.LOST_CONTROL and "tilt" in a.reason
    assert a.t_event == pytest.approx(1.0 + DEFAULT_CRITERIA.tilt_hold_s, abs=2 * DT)
    # a brief excursion (0.5 s) beyond the limit that comes back is no loss of control
    euler[t >= 1.5, 0] = 0.0
    assert assess(_run(t, euler, attitude_only=False), attitude_only=False).status == Status.OK


def test_growing_oscillation_is_unstable_and_a_steady_one_is_not():
    t = np.arange(0, 10, DT)
    ref = np.zeros((t.size, 3))
    ref[:, 1] = math.radians(10.0) * np.sin(2.0 * t)
    steady = ref.copy()
    steady[:, 1] = math.radians(10.0) * np.sin(2.0 * t - 0.2)  # 0.1 s lag, constant error
    assert assess(_run(t, steady, ref), attitude_only=True).status == Status.OK
    growing = ref.copy()
    growing[:, 2] = math.radians(0.5) * np.exp(0.4 * t) * np.sin(6.0 * t)  # e-folding 2.5 s
    a = assess(_run(t, growing, ref), attitude_only=True)
    # the event: the error first beyond 1.5 x the peak of the first window after the
    # transient (2.5-3.75 s, at most the envelope's 0.5 exp(1.5) = 2.24 deg), so no later
    # than where the envelope reaches 1.5 x 2.24 deg, t = ln(6.72) / 0.4 = 4.76 s
    assert a.status == Status.UNSTABLE and 3.75 <= a.t_event <= 4.8


def test_loop_status_is_kept():
    t = np.arange(0, 2, DT)
    a = assess(_run(t, status=int(Status.HIT_GROUND), t_event=1.2), attitude_only=False)
    assert a.status == Status.HIT_GROUND and a.t_event == 1.2


def test_metrics_stop_at_the_event_and_saturation_counts_the_own_duration():
    from quadctl.sim.metrics import scenario_metrics
    from quadctl.sim.scenarios import build_scenario

    sc = build_scenario("hover", _FLYART())
    t = np.arange(0, 3, DT)
    pos = np.zeros((t.size, 3))
    ref = np.zeros_like(pos)
    ref[:, 2] = -2.0
    pos[:, 2] = -2.0
    pos[t >= 1.0, 0] = 4.2  # the frozen wreck after the event at 1 s
    sat = np.ones(t.size)  # saturated all the time
    r = _run(
        t,
        pos_E=pos,
        ref_pos_E=ref,
        status=int(Status.HIT_GROUND),
        t_event=1.0,
        saturation=sat,
        attitude_only=False,
    )
    m = scenario_metrics(r, sc)
    assert m["status"] == "hit_ground" and m["t_event_s"] == 1.0
    assert m["axes"]["x"]["rms_m"] == 0.0  # nothing after the event enters the metrics
    assert m["saturation_time_s"] == pytest.approx(1.0, abs=1e-9)  # not the 3 s of the log


def _FLYART():
    from quadctl.vehicle import load_vehicle

    return load_vehicle("flyart")


def test_truncated_batch_run_counts_its_own_saturation():
    # a run cut from a longer batch (3 s) to its own 1 s: saturation time 1 s, not 3 s
    from quadctl.campaigns.run import judge_alone
    from quadctl.sim.scenarios import build_scenario

    t = np.arange(0, 3, DT)
    r = _run(t, saturation=np.ones(t.size))
    r = dataclasses.replace(r, saturation_time=np.asarray(3.0))
    one = judge_alone(r, r.until(1.0), build_scenario("pitch-step", _FLYART(), duration=1.0))
    assert one.t.size == 200 and float(one.saturation_time) == pytest.approx(1.0, abs=1e-9)


def test_euler_of_quaternions_matches_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    q = rng.normal(size=(2, 50, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    ours = quats_to_euler_zyx(q)  # (2, 50, 3), jitted + vmapped
    xyzw = q[..., [1, 2, 3, 0]].reshape(-1, 4)
    ref = (
        Rotation.from_quat(xyzw).as_euler("ZYX")[:, ::-1].reshape(2, 50, 3)
    )  # (psi, theta, phi) -> (phi, theta, psi)
    np.testing.assert_allclose(ours, ref, atol=1e-12)
    assert ours.dtype == np.float64


@pytest.mark.slow
def test_integral_backstepping_yaw_step_settles_with_conditional_integration(flyart):
    """Table 3.5 on a 30 deg yaw step.

    Once flagged ok while it spun, then (anti-windup sized from the yaw authority) a limit
    cycle of about +-20 deg, ``unstable``. With conditional integration (the yaw integrator
    held while the yaw moment is beyond the 0.14 N m authority, the integrand bounded to
    0.1 rad) it settles: status ok, 2 % settling within the 4 s (3.46 s measured).
    """
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.metrics import scenario_metrics
    from quadctl.sim.scenarios import build_scenario

    sc = build_scenario("yaw-step", flyart, amplitude_deg=30.0, duration=4.0)
    r = simulate(
        "integral-backstepping",
        sc.reference,
        vehicle=flyart,
        gains="thesis",
        config=SimConfig(duration=4.0, log_dt=0.005, attitude_only=True),
    )
    m = scenario_metrics(r, sc)
    assert m["status"] == "ok", m["status_reason"]
    assert m["axes"]["yaw"]["settling_time_s"] < 4.0


@pytest.mark.slow
def test_spinning_vehicle_logs_unwrapped_yaw_and_is_lost_control(flyart):
    """0.5 N m of yaw torque against 0.14 N m of yaw authority spins the vehicle.

    The logged Euler yaw is continuous (it passes -180 deg instead of jumping to +180 deg) and the
    run is lost_control (envelope, then yaw rotation).
    """
    from quadctl.dynamics.rigid_body import Disturbance
    from quadctl.references import AttitudeStep
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig

    dist = Disturbance(
        force_E=np.zeros(3),
        torque_B=np.array([0.0, 0.0, -0.5]),
        force_B=np.zeros(3),
        t_start=np.float64(0.0),
    )
    r = simulate(
        "backstepping",
        AttitudeStep(amplitude=np.zeros(3)),
        gains="thesis",
        vehicle=flyart,
        disturbance=dist,
        config=SimConfig(duration=3.0, log_dt=0.005, attitude_only=True),
    )
    yaw = r.euler[:, 2]
    assert yaw.min() < -2 * math.pi  # more than a full turn, read as such
    assert np.max(np.abs(np.diff(yaw))) < 0.5  # no 2 pi jumps
    assert r.status_name == "lost_control"
    # read as a 30 deg step, the spin's overshoot is that of the unwrapped yaw (above 2 pi:
    # more than 1100 %); the wrapped yaw (within +-180 deg) would cap it at exactly 500 %
    from quadctl.sim.metrics import step_metrics

    spin = step_metrics(r.t, -yaw, 0.0, 0.0, math.radians(30.0))
    assert spin["overshoot_pct"] > 1100.0


def test_one_step_metric_definition_in_the_tuner_too():
    # T(s) = 1 / (tau s + 1): the tuner's linear step response reads the same 0-90 % rise
    # time as the simulator's metric, tau ln 10 (it used to report 10-90 %, tau ln 9)
    from quadctl.tuning.metrics import step_metrics as linear_step_metrics
    from quadctl.tuning.quasipoly import DelayTF

    tau = 0.25
    m = linear_step_metrics(DelayTF.rational([1.0], [tau, 1.0]), bandwidth=1.0 / tau)
    assert m.rise_time == pytest.approx(tau * math.log(10.0), rel=2e-3)
    assert m.settling_time == pytest.approx(tau * math.log(50.0), rel=5e-3)
    assert m.overshoot == pytest.approx(0.0, abs=1e-9)


def _position_run(t, err_E, saturation=None, moving=False):
    """Build a level position run 2 m up, off its reference by ``err_E`` (N, 3).

    The reference is fixed, or ``moving`` along a 1 m figure-8 at 1 rad/s.
    """
    ref = np.zeros((t.size, 3))
    ref[:, 2] = -2.0
    if moving:
        ref[:, 0], ref[:, 1] = np.sin(t), 0.5 * np.sin(2 * t)
    return _run(t, pos_E=ref + err_E, ref_pos_E=ref, saturation=saturation, attitude_only=False)


def test_a_short_run_is_not_judged_for_growth_and_a_long_growing_one_is():
    """Judge growth only past the transient.

    A 1 s hover pushed off by the wind is still in its transient (the error rises as
    0.3 (1 - exp(-t / 0.3)) m): not unstable (the quarter-against-quarter test called it
    so). The same envelope over 10 s doubling every 2.5 s is unstable: the fitted growth
    over the six windows after the first quarter (7.5 s) is about exp(0.277 x 6.25) = 5.6.
    """
    t = np.arange(0, 1, DT)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.3 * (1 - np.exp(-t / 0.3))
    assert assess(_position_run(t, err), attitude_only=False).status == Status.OK
    t = np.arange(0, 10, DT)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.02 * np.exp(math.log(2) / 2.5 * t) * (1.1 + np.sin(4.0 * t))
    a = assess(_position_run(t, err), attitude_only=False)
    assert a.status == Status.UNSTABLE and "grew" in a.reason


def test_random_peaks_of_a_turbulent_hover_are_not_growth():
    """Do not read the random peaks of a turbulent hover as growth.

    A stationary random error (white noise through a 1 s first-order filter, about
    0.2 m RMS per horizontal axis, as the position error of a 10 s hover in 3-6 m/s of
    Dryden turbulence) is stable. Over 100 seeded runs the criterion calls at most 2
    unstable (its false-alarm rate on such signals is about 1 %); the old
    quarter-against-quarter test (last-quarter peak above 1.2 x the third's) called more
    than 20 unstable (it flagged 3 of 16 simulated hovers in turbulence).
    """
    t = np.arange(0, 10, 0.02)
    decay = math.exp(-0.02 / 1.0)
    new_flags = old_flags = 0
    for seed in range(100):
        w = np.random.default_rng(seed).normal(size=(t.size, 3))
        err = np.zeros_like(w)
        for k in range(1, t.size):
            err[k] = decay * err[k - 1] + 0.2 * math.sqrt(1 - decay**2) * w[k]
        err[:, 2] *= 0.3  # less vertical than horizontal, within the altitude envelope
        new_flags += assess(_position_run(t, err), attitude_only=False).status != Status.OK
        e = np.linalg.norm(err, axis=1)
        n = e.size
        p3, p4 = e[n // 2 : 3 * n // 4].max(), e[3 * n // 4 :].max()
        old_flags += bool(p4 > 1.2 * p3 and p4 > 0.1)
    assert new_flags <= 2 and old_flags > 20, (new_flags, old_flags)


def test_altitude_sag_is_lost_control():
    """Call a vehicle that cannot hold its altitude lost control.

    On the figure-8's criteria (1 m envelope, 0.5 m of altitude): a vehicle that tracks
    the horizontal path to 5 cm but sinks 0.9 m (as coupled integral backstepping does at
    1.35 rad/s, its thrust given up to the saturated moments) is lost control when the
    sag passes 0.5 m: at t = 0.5 / 0.09 = 5.56 s for a 0.09 m/s sink.
    """
    from quadctl.sim.scenarios import build_scenario

    crit = build_scenario("figure8", _FLYART()).criteria
    assert crit.position_envelope_m == 1.0 and crit.altitude_envelope_m == 0.5
    t = np.arange(0, 10, DT)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.05 * np.sin(1.35 * t)
    err[:, 2] = 0.09 * t  # +z is down: sinking
    a = assess(_position_run(t, err), attitude_only=False, criteria=crit)
    assert a.status == Status.LOST_CONTROL and "altitude" in a.reason
    assert a.t_event == pytest.approx(0.5 / 0.09, abs=2 * DT)


def test_figure8_envelope_is_the_figure_size():
    # a steady lagged figure-8 (error 0.8 m peak) stays ok; 1.05 m off is no longer flying
    # the 1 m figure: lost control at the first sample beyond 1 m
    from quadctl.sim.scenarios import build_scenario

    crit = build_scenario("figure8", _FLYART()).criteria
    t = np.arange(0, 10, DT)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.8 * np.sin(1.75 * t)
    assert (
        assess(_position_run(t, err, moving=True), attitude_only=False, criteria=crit).status
        == Status.OK
    )
    err[:, 0] = 1.05 * np.sin(1.75 * t)
    a = assess(_position_run(t, err, moving=True), attitude_only=False, criteria=crit)
    assert a.status == Status.LOST_CONTROL and "envelope" in a.reason
    assert a.t_event == pytest.approx(math.asin(1.0 / 1.05) / 1.75, abs=2 * DT)


def test_saturated_and_off_the_reference_is_lost_control():
    """Call a run at its actuators' limits and off the reference lost control.

    Geometric at 2.25 rad/s: saturated 12 of 20 s, about 0.36 m RMS off the figure-8.
    Saturated for 60 % of the last quarter with 0.36 m RMS of error: lost control from the
    start of the last quarter. The same saturation on the reference (0.05 m), or the same
    error saturated 30 % of the time, is ok.
    """
    t = np.arange(0, 20, DT)
    err = np.zeros((t.size, 3))
    err[:, 0] = 0.36 * math.sqrt(2) * np.sin(2.25 * t)  # RMS 0.36 m
    sat = (np.sin(7.0 * t) > -0.31).astype(float)  # saturated ~60 % of the time
    a = assess(_position_run(t, err, saturation=sat, moving=True), attitude_only=False)
    assert a.status == Status.LOST_CONTROL and "saturated" in a.reason
    assert a.t_event == pytest.approx(15.0, abs=DT)
    small = err * (0.05 / 0.36)
    assert assess(_position_run(t, small, sat, True), attitude_only=False).status == Status.OK
    less = (np.sin(7.0 * t) > 0.59).astype(float)  # ~30 %
    assert assess(_position_run(t, err, less, True), attitude_only=False).status == Status.OK


def test_saturated_but_closing_in_on_the_reference_is_not_lost():
    """A large step flown at the actuators' limits is a transient while its error shrinks.

    Backstepping (Table 3.2) on a 30 deg yaw step at 0.5 s, flown for 1 s: the yaw moment
    saturates most of the last quarter, whose error falls from 23 to 6 deg. Here: from 15 to
    2 deg with about 8 deg RMS, saturated throughout. The same saturation with the error
    held at 15 deg (not shrinking) is lost control.
    """
    t = np.arange(0, 1.0, DT)
    euler = np.zeros((t.size, 3))
    closing = np.radians(30.0) * np.exp(-((np.clip(t - 0.5, 0.0, None) / 0.3) ** 2))
    euler[:, 2] = np.radians(30.0) - closing
    sat = (t > 0.1).astype(float)
    ref = np.zeros_like(euler)
    ref[:, 2] = np.radians(30.0)
    r = _run(t, euler, ref_euler=ref, saturation=sat)
    assert assess(r, attitude_only=True).status == Status.OK
    euler[:, 2] = np.radians(30.0) - np.radians(15.0) * (1 + 0.1 * np.sin(40 * t))  # held
    a = assess(_run(t, euler, ref_euler=ref, saturation=sat), attitude_only=True)
    assert a.status == Status.LOST_CONTROL and "saturated" in a.reason


def test_attitude_drift_under_a_held_position_is_not_growth_but_a_growing_swing_is():
    """Judge the attitude error of a position run by its swings, not its level.

    Geometric PID hovering in a 3-6 m/s wind: its pitch drifts 1 deg/s away from the
    logged set-point while the position holds (its integrator takes up the drag), and
    the attitude error's peaks rise steadily (4 of 16 such flights read unstable on the
    peaks). The criterion reads the swings of the attitude error of a position run: a
    drift is ok, a pitch oscillation whose swing doubles every 2.5 s is unstable.
    """
    t = np.arange(0, 10, DT)
    euler = np.zeros((t.size, 3))
    euler[:, 1] = np.radians(1.0) * t + np.radians(0.3) * np.sin(9.0 * t)
    r = _run(t, euler, attitude_only=False)
    r = dataclasses.replace(r, euler_des=np.zeros_like(euler))
    assert assess(r, attitude_only=False).status == Status.OK
    euler[:, 1] = np.radians(0.5) * np.exp(math.log(2) / 2.5 * t) * np.sin(9.0 * t)
    r = dataclasses.replace(_run(t, euler, attitude_only=False), euler_des=np.zeros_like(euler))
    a = assess(r, attitude_only=False)
    assert a.status == Status.UNSTABLE and "attitude error swings grew" in a.reason


def test_one_axis_growing_under_a_steady_error_is_unstable():
    """Judge each axis on its own: a slow unstable yaw mode is masked by a larger roll error.

    Geometric with Table 3.8 on the 0.5 rad/s figure-8: its yaw loop has an unstable pole
    (``quadctl analyze --controller geometric --axis yaw``: growth 0.116 1/s at 6.82
    rad/s); the yaw error swings from 0.004 deg to 0.04 deg in 30 s under a steady
    0.075 deg roll error. Unstable (yaw). A yaw step's decaying transient that couples a
    growing 1 deg roll wobble into the roll axis is not (the run's error as a whole decays).
    """
    t = np.arange(0, 30, DT)
    euler = np.zeros((t.size, 3))
    euler[:, 0] = np.radians(0.075) * np.sin(1.0 * t)
    euler[:, 2] = np.radians(0.002) * np.exp(0.116 * t) * np.sin(6.82 * t)
    a = assess(_position_run(t, np.zeros((t.size, 3)), moving=True), attitude_only=False)
    assert a.status == Status.OK
    r = dataclasses.replace(
        _position_run(t, np.zeros((t.size, 3)), moving=True),
        euler=euler,
        quat_wxyz=eulers_to_quats(euler),
    )
    a = assess(r, attitude_only=False)
    assert a.status == Status.UNSTABLE and "growing yaw oscillation" in a.reason
    t = np.arange(0, 4, DT)
    step = np.zeros((t.size, 3))
    step[:, 2] = math.radians(30.0)
    euler = np.zeros((t.size, 3))
    euler[:, 2] = math.radians(30.0) * (1 - np.exp(-1.5 * t) * np.cos(7.0 * t))
    euler[:, 0] = np.radians(0.2) * (t / 4.0) ** 2 * np.sin(12.0 * t)
    a = assess(_run(t, euler, step), attitude_only=True)
    assert a.status == Status.OK, a.reason


def _ar1(rng, tau, sigma, n, dt):
    """Stationary first-order random error: white noise through a filter of time constant tau."""
    a = math.exp(-dt / tau)
    w = rng.normal(size=(n, 3))
    x = np.zeros((n, 3))
    x[0] = sigma * w[0]
    for k in range(1, n):
        x[k] = a * x[k - 1] + sigma * math.sqrt(1 - a * a) * w[k]
    return x


def _turbulent_figure8(rng, t, tau_pos, attitude):
    """Build a figure-8 whose position error (0.15 m RMS, ``tau_pos`` s) and attitude are random."""
    dt = float(t[1] - t[0])
    err = _ar1(rng, tau_pos, 0.15, t.size, dt) * [1.0, 1.0, 0.3]
    r = _position_run(t, err, moving=True)
    euler = np.radians(attitude)
    return dataclasses.replace(
        r, euler=euler, quat_wxyz=eulers_to_quats(euler), euler_des=np.zeros_like(euler)
    )


def test_stationary_turbulent_errors_are_not_unstable_but_growing_oscillations_are():
    """A stationary random error is not growth; a growing oscillation under the same noise is.

    A figure-8 in slow turbulence: a position error wandering with a 5 s time constant
    (Dryden's u scale over the wind speed, tens of metres over a few m/s) and an attitude
    error of 1 deg RMS (sensor noise through the inner loop), 100 seeded flights. The
    window peaks of such errors rise in order by chance (the criterion without the test
    that the rise is a growing oscillation, a steady drift or large, read 4 of these 100
    as unstable, and 11 of 100 Monte Carlo flights of geometric-pid in 0-10 m/s of
    turbulence); none is. Under the same noise, a roll oscillation at 6 rad/s growing
    twelvefold after the transient is unstable in every one of 20 seeded flights, and a
    steady drift of the position error (backstepping with Table 3.4 in a 1.4 m/s steady
    wind, 7 to 24 cm over 10 s) is unstable too.
    """
    t = np.arange(0, 10, 0.02)
    without = dataclasses.replace(DEFAULT_CRITERIA, growth_coherence=0.0)  # every rise
    flagged = flagged_before = 0
    for seed in range(100):
        rng = np.random.default_rng(seed)
        r = _turbulent_figure8(rng, t, 5.0, _ar1(rng, 1.0, 1.0, t.size, 0.02))
        flagged += assess(r, attitude_only=False).status != Status.OK
        flagged_before += assess(r, attitude_only=False, criteria=without).status != Status.OK
    assert flagged == 0 and flagged_before >= 3, (flagged, flagged_before)
    for seed in range(20):
        rng = np.random.default_rng(1000 + seed)
        attitude = _ar1(rng, 1.0, 0.5, t.size, 0.02)
        attitude[:, 0] += 0.3 * np.exp(0.4 * t) * np.sin(6.0 * t)
        a = assess(_turbulent_figure8(rng, t, 2.0, attitude), attitude_only=False)
        assert a.status == Status.UNSTABLE and "grew" in a.reason, (seed, a.reason)
    drift = np.zeros((t.size, 3))
    drift[:, 0] = 0.24 * (1.0 - np.exp(-t / 4.0)) + 0.01 * np.sin(1.0 * t)
    a = assess(_position_run(t, drift, moving=True), attitude_only=False)
    assert a.status == Status.UNSTABLE and "tracking error envelope grew" in a.reason
