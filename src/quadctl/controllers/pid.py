r"""Linear baseline: the lab's cascaded PID on position and Euler angles (docs/design.md, sec. 4).

Designed on the model linearised at hover: ``E = I`` (Euler rates = body rates), no
gyroscopic or rotor-damping compensation, small-angle thrust mapping. Per attitude axis
(phi shown), with gains per unit inertia:

    e = phi_d - phi,   xi = ∫ e dt,   de/dt = phi_dot_d - p
    L = Ixx (ki_phi xi + kp_phi e + kd_phi de/dt)

Position, NED, per axis ``e = p_d - p``, ``de/dt = v_d - v``:

    a      = acc_d + ki xi + kp e + kd de/dt                 (desired acceleration [m/s^2])
    T      = m (g - a_z)                                      (small-angle thrust mapping)
    theta_d = -(cos psi a_x + sin psi a_y) / g,   phi_d = (-sin psi a_x + cos psi a_y) / g

(the hover linearisation of (3.31), ``x_dd = -g (cos psi theta + sin psi phi)``,
``y_dd = -g (sin psi theta - cos psi phi)``, solved for the tilt; at psi = 0,
``theta_d = -a_x/g`` and ``phi_d = a_y/g``), clipped to ``±tilt_max`` (35 deg by default:
the mapping is a small-angle one). ``psi`` is the measured yaw; the yaw set-point is
``ref.yaw``. The reference acceleration ``acc_d`` is fed forward (a linear two-degree-of-
freedom element, as the backstepping law does), and so are its jerk and snap, as the rate and
acceleration of the tilt set-point it asks for (:func:`tilt_feedforward`); the attitude law
adds the set-point's acceleration ``I eta_ddot_d`` (in attitude-only mode the reference's
``euler_acc``). Each is zero unless the run's feed-forward mode is ``rate+acc``.

How the gains were chosen (preset :class:`~quadctl.controllers.gains.PIDGains`):

- Attitude. The backstepping law (3.30), linearised at hover with the reference's
  derivatives zero, is the PD ``I [(1 + a1 a2) e + (a1 + a2) de/dt]`` (3.44) plus the
  cancellation ``-(dL/dp) p`` of the rotor damping. The PID takes ``kp = 1 + a1 a2`` and
  ``kd = a1 + a2 + (dL/dp)/Ixx`` of Table 3.2 (yaw: ``dN/dr = 0``): a linear design keeps
  the damping in the plant ``Ixx s^2 - (dL/dp) s`` and lowers kd by it, so that the loop
  seen at the actuator input is the backstepping loop itself. The integral is small,
  ``ki = 0.05 kp``.
- Position. The horizontal loop ``(kp + kd s + ki/s) T_att(s) / s^2`` is placed well
  below the closed attitude loop's bandwidth; matching the backstepping preset's outer
  loop (Table 3.3) would put the outer crossover on top of the attitude loop.

The crossovers, margins and step figures measured on ``flyart``: docs/controllers.md.

Integrators: explicit Euler at the controller period, limited per axis from the vehicle's
authority (:mod:`quadctl.controllers.integrators`): ``I ki xi`` within 1.25 times the
moment authority at hover thrust (:func:`quadctl.actuators.mixer.moment_authority`) and
``ki xi`` within 1.25 times the position loop's acceleration authority, ``xi_max`` /
``xi_pos_max`` optional caps on top (0: none); held while the axis's command is beyond its
authority and the step would push it further (conditional integration); reset by a fresh
``init``. Like every Euler-angle law it
reports ``Status.SINGULAR`` beyond ``|theta| > 89 deg`` with a safe finite wrench.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp
from jax import Array

from quadctl.controllers.base import AxisPID, Controller, ControllerError
from quadctl.controllers.euler_common import (
    EULER_SINGULAR_LIMIT,
    IntegratorState,
    angle_error,
    euler_with_singularity,
    init_integrators as init,
    integral_attitude_output,
)
from quadctl.controllers.gains import PIDGains
from quadctl.controllers.integrators import (
    POSITION_BAND,
    acceleration_authority,
    integral_limit,
    integrate_conditional,
)
from quadctl.controllers.linearisation import pid_tunable
from quadctl.core.conventions import GRAVITY
from quadctl.core.signals import ControlOutput, Measurement, Reference
from quadctl.vehicle.params import VehicleParams


def _gain_vectors(g: PIDGains) -> tuple[Array, ...]:
    att = tuple(
        jnp.stack([getattr(g, f"{k}_{a}") for a in ("phi", "theta", "psi")])
        for k in ("kp", "kd", "ki")
    )
    pos = tuple(
        jnp.stack([getattr(g, f"{k}_{a}") for a in ("x", "y", "z")]) for k in ("kp", "kd", "ki")
    )
    return att + pos


def attitude_moments(
    euler: Array,
    omega_B: Array,
    euler_d: Array,
    rate_d: Array,
    xi: Array,
    kp: Array,
    kd: Array,
    ki: Array,
    vehicle: VehicleParams,
    acc_d: Array | float = 0.0,
) -> Array:
    """PID moments (L, M, N) [N m] ``I (ki xi + kp e + kd de/dt + acc_d)``.

    ``de/dt = rate_d - omega_B``; ``acc_d`` [rad/s^2] is the set-point's acceleration fed
    forward (zero unless the feed-forward mode is ``rate+acc``).
    """
    e = angle_error(euler_d, euler)
    return vehicle.inertia * (ki * xi + kp * e + kd * (rate_d - omega_B) + acc_d)


def position_acceleration(
    pos_E: Array, vel_E: Array, ref: Reference, xi_pos: Array, kp: Array, kd: Array, ki: Array
) -> Array:
    """Desired acceleration [m/s^2], NED (3,): ``acc_d + ki xi + kp e + kd de/dt``."""
    return ref.acc_E + ki * xi_pos + kp * (ref.pos_E - pos_E) + kd * (ref.vel_E - vel_E)


def position_command(
    pos_E: Array,
    vel_E: Array,
    ref: Reference,
    xi_pos: Array,
    psi: Array,
    kp: Array,
    kd: Array,
    ki: Array,
    mass: Array,
    tilt_max: Array,
) -> tuple[Array, Array]:
    """Thrust T [N] and (phi_d, theta_d) [rad] of the linear position PID (small angles)."""
    a = position_acceleration(pos_E, vel_E, ref, xi_pos, kp, kd, ki)
    thrust = jnp.maximum(mass * (GRAVITY - a[2]), 0.0)
    c, s = jnp.cos(psi), jnp.sin(psi)
    theta_d = -(c * a[0] + s * a[1]) / GRAVITY
    phi_d = (-s * a[0] + c * a[1]) / GRAVITY
    return thrust, jnp.clip(jnp.stack([phi_d, theta_d]), -tilt_max, tilt_max)


def tilt_feedforward(
    ref: Reference, psi: Array, tilt_d: Array, tilt_max: Array
) -> tuple[Array, Array]:
    """Rate [rad/s] and acceleration [rad/s^2] of the tilt set-point's reference part.

    The small-angle mapping applied to the reference acceleration alone,
    ``(-theta_d, phi_d) g = b = R(psi) acc_xy`` with ``R = [[c, s], [-s, c]]``, differentiated
    along the reference (``psi`` turning at its yaw rate ``r`` and acceleration ``r'``,
    ``J = [[0, 1], [-1, 0]]``, ``R' = r R J``)::

        b'  = R (jerk + r J acc)
        b'' = R (snap + 2 r J jerk + r' J acc - r^2 acc)

    returned as ``(phi_dot_d, theta_dot_d)`` and ``(phi_ddot_d, theta_ddot_d)``: the
    reference's jerk and snap fed forward to the attitude loop (linear two-degree-of-freedom
    elements, as ``acc_d`` is for the position loop; zero unless the run's feed-forward mode
    is ``rate+acc``, :mod:`quadctl.references.feedforward`). Without them the attitude loop
    regulates a moving set-point with no rate demand and lags it (about 0.15 s on the
    1.35 rad/s figure-8). Both are zero on an axis whose set-point is clipped at ``tilt_max``.
    """
    c, s = jnp.cos(psi), jnp.sin(psi)
    rot = jnp.array([[c, s], [-s, c]])
    a, j, sn = ref.acc_E[:2], ref.jerk_E[:2], ref.snap_E[:2]
    r, r_dot = ref.yaw_rate, ref.yaw_acc

    def turn(v: Array) -> Array:  # J v
        return jnp.stack([v[1], -v[0]])

    b_dot = rot @ (j + r * turn(a))
    b_ddot = rot @ (sn + 2.0 * r * turn(j) + r_dot * turn(a) - r**2 * a)
    live = jnp.abs(tilt_d) < tilt_max
    to_tilt = jnp.array([1.0, -1.0]) / GRAVITY  # (phi_d, theta_d) = (b_y, -b_x) / g
    rate = jnp.where(live, to_tilt * b_dot[::-1], 0.0)
    acc = jnp.where(live, to_tilt * b_ddot[::-1], 0.0)
    return rate, acc


def update(
    t: Array,
    meas: Measurement,
    ref: Reference,
    state: IntegratorState,
    gains: PIDGains,
    vehicle: VehicleParams,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """One PID update: (T, L, M, N) and the advanced integrators.

    Parameters are as :func:`quadctl.controllers.integral_backstepping.update`.
    """
    del t
    euler, singular = euler_with_singularity(meas.quat_wxyz, EULER_SINGULAR_LIMIT)
    kp, kd, ki, kp_p, kd_p, ki_p = _gain_vectors(gains)
    if attitude_only:
        thrust = vehicle.mass * GRAVITY
        euler_d, rate_d, acc_d = ref.euler, ref.euler_rate, ref.euler_acc
        xi_pos = state.xi_pos
    else:
        thrust, tilt_d = position_command(
            meas.pos_E,
            meas.vel_E,
            ref,
            state.xi_pos,
            euler[2],
            kp_p,
            kd_p,
            ki_p,
            vehicle.mass,
            gains.tilt_max,
        )
        euler_d = jnp.stack([tilt_d[0], tilt_d[1], ref.yaw])
        tilt_rate, tilt_acc = tilt_feedforward(ref, euler[2], tilt_d, gains.tilt_max)
        rate_d = jnp.stack([tilt_rate[0], tilt_rate[1], ref.yaw_rate])
        acc_d = jnp.stack([tilt_acc[0], tilt_acc[1], ref.yaw_acc])
        # anti-windup (quadctl.controllers.integrators): ki xi within 1.25x the
        # acceleration authority, held while the command is beyond it and pushing outwards
        acc_auth = acceleration_authority(vehicle, gains.tilt_max)
        pos_limit = integral_limit(gains.xi_pos_max, acc_auth, ki_p)
        acc = position_acceleration(meas.pos_E, meas.vel_E, ref, state.xi_pos, kp_p, kd_p, ki_p)
        xi_pos = integrate_conditional(
            state.xi_pos, ref.pos_E - meas.pos_E, dt, pos_limit, acc, acc_auth, band=POSITION_BAND
        )
    moments = attitude_moments(
        euler, meas.omega_B, euler_d, rate_d, state.xi_att, kp, kd, ki, vehicle, acc_d
    )
    return integral_attitude_output(
        euler,
        euler_d,
        singular,
        thrust,
        moments,
        state,
        xi_pos,
        vehicle.inertia * ki,
        gains.xi_max,
        vehicle,
        dt,
    )


_PID_AXIS = {"roll": "phi", "pitch": "theta", "yaw": "psi", "x": "x", "y": "y", "z": "z"}


def linearise(axis: str, gains: Mapping[str, float], vehicle: VehicleParams) -> AxisPID:
    """Return the PID's own gains on ``axis``, seen on the linear plant without rotor damping.

    The linear loops of :mod:`quadctl.tuning` model the plant as the backstepping laws see it,
    with the rotor damping (2.40) cancelled; the PID leaves it in, so its derivative gain on
    that plant is ``kd - (dL/dp) / I`` (``dN/dr = 0``: yaw unchanged).
    """
    n = _PID_AXIS[axis]
    kp, kd, ki = (float(gains[f"{k}_{n}"]) for k in ("kp", "kd", "ki"))
    if axis in ("roll", "pitch", "yaw"):
        if vehicle is None:
            raise ControllerError("the PID's attitude linearisation needs a vehicle (damping)")
        i = ("roll", "pitch", "yaw").index(axis)
        kd -= float(vehicle.damping[i]) / float(vehicle.inertia[i])
    return AxisPID(kp=kp, kd=kd, ki=ki)


CONTROLLER = Controller(
    name="pid",
    description="Linear baseline: cascaded PID on position and Euler angles (E = I, small angles)",
    gains_type=PIDGains,
    gains_source=(
        "linear design: attitude = Table 3.2 backstepping linearised at hover (3.44) + small "
        "integral; position crossover 1.5 rad/s (x, y), 3.8 rad/s (z) (quadctl.controllers.pid)"
    ),
    init=init,
    update=update,
    label="pid",
    colour="#9467bd",
    linearise=linearise,
    tunable=pid_tunable(),
)
