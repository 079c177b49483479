"""Where the time of one closed-loop step goes (run by hand), single vehicle.

    python benchmarks/profile_step.py [--controller geometric] [--vehicle flyart] [--repeats 15]

Each stage of the step (reference, controller, mixer and motor command, RK4 plant with
motors, sensors with the delay line, logging) is run alone in a compiled ``fori_loop`` of
20,000 iterations whose carry depends on the stage's output (so XLA cannot hoist it), and
the whole 20 s figure-8 rollout is timed with and without the delay, with full-rate and
100 Hz logging, with the controller at 500 Hz, and with a constant-wrench controller; the
last rows time the whole README-style ``simulate()`` call of the same flight and what it
adds around the compiled rollout. Medians over ``--repeats`` calls, after compilation,
XLA:CPU with the small-loop setting (``quadctl.runtime.xla_flags``) on one device, as wall
time and as CPU time of this process (``time.process_time``: on a shared machine the
process is descheduled part of the wall time, CPU time is not). Prints one Markdown table,
in microseconds per physics step.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import NamedTuple

os.environ.setdefault("QUADCTL_HOST_DEVICES", "1")

import jax
import jax.numpy as jnp
import numpy as np

import quadctl  # noqa: F401 - applies the XLA:CPU setting before JAX starts

N_ITER = 20_000


class Timing(NamedTuple):
    """Median and minimum wall time and median CPU time of repeated calls [s]."""

    median: float
    min: float
    cpu: float

    def __truediv__(self, n: float) -> Timing:
        return Timing(self.median / n, self.min / n, self.cpu / n)

    def __sub__(self, other: Timing) -> Timing:
        return Timing(self.median - other.median, self.min - other.min, self.cpu - other.cpu)


def _median_time(fn, *args, repeats: int) -> Timing:
    jax.block_until_ready(fn(*args))
    ts, cs = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return Timing(float(np.median(ts)), float(np.min(ts)), float(np.median(cs)))


def main() -> None:
    """Run the profile and print the table."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--controller", default="geometric")
    ap.add_argument("--vehicle", default="flyart")
    ap.add_argument("--repeats", type=int, default=15)
    a = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    from jax.flatten_util import ravel_pytree

    from quadctl.actuators.mixer import mix
    from quadctl.actuators.motor import throttle_command
    from quadctl.controllers import get_controller
    from quadctl.controllers.base import Controller, ControlOutput
    from quadctl.dynamics.rigid_body import no_disturbance, plant_derivative
    from quadctl.references import Figure8
    from quadctl.sensors.sensors import SensorNoise, delay_init, delay_push, measure
    from quadctl.sim.api import _as_f64, _flying_start, compiled_rollout, simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.integrators import rk4_step
    from quadctl.sim.loop import FlightInputs
    from quadctl.vehicle import load_vehicle
    from quadctl.vehicle.derived import prepare_vehicle

    ctrl = get_controller(a.controller)
    gains = ctrl.default_gains()
    veh = load_vehicle(a.vehicle)
    ref = Figure8(omega=np.float64(0.5))
    dist = no_disturbance()
    x0, veh, gains, ref, dist, noise = _as_f64(
        (_flying_start(veh, ref), veh, gains, ref, dist, SensorNoise())
    )
    vd = prepare_vehicle(veh)
    key = jax.random.PRNGKey(0)
    dt = 1e-3
    rows: list[tuple[str, float]] = []

    def loop(body, init):
        return jax.jit(lambda c: jax.lax.fori_loop(0, N_ITER, body, c))

    # --- stages alone ------------------------------------------------------------------
    meas0 = measure(delay_init(x0, 10), x0, 10, None, None, None, step=0)

    def ref_body(i, acc):
        r = ref.at(i * dt + acc * 1e-30)
        return acc + r.snap_E[0]

    rows.append(
        (
            "reference (figure-8 to snap)",
            _median_time(loop(ref_body, 0.0), jnp.zeros(()), repeats=a.repeats) / N_ITER,
        )
    )

    c_state0 = ctrl.init(gains, vd)

    def ctrl_body(i, c):
        m, s = c
        out = ctrl.update(i * dt, m, ref.at(i * dt), s, gains, vd, dt=dt, attitude_only=False)
        m = m.__class__(
            pos_E=m.pos_E + 1e-15 * out.wrench[:3],
            vel_E=m.vel_E,
            quat_wxyz=m.quat_wxyz,
            omega_B=m.omega_B,
        )
        return m, out.state

    t_ctrl_ref = _median_time(loop(ctrl_body, None), (meas0, c_state0), repeats=a.repeats) / N_ITER
    rows.append((f"controller ({a.controller}) incl. reference", t_ctrl_ref))

    w0 = jnp.array([veh.weight, 1e-3, -1e-3, 1e-4])

    def mix_body(i, w):
        cmd, sat = mix(w, vd)
        th = throttle_command(cmd, vd)
        return w + 1e-15 * th[0]

    rows.append(
        (
            "mixer + motor command",
            _median_time(loop(mix_body, None), w0, repeats=a.repeats) / N_ITER,
        )
    )
    th0 = throttle_command(mix(w0, vd)[0], vd)

    def plant_body(i, x):
        xf, unravel = ravel_pytree(x)

        def f(tt, xx, th):
            return ravel_pytree(plant_derivative(tt, unravel(xx), th, vd, dist))[0]

        return unravel(rk4_step(f, i * dt, xf, dt, th0))

    rows.append(
        (
            "plant + motors, one RK4 step",
            _median_time(loop(plant_body, None), x0, repeats=a.repeats) / N_ITER,
        )
    )

    def sensor_body(i, c):
        line, x = c
        m = measure(line, x, 10, None, None, None, step=i)
        line = delay_push(line, x, 10, i)
        x = x.__class__(
            pos_E=x.pos_E + 1e-15 * m.pos_E,
            vel_E=x.vel_E,
            quat_wxyz=x.quat_wxyz,
            omega_B=x.omega_B,
            rotor_speed=x.rotor_speed,
        )
        return line, x

    rows.append(
        (
            "sensors: 10-step delay line",
            _median_time(loop(sensor_body, None), (delay_init(x0, 10), x0), repeats=a.repeats)
            / N_ITER,
        )
    )

    # --- the whole loop, variants --------------------------------------------------------
    def rollout_time(controller: Controller, cfg: SimConfig) -> float:
        fn = compiled_rollout(controller, cfg, False)
        n_steps = cfg.n_log * cfg.log_every * cfg.substeps
        inputs = FlightInputs(x0, veh, gains, ref, dist, noise, key)
        return _median_time(fn, inputs, repeats=a.repeats) / n_steps

    hover_w = jnp.array([veh.weight, 0.0, 0.0, 0.0])

    def const_update(t, meas, r, state, g, v, *, dt, attitude_only):
        return ControlOutput(
            state=state,
            wrench=hover_w + 0.0 * meas.pos_E[0],
            status=jnp.int32(0),
            euler_des=jnp.zeros(3),
        )

    const = Controller(
        name="constant",
        description="hover wrench",
        gains_type=type(gains),
        gains_source="-",
        init=ctrl.init,
        update=const_update,
    )
    full = rollout_time(ctrl, SimConfig(duration=20.0, log_dt=0.01))
    variants = [
        ("whole step: log 100 Hz, 10 ms delay", full),
        ("whole step: log every step", rollout_time(ctrl, SimConfig(duration=20.0, log_dt=1e-3))),
        (
            "whole step: no delay",
            rollout_time(ctrl, SimConfig(duration=20.0, log_dt=0.01, sensor_delay=0.0)),
        ),
        (
            "whole step: controller at 500 Hz (control_dt = 2 ms), physics 1 kHz",
            rollout_time(ctrl, SimConfig(duration=20.0, log_dt=0.01, control_dt=2e-3)),
        ),
        (
            "whole step: constant-wrench controller",
            rollout_time(const, SimConfig(duration=20.0, log_dt=0.01)),
        ),
    ]
    rows += variants
    # the README-style call of the same flight (default logging, 200 Hz) and the compiled
    # rollout it calls: the difference is what simulate() adds (checks, casts, result, status)
    readme_cfg = SimConfig(duration=20.0)
    api_rollout = rollout_time(ctrl, readme_cfg)
    n_steps = readme_cfg.n_steps
    api = (
        _median_time(
            lambda: simulate(a.controller, ref, vehicle=a.vehicle, config=readme_cfg).t,
            repeats=a.repeats,
        )
        / n_steps
    )
    rows += [
        ("README-style `simulate()` (log 200 Hz), whole call", api),
        ("... of which the compiled rollout", api_rollout),
        ("... of which simulate() around it", api - api_rollout),
    ]
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, jax "
        f"{jax.__version__}, "
        f"{a.controller} on {a.vehicle}, figure-8, 1 kHz RK4, {jax.device_count()} device(s)"
    )
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(
        "| stage | µs per physics step, wall median | wall minimum | CPU median |\n"
        "|---|---|---|---|"
    )
    for name, t in rows:
        print(f"| {name} | {t.median * 1e6:.3f} | {t.min * 1e6:.3f} | {t.cpu * 1e6:.3f} |")
    for name, t in (("compiled rollout, log 100 Hz", full), ("README-style simulate()", api)):
        print(
            f"| 20 s figure-8 after compilation, {name} [ms] (target <= 10) | "
            f"{t.median * 2e4 * 1e3:.2f} | {t.min * 2e4 * 1e3:.2f} | {t.cpu * 2e4 * 1e3:.2f} |"
        )


if __name__ == "__main__":
    main()
