"""Cross-check of quadctl's plant against RotorPy's (an independent implementation).

Skipped unless RotorPy is installed (it is in the ``bench`` extra, installed into a venv of
its own, see docs/peers.md; the main test venv does not have it).

Both sides fly RotorPy's Crazyflie (``benchmarks/peers/crazyflie_rotorpy.toml``: RotorPy's
numbers, Izz clipped to Ixx + Iyy, quadctl's rotor damping off) open loop, with the same
constant rotor-speed commands, from the same tilted, spinning, moving initial state, with
RotorPy's aerodynamic extras off (``aero=False``: no rotor drag, induced inflow or
parasitic drag). quadctl integrates its plant (rigid body + first-order rotor lag) with
its RK4 at 1 kHz; RotorPy integrates with ``solve_ivp(DOP853, rtol=1e-12, atol=1e-12)``
over each step, i.e. to near machine precision, so the difference is quadctl's own
discretisation error plus any modelling difference.

Convention map (benchmarks/peers/common.py): z-up world / FLU body / xyzw to NED / FRD / wxyz
through ``P = diag(1, -1, -1)``: ``p_NED = P p``, ``v_NED = P v``, ``R_EB = P R P``,
``omega_FRD = P omega_FLU``; rotor i is rotor i on both sides (1 front-left, clockwise seen
from above).
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

rotorpy_multirotor = pytest.importorskip("rotorpy.vehicles.multirotor")
from rotorpy.vehicles.crazyflie_params import quad_params  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from quadctl.dynamics.rigid_body import ground_projection, no_disturbance, plant_derivative  # noqa: E402
from quadctl.dynamics.state import PlantState  # noqa: E402
from quadctl.sim.integrators import rk4_step  # noqa: E402
from quadctl.vehicle import load_vehicle  # noqa: E402

VEHICLE = Path(__file__).resolve().parent.parent / "benchmarks" / "peers" / "crazyflie_rotorpy.toml"
P = np.diag([1.0, -1.0, -1.0])
DT = 1e-3
T_END = 1.0


def _rotorpy_params() -> dict:
    qp = copy.deepcopy(quad_params)
    qp["Izz"] = qp["Ixx"] + qp["Iyy"]  # RotorPy's 2.89e-5 violates the triangle inequality
    return qp


def _initial_state_zup(hover: float) -> dict:
    return {
        "x": np.array([0.4, -0.3, 10.0]),
        "v": np.array([0.3, -0.2, 0.1]),
        "q": Rotation.from_euler("xyz", [0.2, -0.1, 0.3]).as_quat(),  # xyzw
        "w": np.array([0.5, -0.3, 0.2]),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(4, hover),
    }


def _to_quadctl(s: dict) -> dict[str, np.ndarray]:
    """Map a RotorPy state (z-up, FLU, xyzw) to PlantState fields (NED, FRD, wxyz)."""
    R = P @ Rotation.from_quat(s["q"]).as_matrix() @ P
    xyzw = Rotation.from_matrix(R).as_quat()
    return {
        "pos_E": P @ s["x"],
        "vel_E": P @ s["v"],
        "quat_wxyz": np.roll(xyzw, 1),
        "omega_B": P @ s["w"],
        "rotor_speed": np.asarray(s["rotor_speeds"], dtype=float),
    }


def _fly_rotorpy(cmd: np.ndarray) -> list[dict]:
    qp = _rotorpy_params()
    hover = np.sqrt(qp["mass"] * 9.81 / (4 * qp["k_eta"]))
    s = _initial_state_zup(hover)
    veh = rotorpy_multirotor.Multirotor(
        qp,
        initial_state=s,
        control_abstraction="cmd_motor_speeds",
        aero=False,
        integrator_kwargs={"method": "DOP853", "rtol": 1e-12, "atol": 1e-12},
    )
    out = [copy.deepcopy(s)]
    for _ in range(round(T_END / DT)):
        s = veh.step(s, {"cmd_motor_speeds": cmd}, DT)
        out.append(copy.deepcopy(s))
    return out


def _fly_quadctl(x0_fields: dict[str, np.ndarray], cmd: np.ndarray, n_sub: int = 1) -> PlantState:
    """Fly quadctl's plant with RK4 at ``DT / n_sub``, sampled every ``DT`` (state 0 first)."""
    with jax.enable_x64(True):
        x0 = PlantState(**{k: jnp.asarray(a, dtype=jnp.float64) for k, a in x0_fields.items()})
        v = dataclasses.replace(load_vehicle(VEHICLE), solidity=np.float64(0.0))  # no D_stab
        # motor_gain = 1: the throttle is the rotor-speed command
        throttle = jnp.asarray(cmd, dtype=jnp.float64) / v.motor_gain
        dist = no_disturbance()
        h = DT / n_sub

        def sub(x: PlantState, _: None) -> tuple[PlantState, None]:
            x = rk4_step(plant_derivative, 0.0, x, h, throttle, v, dist)
            return ground_projection(x)[0], None  # renormalises the quaternion, as RotorPy

        def body(x: PlantState, _: None) -> tuple[PlantState, PlantState]:
            x = jax.lax.scan(sub, x, None, length=n_sub)[0]
            return x, x

        _, traj = jax.lax.scan(body, x0, None, length=round(T_END / DT))

        def with_x0(a0: jax.Array, a: jax.Array) -> np.ndarray:
            return np.concatenate([np.asarray(a0)[None], np.asarray(a)])

        return jax.tree_util.tree_map(with_x0, x0, traj)


def _errors(ref: list[dict], q: PlantState) -> dict[str, float]:
    """Largest differences over the flight, in NED/FRD."""
    rot_r = np.array([P @ Rotation.from_quat(s["q"]).as_matrix() @ P for s in ref])
    rot_q = Rotation.from_quat(np.roll(np.asarray(q.quat_wxyz), -1, axis=1)).as_matrix()
    rel = Rotation.from_matrix(np.einsum("nji,njk->nik", rot_q, rot_r))
    ang = np.linalg.norm(rel.as_rotvec(), axis=1)
    return {
        "pos": np.max(np.abs(np.asarray(q.pos_E) - np.array([P @ s["x"] for s in ref]))),
        "vel": np.max(np.abs(np.asarray(q.vel_E) - np.array([P @ s["v"] for s in ref]))),
        "att": np.max(ang),
        "omega": np.max(np.abs(np.asarray(q.omega_B) - np.array([P @ s["w"] for s in ref]))),
        "rotor": np.max(
            np.abs(np.asarray(q.rotor_speed) - np.array([s["rotor_speeds"] for s in ref]))
        ),
    }


# Tolerances: position [m], velocity [m/s], attitude (angle of R_q^T R_r) [rad], body rates
# [rad/s], rotor speeds [rad/s]. The differences measured are RK4's discretisation error at
# 1 kHz (they shrink 10-16x when quadctl's step is halved, see test_difference_is_discretisation):
# at most 3e-8, 2e-7, 3e-6, 3e-5, 4e-8 in the aggressive case, 1e-11 .. 1e-9 otherwise. The
# tolerances leave a factor of 10 over the aggressive case; a frame, sign or rotor-numbering
# error, a wrong lever arm or coefficient gives differences of order 1e-3 .. 1.
TOL = {"pos": 1e-6, "vel": 1e-5, "att": 3e-5, "omega": 3e-4, "rotor": 1e-6}
CASES = [
    (1.0, 1.0, 1.0, 1.0),  # hover thrust: free rotation of a tilted, spinning, moving body
    (1.01, 0.99, 1.005, 0.995),  # roll, pitch and yaw moments, rotors spinning up/down
    (1.2, 0.8, 1.2, 0.8),  # aggressive: large yaw moment, strong rotor-lag transient
]


def _hover_speed() -> float:
    qp = _rotorpy_params()
    return float(np.sqrt(qp["mass"] * 9.81 / (4 * qp["k_eta"])))


@pytest.mark.parametrize("scale", CASES)
def test_open_loop_matches_rotorpy(scale: tuple[float, float, float, float]) -> None:
    """Same constant rotor commands, same initial state: the same 1 s trajectory (``TOL``)."""
    cmd = _hover_speed() * np.asarray(scale)
    ref = _fly_rotorpy(cmd)
    # the flight is not trivial: it moves and turns
    pos_r = np.array([s["x"] for s in ref])
    assert np.ptp(pos_r, axis=0).max() > 0.05
    assert np.max(np.linalg.norm([s["w"] for s in ref], axis=1)) > 0.1
    err = _errors(ref, _fly_quadctl(_to_quadctl(ref[0]), cmd))
    for k, tol in TOL.items():
        assert err[k] < tol, (k, err[k], tol)


def test_difference_is_discretisation() -> None:
    """Halving quadctl's step shrinks the difference ~16x (RK4, 4th order): no model error.

    Aggressive case; the ratio asked for is 8 (a modelling difference would not shrink at all).
    """
    cmd = _hover_speed() * np.asarray(CASES[2])
    ref = _fly_rotorpy(cmd)
    x0 = _to_quadctl(ref[0])
    e1, e2 = _errors(ref, _fly_quadctl(x0, cmd, 1)), _errors(ref, _fly_quadctl(x0, cmd, 2))
    for k in ("pos", "vel", "att", "omega", "rotor"):
        assert e1[k] / e2[k] > 8.0, (k, e1[k], e2[k])
