"""Add your own controller to quadctl, register it, and fly it through the Python API.

A controller is three things (see ``quadctl.controllers.base``):

- a gains pytree (a frozen dataclass of float leaves; its defaults are the preset),
- ``init(gains, vehicle) -> state``: the controller's memory (here none: ``()``),
- ``update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only) -> ControlOutput``
  returning the wrench (T, L, M, N): thrust [N] along -z_B, body moments [N m].

Everything must be written with ``jax.numpy`` so the closed loop stays jit/vmap/grad-able.
This example is a PD on position (small-angle tilt mapping) and a PD on attitude, in NED.

Run it with ``python examples/custom_controller.py``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp
import numpy as np

from quadctl.controllers import Controller, register_controller
from quadctl.core.conventions import GRAVITY
from quadctl.core.lie import quat_wxyz_to_euler_zyx, wrap_angle
from quadctl.core.pytree import pytree_dataclass
from quadctl.core.signals import ControlOutput
from quadctl.dynamics.state import hover_state
from quadctl.references import Hover
from quadctl.sim.api import simulate
from quadctl.sim.config import SimConfig
from quadctl.vehicle import load_vehicle


def _f(x: float) -> Any:
    return dataclasses.field(default_factory=lambda: np.float64(x))


@pytree_dataclass
class PDGains:
    """Gains of the example PD law (per unit inertia / mass)."""

    kp_att: Any = _f(40.0)  # [1/s^2]
    kd_att: Any = _f(10.0)  # [1/s]
    kp_pos: Any = _f(1.0)  # [1/s^2]
    kd_pos: Any = _f(1.5)  # [1/s]


def init(gains: PDGains, vehicle: Any) -> tuple[()]:
    """No internal state."""
    del gains, vehicle
    return ()


def update(
    t: Any,
    meas: Any,
    ref: Any,
    state: Any,
    gains: PDGains,
    vehicle: Any,
    *,
    dt: float,
    attitude_only: bool,
) -> ControlOutput:
    """PD position loop -> (T, roll/pitch set-points) -> PD attitude loop -> (L, M, N)."""
    del t, dt
    euler = quat_wxyz_to_euler_zyx(meas.quat_wxyz)
    if attitude_only:
        thrust, euler_d = vehicle.mass * GRAVITY, ref.euler
    else:
        acc = (
            ref.acc_E
            + gains.kp_pos * (ref.pos_E - meas.pos_E)
            + gains.kd_pos * (ref.vel_E - meas.vel_E)
        )
        thrust = vehicle.mass * (GRAVITY - acc[2])  # NED: z down, thrust along -z_B
        c, s = jnp.cos(euler[2]), jnp.sin(euler[2])
        theta_d = -(c * acc[0] + s * acc[1]) / GRAVITY  # nose up accelerates South (-x)
        phi_d = (-s * acc[0] + c * acc[1]) / GRAVITY  # right side down accelerates East (+y)
        euler_d = jnp.stack([phi_d, theta_d, ref.yaw])
    e = euler_d - euler
    e = e.at[2].set(wrap_angle(e[2]))
    moments = vehicle.inertia * (gains.kp_att * e - gains.kd_att * meas.omega_B)
    wrench = jnp.concatenate([jnp.atleast_1d(thrust), moments])
    return ControlOutput(state=state, wrench=wrench, status=jnp.int32(0), euler_des=euler_d)


MY_PD = Controller(
    name="my-pd",
    description="Example: PD position + PD attitude (examples/custom_controller.py)",
    gains_type=PDGains,
    gains_source="hand-picked example values",
    init=init,
    update=update,
)


def main() -> dict[str, float]:
    """Register ``my-pd`` and fly it from 1 m off the set-point to hover at 2 m altitude."""
    register_controller(MY_PD)
    ref = Hover(pos_E=np.array([0.0, 0.0, -2.0]))
    x0 = hover_state(load_vehicle("flyart"), pos_E=np.array([1.0, -1.0, -1.5]))
    result = simulate("my-pd", ref, x0=x0, config=SimConfig(duration=8.0, log_dt=0.01))
    err = np.linalg.norm(result.pos_E[-1] - np.array([0.0, 0.0, -2.0]))
    summary = {"status": result.status_name, "final_position_error_m": float(err)}
    print(f"my-pd: status {summary['status']}, final position error {err:.3f} m")
    return summary


if __name__ == "__main__":
    main()
