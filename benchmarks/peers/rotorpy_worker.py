"""RotorPy side of the peer benchmark: one job per process, result as one JSON line.

    python benchmarks/peers/rotorpy_worker.py '{"rate": 1000, "duration": 10, ...}'

RotorPy 3.0.0, its Crazyflie (``crazyflie_params.quad_params``, Izz 2.89e-5 -> 2.86e-5, see
``crazyflie_rotorpy.toml``), ``Multirotor(aero=False)`` (quadctl models no rotor drag),
``control_abstraction='cmd_motor_speeds'``, its ``SE3Control`` (Lee et al. 2010) and the
figure-8 as ``TwoDLissajous(A, B=-A/2, a=w, b=2w, height=h)`` (the z-up image of quadctl's).

``loop``: ``"lean"`` steps ``controller.update`` / ``vehicle.step`` / ``trajectory.update``
directly (RotorPy's own loop less its sensors: the most favourable timing for RotorPy);
``"simulate"`` calls ``rotorpy.simulate.simulate`` (IMU, mocap, estimator and logging each
step, as ``Environment.run`` does). ``integrator``: ``"rk45"`` is RotorPy's default
(``solve_ivp(method='RK45')`` over each step); ``"rk4"`` passes a fixed-step classical RK4
``OdeSolver`` (one step per physics step, as quadctl and crazyflow) through RotorPy's
``integrator_kwargs``.
"""

from __future__ import annotations

import copy
import json
import sys
import time

t_start = time.perf_counter()
import numpy as np  # noqa: E402
from rotorpy.controllers.quadrotor_control import SE3Control  # noqa: E402
from rotorpy.trajectories.lissajous_traj import TwoDLissajous  # noqa: E402
from rotorpy.vehicles.crazyflie_params import quad_params  # noqa: E402
from rotorpy.vehicles.multirotor import Multirotor  # noqa: E402
from scipy.integrate import OdeSolver  # noqa: E402

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from common import FIG8, GRAVITY, P, peak_rss_mb, tracking  # noqa: E402

t_import = time.perf_counter() - t_start


class RK4(OdeSolver):
    """Classical RK4, one fixed step over ``[t0, t_bound]`` (RotorPy integrates one dt per call)."""

    def __init__(self, fun, t0, y0, t_bound, vectorized=False, **extraneous) -> None:
        super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)

    def _step_impl(self):
        t, y, h = self.t, self.y, self.t_bound - self.t
        k1 = self.fun(t, y)
        k2 = self.fun(t + h / 2, y + h / 2 * k1)
        k3 = self.fun(t + h / 2, y + h / 2 * k2)
        k4 = self.fun(t + h, y + h * k3)
        self.y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t = self.t_bound
        return True, None

    def _dense_output_impl(self):
        raise NotImplementedError


def crazyflie_params() -> dict:
    """RotorPy's Crazyflie with Izz clipped to Ixx + Iyy (crazyflie_rotorpy.toml)."""
    qp = copy.deepcopy(quad_params)
    qp["Izz"] = qp["Ixx"] + qp["Iyy"]
    return qp


def initial_state(qp: dict) -> dict:
    """Flying start: on the curve, at its velocity, level, rotors at the hover speed."""
    return {
        "x": FIG8.zup(np.array(0.0), 0),
        "v": FIG8.zup(np.array(0.0), 1),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(4, np.sqrt(qp["mass"] * GRAVITY / (4 * qp["k_eta"]))),
    }


def run(job: dict) -> dict:
    """Run one job; see the module docstring."""
    t0 = time.perf_counter()
    qp = crazyflie_params()
    kwargs = {"method": RK4} if job.get("integrator", "rk4") == "rk4" else None
    x0 = initial_state(qp)
    vehicle = Multirotor(
        qp,
        initial_state=x0,
        control_abstraction="cmd_motor_speeds",
        aero=False,
        integrator_kwargs=kwargs,
    )
    controller = SE3Control(qp)
    a, w, h = FIG8.amplitude, FIG8.omega, FIG8.altitude
    traj = TwoDLissajous(A=a, B=-0.5 * a, a=w, b=2 * w, delta=0.0, height=h)
    dt = 1.0 / job["rate"]
    n = int(round(job["duration"] / dt))
    k_log = int(round(0.01 / dt))
    t_setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    if job.get("loop", "lean") == "lean":
        state, t = copy.deepcopy(x0), 0.0
        pos = []
        for i in range(n):
            if i % k_log == 0:
                pos.append(state["x"].copy())
            flat = traj.update(t)
            state = vehicle.step(state, controller.update(t, state, flat), dt)
            t = (i + 1) * dt
        pos = np.array(pos)
        status = "ok" if np.all(np.isfinite(pos)) else "nan"
    else:
        from rotorpy.estimators.nullestimator import NullEstimator
        from rotorpy.sensors.external_mocap import MotionCapture
        from rotorpy.sensors.imu import Imu
        from rotorpy.simulate import simulate
        from rotorpy.wind.default_winds import NoWind
        from rotorpy.world import World

        world = World.empty((-10, 10, -10, 10, -10, 10))
        mocap = MotionCapture(
            sampling_rate=job["rate"],
            mocap_params={
                "pos_noise_density": np.zeros(3),
                "vel_noise_density": np.zeros(3),
                "att_noise_density": np.zeros(3),
                "rate_noise_density": np.zeros(3),
                "vel_artifact_max": 0,
                "vel_artifact_prob": 0,
                "rate_artifact_max": 0,
                "rate_artifact_prob": 0,
            },
            with_artifacts=False,
        )
        out = simulate(
            world,
            x0,
            vehicle,
            controller,
            traj,
            NoWind(),
            Imu(sampling_rate=job["rate"]),
            mocap,
            NullEstimator(),
            n * dt - 0.5 * dt,
            dt,
            0.25,
            use_mocap=False,
            terminate=False,
        )
        pos = out[1]["x"][::k_log]
        status = str(out[8])
    run_s = time.perf_counter() - t0
    tt = np.arange(len(pos)) * k_log * dt
    res = {
        "side": "rotorpy",
        "loop": job.get("loop", "lean"),
        "integrator": job.get("integrator", "rk4"),
        "precision": "float64",
        "import_s": t_import,
        "setup_s": t_setup,
        "compile_s": 0.0,
        "run_s": run_s,
        "steps": n,
        "N": 1,
        "steps_per_s": n / run_s,
        "vehicle_steps_per_s": n / run_s,
        "ok_fraction": float(status in ("ok", "ExitStatus.TIMEOUT", "ExitStatus.COMPLETE")),
        "status": status,
        "peak_rss_MB": peak_rss_mb(),
    }
    res.update(tracking(tt, np.asarray(pos) @ P.T))
    return res


if __name__ == "__main__":
    print(json.dumps(run(json.loads(sys.argv[1]))))
