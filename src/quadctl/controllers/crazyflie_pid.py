r"""The Crazyflie's on-board cascaded PID, in quadctl's frames and SI units.

Structure and default gains as the Crazyflie firmware documents its PID controller
(position and velocity loops, then attitude and rate loops, then the "legacy" X mixing);
written from that description, not from the firmware's code. The firmware works in degrees,
deg/s and motor-command counts (PWM 0-65535); the gains below keep its units and say how
each becomes SI. Frames are quadctl's (NED, FRD): every loop acts on the error in the
physical sense the firmware's does (roll right side down, pitch nose up, yaw clockwise seen
from above), so no sign is copied.

Per update (the firmware runs position and velocity at 100 Hz and attitude and rates at
500 Hz; here all at the simulation's control rate):

    v_d     = clip(kp_pos (p_d - p), v_max)        (P on position [m/s]; no velocity feed-forward,
                                                    the set-points being positions only)
    e_v     = R(psi)^T (v_d - v)        forward, right, down components [m/s]
    pitch_d = -clip(kp_vxy e_f + ki_vxy int e_f, tilt_max)            [deg]
    roll_d  = +clip(kp_vxy e_r + ki_vxy int e_r, tilt_max)            [deg]
    c_T     = max(thrust_base + thrust_scale (kp_vz e_u + ki_vz int e_u), thrust_min)
              e_u = -e_down, c_T in counts, at most 65535
    w_d     = kp_att e_att + ki_att int e_att + kd_att d e_att/dt     (deg -> deg/s)
    u       = kp_rate e_w + ki_rate int e_w + kd_rate d e_w/dt        (deg/s -> counts)

The mixing adds ``+-u_roll/2``, ``+-u_pitch/2`` and ``+-u_yaw`` to the thrust command of
the four motors, so with ``k`` the thrust per count of one rotor near hover [N/count] and
``l = arm / sqrt(2)``:

    T = 4 k c_T,   L = 2 l k u_roll,   M = 2 l k u_pitch,   N = 4 (K_Q / K_T) k u_yaw

``k`` comes from the vehicle's identified PWM map at hover (``thrust_per_count_N``, for
``crazyflie-nanobench`` at 3.3 V); it is the only number that ties the firmware's counts to
a vehicle. Integrators: explicit Euler at the control period, clamped (the firmware's
limits; the velocity ones ASSUMED); derivatives on the error, by finite difference.

Not in the shipped registry (the campaigns fly the thesis laws): it is a plugin,
``quadctl simulate --plugin src/quadctl/controllers/crazyflie_pid.py --controller
crazyflie-pid``, or ``register_controller(CONTROLLER)`` from Python.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.controllers.base import Controller
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import quat_wxyz_to_euler_zyx, wrap_angle
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.vehicle.params import VehicleParams

DEG = float(np.pi / 180.0)
"""Radians per degree."""


def _f(x: float) -> Any:
    return dataclasses.field(default_factory=lambda: np.float64(x))


@pytree_dataclass
class CrazyfliePIDGains:
    """Firmware defaults (units as the firmware's: deg, deg/s, counts)."""

    kp_pos_xy: Any = _f(2.0)  # [1/s]: m of error -> m/s of velocity set-point
    kp_pos_z: Any = _f(2.0)  # [1/s]
    ki_pos_z: Any = _f(0.5)  # [1/s^2]
    v_max_xy: Any = _f(1.0)  # [m/s]
    v_max_z: Any = _f(1.0)  # [m/s]
    kp_vxy: Any = _f(25.0)  # [deg per m/s]
    ki_vxy: Any = _f(1.0)  # [deg per m]
    kp_vz: Any = _f(25.0)  # [(m/s^2-like units) per m/s], times thrust_scale -> counts
    ki_vz: Any = _f(15.0)  # [per m]
    xi_v_max_xy: Any = _f(2.0)  # [m] ASSUMED integrator clamp
    xi_v_max_z: Any = _f(5.0)  # [m] ASSUMED integrator clamp
    tilt_max_deg: Any = _f(20.0)  # [deg] roll and pitch set-point limit
    thrust_base: Any = _f(36000.0)  # [counts]
    thrust_scale: Any = _f(1000.0)  # [counts per unit of the vz loop]
    thrust_min: Any = _f(20000.0)  # [counts]
    kp_att_rp: Any = _f(6.0)  # [1/s]: deg -> deg/s
    ki_att_rp: Any = _f(3.0)  # [1/s^2]
    kp_att_yaw: Any = _f(6.0)  # [1/s]
    ki_att_yaw: Any = _f(1.0)  # [1/s^2]
    kd_att_yaw: Any = _f(0.35)  # [-]
    xi_att_max_rp: Any = _f(20.0)  # [deg s]
    xi_att_max_yaw: Any = _f(360.0)  # [deg s]
    kp_rate_rp: Any = _f(250.0)  # [counts per deg/s]
    ki_rate_rp: Any = _f(500.0)  # [counts per deg]
    kd_rate_rp: Any = _f(2.5)  # [counts per deg/s^2]
    kp_rate_yaw: Any = _f(120.0)  # [counts per deg/s]
    ki_rate_yaw: Any = _f(16.7)  # [counts per deg]
    xi_rate_max_rp: Any = _f(33.3)  # [deg]
    xi_rate_max_yaw: Any = _f(166.7)  # [deg]
    thrust_per_count_N: Any = _f(1.27e-6)  # [N/count] one rotor near hover (see module)


@pytree_dataclass
class CrazyfliePIDState:
    """Integrators and the previous errors (for the derivative terms)."""

    xi_pos_z: Array  # [m s]
    xi_v: Array  # (forward, right, up) [m]
    xi_att: Array  # (roll, pitch, yaw) [deg s]
    xi_rate: Array  # [deg]
    e_att_prev: Array  # [deg]
    e_rate_prev: Array  # [deg/s]
    started: Array  # 0 before the first update (no derivative yet), 1 after


def init(gains: CrazyfliePIDGains, vehicle: VehicleParams) -> CrazyfliePIDState:
    """Zero integrators."""
    del gains, vehicle
    z = jnp.zeros(3)
    return CrazyfliePIDState(
        xi_pos_z=jnp.zeros(()),
        xi_v=z,
        xi_att=z,
        xi_rate=z,
        e_att_prev=z,
        e_rate_prev=z,
        started=jnp.zeros(()),
    )


def _clamp(x: Array, limit: Array) -> Array:
    return jnp.clip(x, -limit, limit)


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: CrazyfliePIDState,
    g: CrazyfliePIDGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One update of the cascade (module docstring): the wrench and the new state."""
    del t
    euler = quat_wxyz_to_euler_zyx(meas.quat_wxyz)
    psi = euler[2]
    c, s = jnp.cos(psi), jnp.sin(psi)
    # position -> velocity set-point (NED); z with its small integral
    e_p = ref.pos_E - meas.pos_E
    xi_pos_z = state.xi_pos_z + (-e_p[2]) * dt
    vz_up = g.kp_pos_z * (-e_p[2]) + g.ki_pos_z * xi_pos_z
    v_d = jnp.stack(
        [
            _clamp(g.kp_pos_xy * e_p[0], g.v_max_xy),
            _clamp(g.kp_pos_xy * e_p[1], g.v_max_xy),
            -_clamp(vz_up, g.v_max_z),
        ]
    )
    e_v = v_d - meas.vel_E
    e_body = jnp.stack([c * e_v[0] + s * e_v[1], -s * e_v[0] + c * e_v[1], -e_v[2]])
    lim_v = jnp.stack([g.xi_v_max_xy, g.xi_v_max_xy, g.xi_v_max_z])
    xi_v = _clamp(state.xi_v + e_body * dt, lim_v)
    pitch_d = -_clamp(g.kp_vxy * e_body[0] + g.ki_vxy * xi_v[0], g.tilt_max_deg)
    roll_d = _clamp(g.kp_vxy * e_body[1] + g.ki_vxy * xi_v[1], g.tilt_max_deg)
    c_thrust = jnp.clip(
        g.thrust_base + g.thrust_scale * (g.kp_vz * e_body[2] + g.ki_vz * xi_v[2]),
        g.thrust_min,
        65535.0,
    )
    euler_d_deg = jnp.stack([roll_d, pitch_d, ref.yaw / DEG])
    if attitude_only:
        euler_d_deg = ref.euler / DEG
        c_thrust = vehicle.mass * GRAVITY / (4.0 * g.thrust_per_count_N)
    # attitude (deg) -> rate set-point (deg/s)
    e_att = (euler_d_deg - euler / DEG).at[2].set(wrap_angle(euler_d_deg[2] * DEG - psi) / DEG)
    kp_a = jnp.stack([g.kp_att_rp, g.kp_att_rp, g.kp_att_yaw])
    ki_a = jnp.stack([g.ki_att_rp, g.ki_att_rp, g.ki_att_yaw])
    kd_a = jnp.stack([0.0, 0.0, g.kd_att_yaw])  # roll and pitch: no derivative
    lim_a = jnp.stack([g.xi_att_max_rp, g.xi_att_max_rp, g.xi_att_max_yaw])
    xi_att = _clamp(state.xi_att + e_att * dt, lim_a)
    de_att = state.started * (e_att - state.e_att_prev) / dt
    rate_d = kp_a * e_att + ki_a * xi_att + kd_a * de_att
    # rates (deg/s) -> moment commands (counts)
    e_rate = rate_d - meas.omega_B / DEG
    kp_r = jnp.stack([g.kp_rate_rp, g.kp_rate_rp, g.kp_rate_yaw])
    ki_r = jnp.stack([g.ki_rate_rp, g.ki_rate_rp, g.ki_rate_yaw])
    kd_r = jnp.stack([g.kd_rate_rp, g.kd_rate_rp, 0.0])  # yaw rate: no derivative
    lim_r = jnp.stack([g.xi_rate_max_rp, g.xi_rate_max_rp, g.xi_rate_max_yaw])
    xi_rate = _clamp(state.xi_rate + e_rate * dt, lim_r)
    de_rate = state.started * (e_rate - state.e_rate_prev) / dt
    u = jnp.clip(kp_r * e_rate + ki_r * xi_rate + kd_r * de_rate, -32767.0, 32767.0)
    # counts -> SI through the mixing
    k = g.thrust_per_count_N
    lever = vehicle.arm_length / jnp.sqrt(2.0)
    wrench = jnp.stack(
        [
            4.0 * k * c_thrust,
            2.0 * lever * k * u[0],
            2.0 * lever * k * u[1],
            4.0 * (vehicle.K_Q / vehicle.K_T) * k * u[2],
        ]
    )
    new = CrazyfliePIDState(
        xi_pos_z=xi_pos_z,
        xi_v=xi_v,
        xi_att=xi_att,
        xi_rate=xi_rate,
        e_att_prev=e_att,
        e_rate_prev=e_rate,
        started=jnp.ones(()),
    )
    return ControlOutput(state=new, wrench=wrench, status=jnp.int32(0), euler_des=euler_d_deg * DEG)


CONTROLLER = Controller(
    name="crazyflie-pid",
    description="The Crazyflie firmware's default cascaded PID (position, velocity, attitude, "
    "rate), firmware units converted to SI through the vehicle's thrust per count",
    gains_type=CrazyfliePIDGains,
    gains_source="Crazyflie firmware PID controller defaults as documented "
    "(quadctl.controllers.crazyflie_pid); thrust per count from crazyflie-nanobench at 3.3 V",
    init=init,
    update=update,
    label="crazyflie-pid",
    colour="#17becf",
)
