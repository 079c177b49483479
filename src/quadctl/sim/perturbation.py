"""``Perturbation``: what a robustness run adds to the nominal loop (all optional).

One pytree, so a population of perturbed flights is one ``vmap`` over it. Each field feeds
a stage of the loop (:mod:`quadctl.sim.loop`): the wind goes into the disturbance channel
(:meth:`Perturbation.disturbances`, :mod:`quadctl.sim.disturbances`: the drag it brings,
:mod:`quadctl.dynamics.wind`, :mod:`quadctl.dynamics.aero`), the faults into the actuator
stage (:mod:`quadctl.actuators.faults`), the IMU and motion-capture model into the sensor
channel (:mod:`quadctl.sim.sensing`), the per-run sensor delay into the sensor stage's
delay line, the controller period into the controller's rate hold, the software model into
the controller and mixer. A field left ``None`` costs nothing: its stage is absent from the
traced loop, and a run with ``Perturbation()`` (or none) is the nominal thesis loop, bit
for bit.
"""

from __future__ import annotations

import dataclasses

from jax import Array

from quadctl.actuators.faults import Faults
from quadctl.core.pytree import pytree_dataclass
from quadctl.dynamics.wind import DrydenDiscrete, Wind
from quadctl.sensors.imu import SensorModel
from quadctl.sim.disturbances import WindField
from quadctl.vehicle.params import VehicleParams


@pytree_dataclass
class Perturbation:
    """Optional perturbations of one run (``None``: absent)."""

    wind: Wind | None = None
    """``Wind``: steady wind, gust and Dryden turbulence; switches the aerodynamic drag on."""
    faults: Faults | None = None
    """``Faults``: loss of effectiveness, stuck rotors, speed cap, delay spike."""
    sensors: SensorModel | None = None
    """``SensorModel``: IMU and motion capture (``quadctl.sensors.imu``); replaces the
    simple ``SensorNoise`` of the run when given."""
    delay_steps: Array | None = None
    """Sensor delay of this run [physics steps] (int), at most the run's delay buffer
    (``SimConfig.max_sensor_delay``); ``None`` uses ``SimConfig.sensor_delay``."""
    dryden: DrydenDiscrete | None = None
    """``DrydenDiscrete`` of ``wind`` at the run's physics step, computed on the host before
    the run (:func:`with_dryden`, which ``simulate`` and ``simulate_batch`` apply). The loop
    never discretises the filters itself (inside a batched call that would be a batched
    LAPACK factorisation, which can hang XLA:CPU): a turbulent wind without it is refused."""
    control_every: Array | None = None
    """Controller period of this run [physics steps] (int >= 1): the controller updates
    at steps ``0, k, 2k, ...`` and its wrench is held in between (zero-order hold), with
    ``dt = k * SimConfig.dt`` for its integrators. Needs a loop whose controller runs at
    every physics step (``SimConfig.control_dt`` unset or equal to ``dt``); ``None``: the
    config's rate."""

    model: VehicleParams | None = None
    """``VehicleParams`` the flight software is built for (the controller's model, its mixer
    and throttle map) when it differs from the flown vehicle: a robustness draw of mass,
    inertia or motor lag flies the drawn vehicle under a controller that knows only the
    nominal one. ``None``: the software knows the flown vehicle exactly."""

    @property
    def turbulent(self) -> bool:
        """Whether the run has Dryden turbulence."""
        return self.wind is not None and bool(self.wind.turbulence)

    @property
    def dynamic_delay(self) -> bool:
        """Whether the delay is read at a run-time index (a drawn delay or a spike)."""
        return self.delay_steps is not None or self.faults is not None or self.sensors is not None

    def disturbances(self) -> tuple[WindField, ...]:
        """Return what the perturbation adds to the disturbance channel: its wind, if any.

        The Dryden filters go with a turbulent wind (:func:`with_dryden`).
        """
        if self.wind is None:
            return ()
        return (WindField(wind=self.wind, dryden=self.dryden if self.turbulent else None),)


def with_dryden(perturbation: Perturbation | None, dt: float) -> Perturbation | None:
    """Return ``perturbation`` with its Dryden filters discretised at ``dt`` [s], if needed.

    A turbulent wind without ``dryden`` gets it from
    :func:`quadctl.dynamics.wind.dryden_per_flight` (on the host, one flight at a time,
    also for a batch); anything else is returned as it is.
    """
    if perturbation is None or not perturbation.turbulent or perturbation.dryden is not None:
        return perturbation
    from quadctl.dynamics.wind import dryden_per_flight

    return dataclasses.replace(perturbation, dryden=dryden_per_flight(perturbation.wind, dt))
