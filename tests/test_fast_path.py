"""The fast default path.

XLA:CPU setting on import, compilation cache, default log rate, ring-buffer delay line, closed-form
geometric feed-forward, derived vehicle quantities.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers import geometric as geo
from quadctl.controllers.gains import GeometricGains
from quadctl.references import AttitudeStep
from quadctl.sim.api import simulate
from quadctl.sim.config import DEFAULT_LOG_DT, SimConfig
from quadctl.vehicle.derived import DERIVED, prepare_vehicle

jax.config.update("jax_enable_x64", True)


def _python(code: str, **env: str) -> subprocess.CompletedProcess:
    base = {
        k: v
        for k, v in os.environ.items()
        if k not in ("XLA_FLAGS", "QUADCTL_FAST_CPU_LOOPS", "QUADCTL_HOST_DEVICES")
    }
    return subprocess.run(
        [sys.executable, "-W", "always", "-c", code],
        capture_output=True,
        text=True,
        env={**base, **env},
        timeout=120,
    )


def test_import_applies_the_fast_loops_and_host_devices():
    code = "import os, quadctl, jax; print(os.environ['XLA_FLAGS']); print(len(jax.devices('cpu')))"
    out = _python(code, QUADCTL_HOST_DEVICES="3")
    assert out.returncode == 0, out.stderr
    flags, n = out.stdout.split("\n")[:2]
    assert "xla_cpu_small_while_loop_byte_threshold=1000000000" in flags
    assert int(n) == 3  # the host device count took effect: JAX started after the import


def test_opt_out_leaves_xla_flags_alone():
    out = _python(
        "import os, quadctl; print(repr(os.environ.get('XLA_FLAGS')))", QUADCTL_FAST_CPU_LOOPS="0"
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "None"


def test_warns_once_when_jax_started_first():
    code = (
        "import jax; jax.numpy.zeros(1).block_until_ready(); import quadctl\n"
        "from quadctl.runtime import xla_flags; print(xla_flags.apply_on_import())"
    )
    out = _python(code)
    assert out.returncode == 0, out.stderr
    assert out.stderr.count("JAX started before quadctl was imported") == 1  # once, not twice
    assert "XLA_FLAGS=" in out.stderr  # the fix is in the message
    assert out.stdout.strip() == "too-late"


@pytest.mark.slow
def test_api_uses_the_persistent_cache(tmp_path):
    code = (
        "import quadctl, jax\n"
        "from quadctl.runtime.compilation_cache import enable_compilation_cache\n"
        "print(enable_compilation_cache()); print(jax.config.jax_compilation_cache_dir)"
    )
    on = _python(code, QUADCTL_CACHE_DIR=str(tmp_path / "c"), QUADCTL_FAST_CPU_LOOPS="0")
    assert on.returncode == 0, on.stderr
    assert on.stdout.split() == [str(tmp_path / "c")] * 2
    off = _python(code, QUADCTL_CACHE_DIR="off", QUADCTL_FAST_CPU_LOOPS="0")
    assert off.stdout.split() == ["None", "None"]


def test_cli_uses_the_persistent_cache(tmp_path):
    cache = tmp_path / "cli-cache"
    out = _python(
        "from quadctl.cli import main; import jax; main(['controllers'])\n"
        "print(jax.config.jax_compilation_cache_dir)",
        QUADCTL_CACHE_DIR=str(cache),
        QUADCTL_FAST_CPU_LOOPS="0",
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == str(cache) and cache.is_dir()


@pytest.mark.slow
def test_default_log_rate_is_200_hz_and_full_rate_on_request():
    ref = AttitudeStep(amplitude=np.array([0.0, 0.3, 0.0]))
    cfg = SimConfig(duration=0.5, attitude_only=True)
    assert cfg.log_every == round(DEFAULT_LOG_DT / 1e-3) == 5
    dec = simulate("backstepping", ref, gains="thesis", config=cfg)
    full = simulate(
        "backstepping",
        ref,
        gains="thesis",
        config=SimConfig(duration=0.5, attitude_only=True, log_dt=1e-3),
    )
    assert dec.t.shape == (100,) and full.t.shape == (500,)
    np.testing.assert_array_equal(dec.quat_wxyz, full.quat_wxyz[::5])  # the same run, sampled
    # a controller slower than 200 Hz logs every update by default
    assert SimConfig(control_dt=0.01).log_every == 1
    assert SimConfig(control_dt=0.002).log_every == 2  # 250 Hz: round(2.5) -> every 2nd


def test_ring_buffer_delay_over_many_wraps():
    # 7-step delay (not a divisor of the run), controller at 1 kHz: meas(k) == x(k - 7) exactly
    ref = AttitudeStep(amplitude=np.array([0.2, 0.4, 0.1]), step_time=np.float64(0.01))
    r = simulate(
        "backstepping",
        ref,
        gains="thesis",
        config=SimConfig(duration=0.3, attitude_only=True, sensor_delay=0.007, log_dt=1e-3),
    )
    d = 7
    np.testing.assert_array_equal(r.meas_quat_wxyz[d:], r.quat_wxyz[:-d])
    np.testing.assert_array_equal(r.meas_omega_B[:d], np.broadcast_to(r.omega_B[0], (d, 3)))
    assert np.abs(r.omega_B[d:] - r.omega_B[:-d]).max() > 1e-3


def test_prepared_vehicle_answers_like_the_parameters(flyart):
    pv = prepare_vehicle(flyart)
    for name in DERIVED + ("mass", "inertia", "K_T", "motor_time_constant", "name"):
        np.testing.assert_array_equal(
            np.asarray(getattr(pv, name)), np.asarray(getattr(flyart, name))
        )
    assert prepare_vehicle(pv) is pv
    leaves = jax.tree_util.tree_leaves(jax.jit(lambda v: v)(pv))
    assert len(leaves) == len(jax.tree_util.tree_leaves(pv))


def _rc_nested_jvp(x, xd, xdd):
    return geo._curve_derivatives(lambda z: geo.rc_from_force(z[:3], z[3]), x, xd, xdd)


@pytest.mark.parametrize("seed", range(4))
def test_closed_form_rc_derivatives_equal_nested_forward_mode(seed):
    """Closed-form R_c, dR_c/dt, d2R_c/dt2 against two nested jvps of R_c(A(t), psi(t)).

    And against central differences of the closed-form rate (independent of both codes).
    """
    rng = np.random.default_rng(seed)
    A = jnp.asarray(rng.normal(size=3) + np.array([0.0, 0.0, -9.0]))
    Ad, Add = jnp.asarray(rng.normal(size=3) * 3), jnp.asarray(rng.normal(size=3) * 10)
    psi, psid, psidd = (jnp.asarray(v) for v in rng.normal(size=3))
    got = geo.rc_from_force_derivatives(A, Ad, Add, psi, psid, psidd)
    want = _rc_nested_jvp(jnp.append(A, psi), jnp.append(Ad, psid), jnp.append(Add, psidd))
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), atol=1e-12, rtol=1e-12)
    h = 1e-5

    def rate(s):
        return geo.rc_from_force_derivatives(
            A + s * Ad + 0.5 * s * s * Add,
            Ad + s * Add,
            Add,
            psi + s * psid + 0.5 * s * s * psidd,
            psid + s * psidd,
            psidd,
        )[1]

    fd = (rate(h) - rate(-h)) / (2 * h)
    np.testing.assert_allclose(np.asarray(got[2]), np.asarray(fd), atol=1e-7)


@pytest.mark.parametrize("mode", [0.0, 1.0])
def test_closed_form_thrust_rate_equals_forward_mode(mode):
    g = dataclasses.replace(GeometricGains(), thrust_mode=np.float64(mode))
    _, _, k_R, _ = geo._gains(g)
    rng = np.random.default_rng(3)
    from quadctl.core.lie import euler_zyx_to_R, hat

    for _ in range(3):
        A = jnp.asarray(rng.normal(size=3) + np.array([0.0, 0.0, -9.0]))
        Ad = jnp.asarray(rng.normal(size=3))
        psi, psid = jnp.asarray(rng.normal()), jnp.asarray(rng.normal())
        R = euler_zyx_to_R(jnp.asarray(rng.normal(size=3) * 0.3))
        R_dot = R @ hat(jnp.asarray(rng.normal(size=3)))
        f, f_dot = jax.jvp(
            lambda a, y, r: geo._thrust(a, y, r, g, k_R), (A, psi, R), (Ad, psid, R_dot)
        )
        R_c, R_c_dot, _ = geo.rc_from_force_derivatives(A, Ad, jnp.zeros(3), psi, psid, 0.0 * psi)
        got = geo._thrust_rate(A, Ad, R, R_dot, R_c, R_c_dot, f, g, k_R)
        np.testing.assert_allclose(float(got), float(f_dot), atol=1e-12, rtol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_closed_form_euler_body_rates_equal_nested_forward_mode(seed):
    from quadctl.core.lie import euler_zyx_to_R, hat, vee

    rng = np.random.default_rng(10 + seed)
    eta, eta_d, eta_dd = (jnp.asarray(rng.normal(size=3) * s) for s in (0.6, 2.0, 5.0))
    R_c, Rd, Rdd = geo._curve_derivatives(euler_zyx_to_R, eta, eta_d, eta_dd)
    want_w = vee(R_c.T @ Rd)
    want_wd = vee(R_c.T @ Rdd - hat(want_w) @ hat(want_w))
    w, wd = geo.euler_body_rates(eta, eta_d, eta_dd)
    np.testing.assert_allclose(np.asarray(w), np.asarray(want_w), atol=1e-12, rtol=0)
    np.testing.assert_allclose(np.asarray(wd), np.asarray(want_wd), atol=1e-12, rtol=0)


def test_frame_rates_equal_the_matrix_form():
    from quadctl.core.lie import hat, vee

    rng = np.random.default_rng(7)
    A = jnp.asarray(rng.normal(size=3) + np.array([0.0, 0.0, -9.0]))
    R_c, Rd, Rdd = geo.rc_from_force_derivatives(
        A,
        jnp.asarray(rng.normal(size=3)),
        jnp.asarray(rng.normal(size=3)),
        jnp.asarray(0.3),
        jnp.asarray(0.5),
        jnp.asarray(-0.2),
    )
    w = vee(R_c.T @ Rd)
    wd = vee(R_c.T @ Rdd - hat(w) @ hat(w))
    got_w, got_wd = geo.frame_rates(R_c, Rd, Rdd)
    np.testing.assert_allclose(np.asarray(got_w), np.asarray(w), atol=1e-13, rtol=0)
    np.testing.assert_allclose(np.asarray(got_wd), np.asarray(wd), atol=1e-12, rtol=0)


def test_contract_traced_once_per_signature_and_breaks_still_caught():
    from quadctl.controllers import get_controller
    from quadctl.controllers.base import ControllerError
    from quadctl.sim import api

    base = get_controller("backstepping")
    traces = []

    def update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only):
        traces.append(1)
        return base.update(t, meas, ref, state, gains, vehicle, dt=dt, attitude_only=attitude_only)

    counted = dataclasses.replace(base, name="counted", update=update)
    ref = AttitudeStep(amplitude=np.array([0.0, 0.2, 0.0]))
    cfg = SimConfig(duration=0.05, attitude_only=True)
    simulate(counted, ref, config=cfg)
    first = len(traces)  # the contract check and the rollout's trace
    simulate(counted, ref, config=cfg)
    assert len(traces) == first  # neither traced again
    api.check_contract(  # a new signature (control period) is checked again
        counted,
        api._preset_vehicle("flyart"),
        counted.default_gains(),
        api._flying_start(api._preset_vehicle("flyart"), ref),
        ref,
        SimConfig(duration=0.1, attitude_only=True, control_dt=2e-3),
    )
    assert len(traces) == first + 1

    def bad_update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only):
        out = base.update(t, meas, ref, state, gains, vehicle, dt=dt, attitude_only=attitude_only)
        return dataclasses.replace(out, wrench=out.wrench[:3])

    broken = dataclasses.replace(base, name="broken", update=bad_update)
    for _ in range(2):  # a failing signature is never recorded as checked
        with pytest.raises(ControllerError, match="wrench of shape"):
            simulate(broken, ref, config=cfg)
    v1, v2 = api._preset_vehicle("flyart"), api._preset_vehicle("flyart")
    assert v1.inertia is not v2.inertia  # the cached preset is handed out as a copy
    np.testing.assert_array_equal(v1.inertia, v2.inertia)


@pytest.mark.parametrize("seed", [0, 1])
def test_quaternion_rotation_equals_the_matrix_also_off_the_unit_sphere(seed):
    """``quat_wxyz_rotate(q, v)`` is ``quat_wxyz_to_R(q) @ v`` for any q (the RK4 stages')."""
    from quadctl.core.lie import quat_wxyz_rotate, quat_wxyz_to_R

    rng = np.random.default_rng(seed)
    v = jnp.asarray(rng.normal(size=3))
    for scale in (1.0, 1.0 + 1e-4, 0.9):  # unit, as inside an RK4 stage, far off
        q = rng.normal(size=4)
        q = jnp.asarray(scale * q / np.linalg.norm(q))
        np.testing.assert_allclose(quat_wxyz_rotate(q, v), quat_wxyz_to_R(q) @ v, atol=1e-14)
    # the conjugate rotates back (R^T v), as the plant's air velocity uses it
    q = jnp.asarray(rng.normal(size=4))
    q = q / jnp.linalg.norm(q)
    conj = q * jnp.array([1.0, -1.0, -1.0, -1.0])
    np.testing.assert_allclose(quat_wxyz_rotate(conj, v), quat_wxyz_to_R(q).T @ v, atol=1e-14)
