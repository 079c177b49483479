"""Faults: loss of effectiveness, stuck rotors, speed cap, delay spike; per-run delay."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_wind import _open_loop

from quadctl.actuators.faults import faulty_throttle, no_faults, rotor_effectiveness
from quadctl.dynamics.rigid_body import no_disturbance, plant_derivative
from quadctl.dynamics.state import hover_state
from quadctl.dynamics.wind import make_wind
from quadctl.references.trajectories import Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.sim.perturbation import Perturbation


def test_loss_of_effectiveness_scales_thrust(flyart):
    # All four rotors at 60 % from t = 1 s: the hover thrust then gives 0.4 g downwards.
    f = dataclasses.replace(no_faults(), effectiveness=np.full(4, 0.6), loe_start=np.float64(1.0))
    with jax.enable_x64(True):
        x = hover_state(flyart, pos_E=jnp.array([0.0, 0.0, -5.0]))
        thr = x.rotor_speed / flyart.motor_gain
        for t, acc_z in ((0.5, 0.0), (1.0, 0.4 * 9.81)):
            eff = rotor_effectiveness(jnp.asarray(t), f)
            dx = plant_derivative(t, x, thr, flyart, no_disturbance(), None, eff)
            np.testing.assert_allclose(np.asarray(dx.vel_E), [0.0, 0.0, acc_z], atol=1e-12)
        # a dead rotor 1 (front-left) alone: roll moment +T_h b/sqrt2 (right side down ... of
        # rotor 1 missing: L = -y T loses -(-b/sqrt2) T_h), pitch moment -x T_h
        f1 = dataclasses.replace(
            no_faults(), effectiveness=np.array([0.0, 1, 1, 1]), loe_start=np.float64(0.0)
        )
        dx = plant_derivative(
            0.0, x, thr, flyart, no_disturbance(), None, rotor_effectiveness(0.0, f1)
        )
        t_h = float(flyart.weight) / 4.0
        lever = float(flyart.arm_length) / np.sqrt(2.0)
        moment = np.asarray(dx.omega_B) * np.asarray(flyart.inertia)
        np.testing.assert_allclose(moment[:2], [-lever * t_h, -lever * t_h], rtol=1e-12)


def test_stuck_rotor_and_speed_cap(flyart):
    f = dataclasses.replace(
        no_faults(),
        stuck=np.array([0.0, 1.0, 0.0, 0.0]),
        stuck_speed=np.array([0.0, 300.0, 0.0, 0.0]),
        stuck_start=np.float64(2.0),
        speed_cap=np.full(4, 500.0),
        cap_start=np.float64(3.0),
    )
    cmd = np.array([50.0, 60.0, 130.0, 140.0])  # throttle
    with jax.enable_x64(True):
        k = float(flyart.motor_gain)
        np.testing.assert_allclose(faulty_throttle(1.0, jnp.asarray(cmd), f, flyart), cmd)
        np.testing.assert_allclose(
            faulty_throttle(2.0, jnp.asarray(cmd), f, flyart), [50, 300 / k, 130, 140]
        )
        np.testing.assert_allclose(
            faulty_throttle(3.0, jnp.asarray(cmd), f, flyart), [50, 300 / k, 500 / k, 500 / k]
        )


@pytest.mark.slow
def test_delay_spike_and_run_time_delay(flyart):
    # Open-loop drift in wind (a moving position to read). Base delay 3 ms (a per-run
    # delay), 12 ms between t = 0.2 s and 0.3 s; the delay line holds 20 ms.
    dt = 1e-3
    cfg = SimConfig(duration=0.4, sensor_delay=0.0, max_sensor_delay=0.02, log_dt=1e-3)
    f = dataclasses.replace(
        no_faults(),
        spike_delay_steps=np.int32(12),
        spike_start=np.float64(0.2),
        spike_end=np.float64(0.3),
    )
    pert = Perturbation(wind=make_wind((0.0, 8.0, 0.0)), faults=f, delay_steps=np.int32(3))
    r = simulate(_open_loop(flyart), Hover(), vehicle=flyart, config=cfg, perturbation=pert)
    k = np.arange(len(r.t))
    delay = np.where((r.t >= 0.2 - 1e-12) & (r.t < 0.3 - 1e-12), 12, 3)
    src = np.maximum(k - delay, 0)
    np.testing.assert_array_equal(r.meas_pos_E, r.pos_E[src])  # exact: a copy of the state
    assert np.ptp(r.pos_E[:, 1]) > 1e-3 and dt == cfg.dt
