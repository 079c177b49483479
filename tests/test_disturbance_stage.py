"""A new disturbance is one record plus its registered stage (quadctl.sim.disturbances).

The toy kind below, a constant force in body axes, is defined and registered here and
flown through the public ``simulate``/``simulate_batch``; nothing else in the package knows it.
"""

from __future__ import annotations

import numpy as np
import pytest
from jax import Array

from quadctl.core.pytree import pytree_dataclass, stack_trees
from quadctl.dynamics.rigid_body import Disturbance
from quadctl.dynamics.state import hover_state
from quadctl.references.trajectories import Hover
from quadctl.sim.api import simulate, simulate_batch
from quadctl.sim.config import SimConfig
from quadctl.sim.disturbances import (
    DisturbanceError,
    DisturbanceStage,
    Loads,
    register_disturbance,
)


@pytree_dataclass
class ConstantBodyForce:
    """A force fixed in body axes (a tow line, a bent frame)."""

    force_B: Array
    """Force in body axes FRD [N], (3,)."""


def _constant_body_force(rec, held, t, x, vehicle, to_body):
    del held, t, x, vehicle, to_body
    return Loads(force_B=rec.force_B)


register_disturbance(
    ConstantBodyForce, DisturbanceStage(name="constant body force", loads=_constant_body_force)
)

POS = np.array([0.0, 0.0, -2.0])


def test_toy_stage_gives_the_analytic_acceleration(flyart):
    # Level hover at rest, yaw 0 (body x = North), the reference at the start. Until the
    # 10 ms sensor delay has passed the controller sees only the initial state, so it
    # commands the hover trim; the one unbalanced force is F along x_B: a_N = F / m exactly,
    # v_N = a t, p_N = a t^2 / 2 (RK4 is exact on a constant acceleration). Tolerance 1e-12:
    # the round-off of the hover trim (1e-16 relative) over 10 steps.
    force = 0.3  # [N]
    cfg = SimConfig(duration=0.01, log_dt=1e-3)
    x0 = hover_state(flyart, pos_E=POS)
    r = simulate(
        "geometric",
        Hover(pos_E=POS),
        x0=x0,
        config=cfg,
        disturbance=ConstantBodyForce(force_B=np.array([force, 0.0, 0.0])),
    )
    a = force / float(flyart.mass)
    np.testing.assert_allclose(r.vel_E[:, 0], a * r.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.pos_E[:, 0] - POS[0], 0.5 * a * r.t**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.vel_E[:, 1:], 0.0, rtol=0, atol=1e-12)
    assert a * r.t[-1] > 1e-3  # the check can fail: the velocity it compares is not round-off


def test_toy_stage_flies_as_the_builtin_step_wrench(flyart):
    # The same physics through two stages: the toy force and the shipped step disturbance
    # (force_B from t = 0) fly the same closed loop (2 s, the law reacting) to 1e-12 m;
    # and, batched over the disturbance, each member as its own flight.
    cfg = SimConfig(duration=2.0)
    forces = [np.array([0.4, -0.2, 0.1]), np.array([-0.3, 0.5, 0.0])]
    z3 = np.zeros(3)
    toy = simulate("pid", Hover(), config=cfg, disturbance=ConstantBodyForce(force_B=forces[0]))
    step = Disturbance(force_E=z3, torque_B=z3, force_B=forces[0], t_start=np.float64(0.0))
    builtin = simulate("pid", Hover(), config=cfg, disturbance=step)
    np.testing.assert_allclose(toy.pos_E, builtin.pos_E, rtol=0, atol=1e-12)
    assert np.max(np.abs(toy.pos_E - Hover().pos_E)) > 1e-3  # the force does move it
    batch = simulate_batch(
        "pid",
        Hover(),
        batched=("disturbance",),
        config=cfg,
        disturbance=stack_trees([ConstantBodyForce(force_B=f) for f in forces]),
    )
    np.testing.assert_allclose(batch.pos_E[0], toy.pos_E, rtol=0, atol=1e-12)


def test_an_unregistered_disturbance_is_refused_in_one_line(flyart):
    @pytree_dataclass
    class Unknown:
        force_B: Array

    with pytest.raises(DisturbanceError, match="Unknown is not a registered disturbance"):
        simulate(
            "geometric",
            Hover(),
            config=SimConfig(duration=0.01),
            disturbance=Unknown(force_B=np.zeros(3)),
        )


def test_absent_stages_are_absent_from_the_trace(flyart):
    # Which stages a run has is decided when the loop is traced: an empty perturbation
    # traces the very program of the nominal loop (the same jaxpr, op for op), and a stage
    # that is present adds its operations (the faults: the actuator stage, the delay spike).
    import dataclasses

    import jax

    from quadctl.actuators.faults import no_faults
    from quadctl.controllers import get_controller
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.sensors.sensors import SensorNoise
    from quadctl.sim.loop import FlightInputs, build_rollout
    from quadctl.sim.perturbation import Perturbation

    ctrl = get_controller("geometric")
    rollout = build_rollout(ctrl, SimConfig(duration=0.01), False)
    with jax.enable_x64(True):
        x0 = hover_state(flyart, pos_E=POS)
        key = jax.random.PRNGKey(0)
        base = FlightInputs(
            x0, flyart, ctrl.default_gains(), Hover(), no_disturbance(), SensorNoise(), key
        )

        def program(perturbation):
            return str(
                jax.make_jaxpr(rollout)(dataclasses.replace(base, perturbation=perturbation))
            )

        nominal = program(None)
        assert program(Perturbation()) == nominal
        faulty = program(Perturbation(faults=no_faults()))
    assert faulty != nominal and len(faulty) > len(nominal)
