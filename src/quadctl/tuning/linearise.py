"""Discrete-time linearisation of the simulated loop (docs/design.md, section 5).

The model is the Jacobian, by ``jax.jacfwd``, of the very control period the simulator
scans (:func:`quadctl.sim.loop.build_period`): sensors with the delay line (a shift
register at the physics rate), the controller update at its rate with its own state
(integrators), the mixer, the throttle command held for the period (zero-order hold) and
``substeps`` RK4 steps of the plant (rigid body, rotor damping, motor lag). Nothing is
written by hand: a controller's linearisation is whatever its ``update`` computes.

State ``z`` (one control period apart, sample time ``cfg.control_period``): the plant
state, the controller's state and the delay line (oldest entry first: the simulator's
ring buffer is rotated back after each period), flattened by ``ravel_pytree``. At a
trim ``z*`` (hover by default) the period map is ``z+ = F(z, u, r)`` with

* ``u``: additive perturbation of the wrench the mixer receives, ``(T, L, M, N)`` [N, N m]
  (the mixer gets the controller's command plus ``u``);
* ``d``: external disturbance acting on the body (:class:`quadctl.dynamics.rigid_body.
  Disturbance`): force ``(d_fx, d_fy, d_fz)`` [N] in NED and moment ``(d_L, d_M, d_N)``
  [N m] in body axes (wind, a thrust bias: what integral action rejects);
* ``r``: reference perturbation: ``(dx, dy, dz, dpsi)`` [m, rad] in position mode,
  ``(dphi, dtheta, dpsi)`` [rad] in attitude-only mode.

Outputs ``y``: true position [m] (3), Euler angles [rad] (3), body rates [rad/s] (3),
velocity [m/s] (3), the controller's wrench command ``(T, L, M, N)`` [N, N m] (its
deviation from the trim) and the attitude set-point its inner loop tracks
``(phi_d, theta_d, psi_d)`` [rad] (the position loop's command in position mode).

Opening the loop needs no second linearisation. The command ``cmd = C_c z + D_r r``
does not depend on ``u`` within a period (the controller acts before the mixer), so
with the channels ``O`` broken (the mixer gets ``w_O`` instead of ``cmd_O + u_O``) the
state update is ``z+ = (A - B_O C_O) z + B_O w_O``, and the loop gain in python-control's
negative-feedback convention (closed loop ``1 + L = 0``) is

    L_O = (A - B_O C_O,  B_O,  -C_O,  0)        (from w_O to -cmd_O).

Its input sensitivity ``(I + L_O)^-1`` is the closed loop's ``u_O -> cmd_O + u_O``.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import control
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from quadctl.controllers import get_controller
from quadctl.controllers.base import Controller
from quadctl.core.errors import QuadctlError
from quadctl.core.lie import quat_wxyz_to_euler_zyx
from quadctl.core.signals import ControlOutput, Reference
from quadctl.dynamics.rigid_body import Disturbance
from quadctl.dynamics.state import PlantState, hover_state
from quadctl.references import Hover
from quadctl.sensors.sensors import SensorNoise
from quadctl.sim.config import SimConfig
from quadctl.sim.loop import FlightInputs, build_period, initial_carry
from quadctl.vehicle.params import VehicleParams, load_vehicle

CHANNELS = ("T", "L", "M", "N")
"""Wrench channels at which the loop can be opened: thrust [N], moments [N m]."""

DISTURBANCES = ("d_fx", "d_fy", "d_fz", "d_L", "d_M", "d_N")
"""External disturbance inputs: force in NED [N], moment in body axes [N m]."""

OUTPUTS = (
    ("x", "y", "z"),
    ("phi", "theta", "psi"),
    ("p", "q", "r"),
    ("vx", "vy", "vz"),
    tuple(f"cmd_{c}" for c in CHANNELS),
    ("phi_d", "theta_d", "psi_d"),
)
OUTPUT_NAMES = tuple(n for group in OUTPUTS for n in group)
POSITION_REFS = ("ref_x", "ref_y", "ref_z", "ref_psi")
ATTITUDE_REFS = ("ref_phi", "ref_theta", "ref_psi")

HOVER_ALTITUDE = 10.0
"""Altitude of the default hover trim [m] (well clear of the ground contact model)."""

TRIM_TOLERANCE = 1e-8
"""Largest ``|F(z*) - z*|`` accepted for a trim (it must be an equilibrium)."""


class LinearisationError(QuadctlError):
    """The loop cannot be linearised (no equilibrium at the trim, non-finite Jacobian)."""


@dataclass(frozen=True)
class Trim:
    """Operating point of the linearisation: hover at ``pos_E`` with heading ``yaw``."""

    pos_E: tuple[float, float, float] = (0.0, 0.0, -HOVER_ALTITUDE)
    """Position [m], NED."""
    yaw: float = 0.0
    """Heading [rad]."""


@dataclass(frozen=True)
class LinearLoop:
    """The sampled loop linearised at a trim.

    Attributes
    ----------
    A, B, C, D
        ``z+ = A z + B [u; r]``, ``y = C z + D [u; r]`` (NumPy arrays).
    dt
        Sample time [s] (the controller period).
    input_names, output_names
        Signal names of ``[u; r]`` and ``y``.
    trim_wrench
        The controller's wrench at the trim [N, N m], (4,).
    residual
        ``max |F(z*) - z*|`` of the trim.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    trim_wrench: np.ndarray
    residual: float

    def ss(
        self, inputs: tuple[str, ...] | None = None, outputs: tuple[str, ...] | None = None
    ) -> control.StateSpace:
        """python-control discrete state space (sample time ``dt``) of chosen signals."""
        iu = [self.input_names.index(n) for n in (inputs or self.input_names)]
        iy = [self.output_names.index(n) for n in (outputs or self.output_names)]
        return control.ss(
            self.A,
            self.B[:, iu],
            self.C[iy, :],
            self.D[np.ix_(iy, iu)],
            self.dt,
            inputs=[self.input_names[i] for i in iu],
            outputs=[self.output_names[i] for i in iy],
        )

    def loop_gain(self, channels: tuple[str, ...]) -> control.StateSpace:
        """``L`` broken at the wrench ``channels`` (the others closed), module docstring."""
        unknown = set(channels) - set(CHANNELS)
        if not channels or unknown:
            raise LinearisationError(f"open the loop at one or more of {CHANNELS}, got {channels}")
        iu = [self.input_names.index(f"u_{c}") for c in channels]
        iy = [self.output_names.index(f"cmd_{c}") for c in channels]
        b, c = self.B[:, iu], self.C[iy, :]
        names = [f"w_{ch}" for ch in channels]
        return control.ss(self.A - b @ c, b, -c, np.zeros((len(iu), len(iu))), self.dt,
                          inputs=names, outputs=[f"-cmd_{ch}" for ch in channels])  # fmt: skip

    def poles(self) -> np.ndarray:
        """Closed-loop poles: the eigenvalues of ``A`` (z-plane) [-]."""
        return np.linalg.eigvals(self.A)


class _ConstantReference:
    """A reference that is the same at every instant (the trim plus a perturbation)."""

    def __init__(self, ref: Reference) -> None:
        self.ref = ref

    def at(self, t: Any) -> Reference:  # traced time
        del t
        return self.ref


def _perturbed_reference(base: Reference, r: jax.Array, attitude_only: bool) -> Reference:
    if attitude_only:
        return dataclasses.replace(base, euler=base.euler + r[:3], yaw=base.yaw + r[2])
    return dataclasses.replace(
        base,
        pos_E=base.pos_E + r[:3],
        yaw=base.yaw + r[3],
        euler=base.euler.at[2].add(r[3]),
    )


def _perturbed_controller(controller: Controller, u: jax.Array) -> Controller:
    """Wrap ``controller`` so that its wrench reaches the mixer with ``u`` added [N, N m]."""

    def update(*args: Any, **kwargs: Any) -> ControlOutput:
        out = controller.update(*args, **kwargs)
        return dataclasses.replace(out, wrench=out.wrench + u)

    return dataclasses.replace(controller, update=update)


def _outputs(x: PlantState, wrench: jax.Array, euler_des: jax.Array) -> jax.Array:
    euler = quat_wxyz_to_euler_zyx(x.quat_wxyz)
    return jnp.concatenate([x.pos_E, euler, x.omega_B, x.vel_E, wrench, euler_des])


_WRENCH = slice(12, 16)
"""Where the wrench command sits in the outputs (:data:`OUTPUTS`)."""


COMPILER_OPTIONS = {"xla_backend_optimization_level": 0}
"""XLA options of the Jacobian's compilation. The one-period Jacobian runs once per
linearisation (about 10 ms), so its compilation is what costs: 7-15 s of CPU per law at the
default LLVM level, about 40 % less at level 0 (``benchmarks/bench_campaign.py``,
docs/benchmarks.md "Campaign and compile time"); the matrices agree to round-off
(1e-15 on entries up to 50) and the call runs as fast."""


@functools.lru_cache(maxsize=32)
def _jacobian_fn(controller: Controller, cfg: SimConfig) -> Any:
    """Jitted ``(vehicle, gains, pos_E, yaw) -> (A, B, C, D, wrench*, residual)``."""
    n_r = len(ATTITUDE_REFS if cfg.attitude_only else POSITION_REFS)

    def jacobians(
        vehicle: VehicleParams, gains: Any, pos_E: jax.Array, yaw: jax.Array
    ) -> tuple[Any, ...]:
        x0 = hover_state(vehicle, pos_E=pos_E, euler=jnp.array([0.0, 0.0, 1.0]) * yaw)
        ref0 = Hover(pos_E=pos_E, yaw=yaw).at(jnp.zeros(()))
        noise = SensorNoise()
        inputs0 = FlightInputs(x0, vehicle, gains, None, None, noise, jax.random.PRNGKey(0))
        c0 = initial_carry(controller, cfg, inputs0)
        z0, unravel = ravel_pytree((c0.x, c0.ctrl, c0.line))
        n_d = len(DISTURBANCES)

        def step(z: jax.Array, v: jax.Array) -> tuple[jax.Array, jax.Array]:
            u, d, r = v[:4], v[4 : 4 + n_d], v[4 + n_d :]
            dist = Disturbance(force_E=d[:3], torque_B=d[3:], force_B=jnp.zeros(3),
                               t_start=jnp.zeros(()))  # fmt: skip
            ref = _ConstantReference(_perturbed_reference(ref0, r, cfg.attitude_only))
            x, ctrl, line = unravel(z)
            c = dataclasses.replace(c0, x=x, ctrl=ctrl, line=line)
            period = build_period(_perturbed_controller(controller, u), cfg, False)
            c_next, rec = period(c, dataclasses.replace(inputs0, reference=ref, disturbance=dist))
            # The delay line is a ring (slot j mod D holds physics step j): rotate it back
            # so that entry 0 is again the oldest, which makes the map time-invariant.
            line = jax.tree_util.tree_map(lambda a: jnp.roll(a, -cfg.substeps, axis=0), c_next.line)
            z_next = ravel_pytree((c_next.x, c_next.ctrl, line))[0]
            return z_next, _outputs(c.x, rec.wrench - u, rec.euler_des)  # its own command

        v0 = jnp.zeros(4 + n_d + n_r)
        (a, b), (c, d) = jax.jacfwd(step, argnums=(0, 1))(z0, v0)
        z1, y0 = step(z0, v0)
        return a, b, c, d, y0[_WRENCH], jnp.max(jnp.abs(z1 - z0))

    return jax.jit(jacobians, compiler_options=COMPILER_OPTIONS)


def linearise(
    controller: str | Controller,
    vehicle: str | VehicleParams = "flyart",
    gains: Any = None,
    config: SimConfig | None = None,
    trim: Trim | None = None,
) -> LinearLoop:
    """Linearise the simulated loop of ``controller`` at ``trim``.

    Parameters
    ----------
    controller
        Registry name (plugins included) or a ``Controller``.
    vehicle
        Preset name, file or ``VehicleParams``.
    gains
        The controller's gain set; default its preset.
    config
        ``SimConfig``: rates, sensor delay, attitude-only mode, mixer priority (the
        duration is irrelevant).
    trim
        Operating point; default hover 10 m above the origin, heading 0.

    Returns
    -------
    LinearLoop
        The closed loop: inputs ``u_T, u_L, u_M, u_N``, the disturbances
        :data:`DISTURBANCES` and the reference perturbations,
        outputs :data:`OUTPUT_NAMES`; :meth:`LinearLoop.loop_gain` opens it.

    Raises
    ------
    LinearisationError
        If the trim is not an equilibrium of the loop or the Jacobian is not finite.
    """
    ctrl = get_controller(controller) if isinstance(controller, str) else controller
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    g = ctrl.default_gains() if gains is None else gains
    cfg = config or SimConfig()
    tr = trim or Trim()
    with jax.enable_x64(True):
        fn = _jacobian_fn(ctrl, cfg)
        cast = functools.partial(jax.tree_util.tree_map, lambda a: np.asarray(a, np.float64))
        out = fn(cast(veh), cast(g), np.asarray(tr.pos_E, np.float64), np.float64(tr.yaw))
        a, b, c, d, wrench0, resid = jax.device_get(out)
    if not all(np.all(np.isfinite(m)) for m in (a, b, c, d)):
        raise LinearisationError(f"the linearisation of '{ctrl.name}' at the trim is not finite")
    if not resid <= TRIM_TOLERANCE * max(1.0, float(np.max(np.abs(tr.pos_E)))):
        raise LinearisationError(
            f"the trim is not an equilibrium of the '{ctrl.name}' loop "
            f"(|F(z*) - z*| = {float(resid):.3g})"
        )
    refs = ATTITUDE_REFS if cfg.attitude_only else POSITION_REFS
    return LinearLoop(
        A=a,
        B=b,
        C=c,
        D=d,
        dt=cfg.control_period,
        input_names=tuple(f"u_{ch}" for ch in CHANNELS) + DISTURBANCES + refs,
        output_names=OUTPUT_NAMES,
        trim_wrench=wrench0,
        residual=float(resid),
    )
