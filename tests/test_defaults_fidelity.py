"""Defaults and fidelity to the printed laws.

Geometric damping compensation (off, as in (3.79)), the reference feed-forward option, the
attitude-first mixer, float64 whatever the caller's JAX mode.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import numpy as np
import pytest

from quadctl.controllers import geometric
from quadctl.controllers.gains import GeometricGains


def test_geometric_damping_compensation_is_an_option_off_by_default(flyart):
    # (3.79) has no rotor-damping term; the option adds exactly -D_stab Omega
    assert float(GeometricGains().damping_compensation) == 0.0
    R = jnp.eye(3)
    omega = jnp.array([0.7, -0.4, 0.3])
    cmd = geometric.AttitudeCommand(
        R_c=jnp.eye(3),
        omega_c=jnp.zeros(3),
        omega_c_dot=jnp.zeros(3),
        thrust=jnp.asarray(9.81),
        A=jnp.zeros(3),
    )
    g0 = GeometricGains()
    g1 = dataclasses.replace(g0, damping_compensation=np.float64(1.0))
    m0 = np.asarray(geometric.attitude_moments(R, omega, cmd, g0, flyart))
    m1 = np.asarray(geometric.attitude_moments(R, omega, cmd, g1, flyart))
    # at R = R_c, Omega_c = 0: M = -K_Omega Omega + Omega x I Omega (3.79), no damping term
    inertia = np.asarray(flyart.inertia)
    expected = -np.array([0.1, 0.1, 0.1]) * np.asarray(omega) + np.cross(
        omega, inertia * np.asarray(omega)
    )
    np.testing.assert_allclose(m0, expected, atol=1e-15)
    np.testing.assert_allclose(m1 - m0, -np.asarray(flyart.damping) * np.asarray(omega), atol=1e-15)


def test_feedforward_modes_zero_the_right_derivatives():
    from quadctl.references import Figure8
    from quadctl.references.feedforward import feedforward

    ref = Figure8(amplitude=np.float64(1.0), omega=np.float64(1.0), altitude=np.float64(2.0)).at(
        jnp.asarray(0.3)
    )
    full = feedforward(ref, "rate+acc")
    rate = feedforward(ref, "rate")
    none = feedforward(ref, "none")
    assert full is ref
    for k in ("acc_E", "jerk_E", "snap_E", "yaw_acc", "euler_acc"):
        assert not np.any(np.asarray(getattr(rate, k))) and not np.any(np.asarray(getattr(none, k)))
    assert np.any(np.asarray(rate.vel_E)) and not np.any(np.asarray(none.vel_E))
    np.testing.assert_array_equal(
        np.asarray(none.pos_E), np.asarray(ref.pos_E)
    )  # the set-point itself stays


def test_no_feedforward_reproduces_the_thesis_lag_on_the_2_rad_s_sine(flyart):
    """Backstepping, 30 deg pitch sine at 2 rad/s (thesis Fig.

    4.6 reads about 0.2 s of lag): the law with the reference's rate and acceleration is within 0.08
    s of it, the same law with no feed-forward by 0.2-0.35 s (a least-squares sine fit after the
    first period).
    """
    from quadctl.references import AttitudeSine
    from quadctl.sim.api import simulate
    from quadctl.sim.config import SimConfig
    from quadctl.sim.metrics import sine_metrics

    ref = AttitudeSine(amplitude=np.array([0.0, math.radians(30.0), 0.0]), omega=np.float64(2.0))
    lags = {}
    for mode in ("rate+acc", "none"):
        cfg = SimConfig(duration=6.5, log_dt=0.01, attitude_only=True, feedforward=mode)
        r = simulate("backstepping", ref, gains="thesis", vehicle=flyart, config=cfg)
        assert r.status_name == "ok", r.meta["status_reason"]
        lags[mode] = sine_metrics(r.t, r.euler[:, 1], r.ref_euler[:, 1], 2.0)["phase_lag_s"]
    assert abs(lags["rate+acc"]) < 0.08, lags
    assert 0.2 <= lags["none"] <= 0.35, lags


def test_attitude_first_mixer_is_the_default_and_recovers_lee_2010_upset(flyart):
    """Lee et al.

    (2010)'s own example: 178 deg of roll, with their thrust projection (thrust_mode = 1) that asks
    for zero thrust while inverted. With the default mixer priority (roll/pitch, then thrust, then
    yaw) the vehicle keeps its moment authority and turns over (falling about 10 m meanwhile; it
    overturns once more at 3.5 s and rights itself again): status ok, within 5 deg of level after 8
    s, more than 5 m clear of the ground (thrust first left it no moment at all: it never turned and
    hit the ground at 2 s).
    """
    from quadctl.dynamics.state import hover_state
    from quadctl.references import Hover
    from quadctl.sim.api import simulate
    from quadctl.sim.assess import ControlCriteria, tilt_angle
    from quadctl.sim.config import SimConfig

    assert SimConfig().mixer_priority == "attitude"
    pos = np.array([0.0, 0.0, -20.0])
    x0 = hover_state(flyart, pos_E=pos, euler=np.array([math.radians(178.0), 0.0, 0.0]))
    g = GeometricGains(thrust_mode=np.float64(1.0))
    # as the upset scenario: the envelopes are the altitude it starts from
    upset = ControlCriteria(position_envelope_m=20.0, altitude_envelope_m=20.0)
    r = simulate(
        "geometric",
        Hover(pos_E=pos),
        vehicle=flyart,
        gains=g,
        x0=x0,
        criteria=upset,
        config=SimConfig(duration=8.0, log_dt=0.01),
    )
    tilt = np.degrees(tilt_angle(r.quat_wxyz))
    assert r.status_name == "ok", r.meta["status_reason"]
    assert (
        tilt[-1] < 5.0 and float(np.max(r.pos_E[:, 2])) < -5.0
    )  # level again, 5 m clear of the ground


SCRIPT = textwrap.dedent(
    """
    import numpy as np
    import jax
    from quadctl.dynamics.rigid_body import no_disturbance
    from quadctl.dynamics.state import hover_state
    from quadctl.sim.scenarios import build_scenario
    from quadctl.vehicle import load_vehicle

    assert not jax.config.jax_enable_x64  # this script never touches the JAX config
    v = load_vehicle("flyart")
    objs = [v, hover_state(v), no_disturbance(), build_scenario("upset", v).x0,
            build_scenario("disturbance", v).disturbance, build_scenario("pitch-step", v).reference]
    bad = [(type(o).__name__, str(l.dtype)) for o in objs for l in jax.tree_util.tree_leaves(o)
           if np.asarray(l).dtype.kind == "f" and np.asarray(l).dtype != np.float64]
    assert not bad, bad
    q = np.asarray(build_scenario("upset", v, amplitude_deg=150.0).x0.quat_wxyz)
    err = abs(q[0] - np.cos(np.radians(75.0)))  # float64: ~1e-16, float32: ~1e-8
    assert err < 1e-14, err
    print("float64 ok")
    """
)


def test_public_constructors_are_float64_without_touching_the_jax_config():
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "float64 ok" in out.stdout


@pytest.mark.parametrize("mode", ["rate+acc", "rate", "none"])
def test_feedforward_mode_validated(mode):
    from quadctl.sim.config import SimConfig, SimError

    assert SimConfig(feedforward=mode).feedforward == mode
    with pytest.raises(SimError, match="feedforward"):
        SimConfig(feedforward="acc")


@pytest.mark.slow
def test_each_command_says_its_sensor_delay(tmp_path, capsys):
    """Simulate (0.01 s) and tune/analyze (0.02 s) differ on purpose.

    Each prints the delay it uses, and --help says why.
    """
    from quadctl.cli import main

    rc = main(
        [
            "simulate",
            "--controller",
            "backstepping",
            "--scenario",
            "pitch-step",
            "--duration",
            "1",
            "--out",
            str(tmp_path / "ps"),
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert (
        "sensor delay 0.01 s" in out
        and "mixer priority attitude" in out
        and "feed-forward rate+acc" in out
    )
    main(["analyze", "--controller", "backstepping", "--axis", "roll", "--model", "thesis"])
    assert "sensor delay 0.02 s" in capsys.readouterr().out
    main(["analyze", "--controller", "backstepping", "--axis", "roll"])  # the simulated loop
    assert "sensor delay 0.01 s" in capsys.readouterr().out
    for cmd, other in (("simulate", "0.02"), ("tune", "0.01"), ("analyze", "0.01")):
        assert main([cmd, "--help"]) == 0  # the CLI's one exit path returns, it does not raise
        text = " ".join(capsys.readouterr().out.split())
        assert other in text and "thesis" in text, cmd


def test_simulate_and_campaigns_take_their_defaults_from_one_place():
    """Take the mixer priority and feed-forward defaults from one constant each.

    ``quadctl simulate``, ``SimConfig`` and a campaign entry default to the same mixer
    priority (roll/pitch first) and feed-forward.
    """
    from quadctl.actuators.mixer import DEFAULT_PRIORITY
    from quadctl.campaigns.spec import campaign_from_dict
    from quadctl.cli.main import build_parser
    from quadctl.references.feedforward import DEFAULT_MODE
    from quadctl.sim.config import SimConfig

    args = build_parser().parse_args(["simulate", "--controller", "pid"])
    spec = campaign_from_dict(
        {
            "name": "d",
            "vehicle": "flyart",
            "controllers": [{"name": "pid"}],
            "scenarios": [{"scenario": "pitch-step"}],
        },
        "test",
    )
    assert DEFAULT_PRIORITY == "attitude" and DEFAULT_MODE == "rate+acc"
    assert args.mixer_priority == SimConfig().mixer_priority == DEFAULT_PRIORITY
    assert args.feedforward == SimConfig().feedforward == DEFAULT_MODE
    (run,) = spec.runs
    assert spec.controllers[0].mixer_priority == DEFAULT_PRIORITY
    assert run.feedforward == DEFAULT_MODE
