"""Wind and drag: Dryden spectra and intensities, drag law at rest, uncontrolled drift."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import signal

from quadctl.controllers.base import Controller, ControlOutput
from quadctl.dynamics.rigid_body import no_disturbance, plant_derivative
from quadctl.dynamics.state import hover_state
from quadctl.dynamics.wind import (
    dryden_discretise,
    dryden_low_altitude,
    gust_profile,
    make_wind,
    wind_init,
    wind_step,
)
from quadctl.references.trajectories import Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.sim.perturbation import Perturbation


def _dryden_psd(omega: np.ndarray, sigma: float, length: float, v: float, axis: int) -> np.ndarray:
    """One-sided PSD over omega [rad/s] of MIL-F-8785C, written out independently."""
    x = length * omega / v
    if axis == 0:
        return sigma**2 * 2.0 * length / (np.pi * v) / (1.0 + x**2)
    return sigma**2 * length / (np.pi * v) * (1.0 + 3.0 * x**2) / (1.0 + x**2) ** 2


def test_dryden_low_altitude_scales():
    # h = 50 ft, W20 = 30 kn: the values of MIL-F-8785C fig. 10 / 11 by the formulas (ft, ft/s).
    h_ft, w20_fts = 50.0, 30 * 1.68781
    sigma, length = dryden_low_altitude(w20_fts * 0.3048, h_ft * 0.3048)
    base = 0.177 + 0.000823 * h_ft
    np.testing.assert_allclose(
        np.asarray(length) / 0.3048, [h_ft / base**1.2] * 2 + [h_ft], rtol=1e-12
    )
    np.testing.assert_allclose(np.asarray(sigma)[2] / 0.3048, 0.1 * w20_fts, rtol=1e-12)
    np.testing.assert_allclose(
        np.asarray(sigma)[0] / np.asarray(sigma)[2], 1.0 / base**0.4, rtol=1e-12
    )


@pytest.fixture(scope="module")
def dryden_run():
    """Return a long seeded run of the discretised filters: 2^21 samples at 10 Hz (58 h)."""
    wind = make_wind((4.0, 3.0, 0.0), turbulence_w20=5.0, altitude=5.0)
    dt, n = 0.1, 2**21
    with jax.enable_x64(True):
        disc = dryden_discretise(jax.tree_util.tree_map(jnp.asarray, wind), dt)
        key = jax.random.PRNGKey(7)
        x0 = wind_init(disc, key)
        keys = jax.random.split(jax.random.fold_in(key, 1), n)

        def body(x, k):
            x = wind_step(x, disc, k)
            return x, disc.C @ x

        _, uvw = jax.jit(lambda x0, keys: jax.lax.scan(body, x0, keys))(x0, keys)
    return wind, dt, np.asarray(uvw)


@pytest.mark.slow
def test_dryden_rms_equals_intensity(dryden_run):
    wind, _, uvw = dryden_run
    rms = np.sqrt(np.mean(uvw**2, axis=0))
    # ~10^4 correlation times: the sample RMS scatters by about 1 %; 4 % bounds it.
    np.testing.assert_allclose(rms, np.asarray(wind.sigma), rtol=0.04)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.slow
def test_dryden_psd_matches_model(dryden_run, axis):
    wind, dt, uvw = dryden_run
    sigma, length, v = float(wind.sigma[axis]), float(wind.length[axis]), float(wind.airspeed)
    f, pxx = signal.welch(uvw[:, axis], fs=1.0 / dt, nperseg=2**14)  # one-sided, per Hz
    model = _dryden_psd(2 * np.pi * f, sigma, length, v, axis) * 2 * np.pi  # per rad/s -> per Hz
    f_c = v / (2 * np.pi * length)  # corner frequency [Hz]
    # One decade across the corner (the PSD falls by 5-20x over it), in 5 log-spaced bands
    # that each average >= 10 Welch bins of ~250 segments: sampling scatter ~3 % per band.
    # The 10 Hz sampling aliases < 0.1 % at 5 f_c.
    edges = np.geomspace(0.5 * f_c, 5.0 * f_c, 6)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        assert sel.sum() >= 10
        ratio = pxx[sel].mean() / model[sel].mean()
        assert abs(ratio - 1.0) < 0.10, (axis, lo, hi, ratio)


def test_gust_shape():
    w = make_wind(gust_E=(0.0, 4.0, 0.0), gust_start=1.0, gust_rise=0.5, gust_hold=2.0)
    with jax.enable_x64(True):

        def g(t):
            return np.asarray(gust_profile(jnp.asarray(t), jax.tree_util.tree_map(jnp.asarray, w)))[
                1
            ]

        np.testing.assert_allclose(
            [g(0.9), g(1.25), g(1.5), g(3.0), g(3.75), g(4.0)], [0, 2, 4, 4, 2, 0], atol=1e-12
        )


def test_drag_at_rest_in_steady_wind(flyart):
    # Level, rotors at hover, at rest; wind 5 m/s from the West (blowing East, +y).
    # Drag law (quadctl.dynamics.aero) with the preset's coefficients, written out:
    # F_y = d_quad_y |5| 5 + k_rd_y (4 Omega_h) 5 (pushes East), F_x = F_z = 0.
    with jax.enable_x64(True):
        x = hover_state(flyart, pos_E=jnp.array([0.0, 0.0, -2.0]))
        thr = x.rotor_speed / flyart.motor_gain
        w = jnp.array([0.0, 5.0, 0.0])
        dx = plant_derivative(0.0, x, thr, flyart, no_disturbance(), w)
        expected_fy = 0.018 * 25.0 + 1.2e-4 * 4.0 * float(flyart.hover_rotor_speed) * 5.0
        np.testing.assert_allclose(
            np.asarray(dx.vel_E) * float(flyart.mass), [0.0, expected_fy, 0.0], atol=1e-12
        )
        # without wind (None) the plant is the thesis's: hover is an equilibrium
        dx0 = plant_derivative(0.0, x, thr, flyart, no_disturbance())
        np.testing.assert_allclose(np.asarray(dx0.vel_E), 0.0, atol=1e-12)


def _open_loop(vehicle) -> Controller:
    """Return a 'controller' that commands the hover wrench and nothing else (no feedback)."""

    @dataclasses.dataclass(frozen=True)
    class NoGains:
        pass

    jax.tree_util.register_dataclass(NoGains, data_fields=[], meta_fields=[])

    def update(t, meas, ref, state, gains, veh, *, dt, attitude_only):
        del t, meas, ref, gains, dt, attitude_only
        wrench = jnp.array([veh.weight, 0.0, 0.0, 0.0])
        return ControlOutput(
            state=state, wrench=wrench, status=jnp.int32(0), euler_des=jnp.zeros(3)
        )

    return Controller(
        "open-loop-hover", "hover thrust, no feedback", NoGains, "test", lambda g, v: (), update
    )


def test_uncontrolled_hover_drifts_with_the_wind(flyart):
    # Level hover in a steady East wind w: m du/dt = -(c u + k u^2) for the relative wind
    # u = w - v_y (c = k_rd_y 4 Omega_h, k = d_quad_y), so with u(0) = w
    #   y(t) = w t - (m/k) ln(1 + k w (1 - exp(-c t/m)) / c).
    w, T = 3.0, 4.0
    cfg = SimConfig(duration=T, sensor_delay=0.0, log_dt=0.01)
    pert = Perturbation(wind=make_wind((0.0, w, 0.0)))
    r = simulate(_open_loop(flyart), Hover(), vehicle=flyart, config=cfg, perturbation=pert)
    # the loop ran to the end (the post-run verdict calls a growing drift UNSTABLE, rightly)
    assert r.status_name in ("ok", "unstable")
    m, k = float(flyart.mass), 0.018
    c = 1.2e-4 * 4.0 * float(flyart.hover_rotor_speed)
    t = r.t
    y = w * t - (m / k) * np.log1p(k * w * (1.0 - np.exp(-c * t / m)) / c)
    # RK4 at 1 kHz: error far below 1e-6 m; 1e-6 bounds it.
    np.testing.assert_allclose(r.pos_E[:, 1], y, atol=1e-6)
    np.testing.assert_allclose(r.pos_E[:, [0, 2]], [[0.0, -2.0]] * len(t), atol=1e-9)
    assert r.pos_E[-1, 1] > 1.0  # it really drifted


@pytest.mark.slow
def test_no_wind_is_bit_for_bit_nominal(flyart):
    cfg = SimConfig(duration=0.5, log_dt=0.01)
    a = simulate("geometric", Hover(), gains="thesis", config=cfg)
    b = simulate("geometric", Hover(), gains="thesis", config=cfg, perturbation=Perturbation())
    np.testing.assert_array_equal(a.pos_E, b.pos_E)
    np.testing.assert_array_equal(a.quat_wxyz, b.quat_wxyz)


def test_turbulence_is_discretised_on_the_host_only(flyart):
    """No batched LAPACK factorisation inside a batched turbulent rollout (it hung XLA:CPU).

    The loop refuses a turbulent wind whose filters were not discretised beforehand;
    ``with_dryden`` (which simulate and simulate_batch apply) discretises a batch flight
    by flight, equal bit for bit to each flight alone; and the batched rollout the API
    compiles then holds no LAPACK call, while the batched discretisation it replaces does.
    """
    from quadctl.controllers import get_controller
    from quadctl.core.pytree import stack_trees
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.api import compiled_rollout
    from quadctl.sim.config import SimError
    from quadctl.sim.loop import FlightInputs, build_rollout
    from quadctl.sim.perturbation import with_dryden

    cfg = SimConfig(duration=0.01)
    ctrl = get_controller("geometric")
    winds = [make_wind((0.0, s, 0.0), turbulence_w20=s) for s in (3.0, 6.0)]
    with jax.enable_x64(True):
        x0 = hover_state(flyart, pos_E=jnp.array([0.0, 0.0, -2.0]))
        args = (x0, flyart, ctrl.default_gains(), Hover(), no_disturbance(), SensorNoise())
        key = jax.random.PRNGKey(0)
        with pytest.raises(SimError, match="with_dryden"):
            jax.eval_shape(
                build_rollout(ctrl, cfg, False),
                FlightInputs(*args, key, Perturbation(wind=winds[0])),
            )
        batch = with_dryden(stack_trees([Perturbation(wind=w) for w in winds]), cfg.dt)
        for i, w in enumerate(winds):
            alone = with_dryden(Perturbation(wind=w), cfg.dt).dryden
            for a, b in zip(alone, batch.dryden):
                np.testing.assert_array_equal(a, b[i])
        keys = jax.vmap(jax.random.PRNGKey)(jnp.arange(2))
        fn = compiled_rollout(ctrl, cfg, False, ("key", "perturbation"))
        hlo = fn.lower(FlightInputs(*args, keys, batch)).as_text()
        batched_disc = jax.jit(jax.vmap(dryden_discretise, in_axes=(0, None)), static_argnums=1)
        control = batched_disc.lower(stack_trees(winds), cfg.dt).as_text()
    assert "lapack" in control.lower()  # the check can fail: the batched discretisation has it
    assert "lapack" not in hlo.lower()
