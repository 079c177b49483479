"""Hostile input, one test (or a few) per defect.

Paths stay inside --out, loaders raise only quadctl errors, the output folder is checked first,
metrics that cannot be computed are "not defined", work is bounded, campaign settings are checked
with the file, the result store detects corruption and stale inputs, a run's numbers do not depend
on its batch, plugins keep the contract, and the smaller ones (seed, quoting, NaN in JSON, zero
gains, wrong types, unused options, permissions).
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import math
import os
import shutil
import stat
import warnings
from pathlib import Path

import fuzz_inputs as fz
import numpy as np
import pytest

from quadctl.campaigns import CampaignError, build_report, load_campaign, run_campaign
from quadctl.campaigns.spec import campaign_from_dict
from quadctl.campaigns.store import LAST_CALL, check_run, load_run_metrics
from quadctl.cli import main
from quadctl.controllers.base import ControllerError
from quadctl.controllers.gains import GainsError, load_gains
from quadctl.core.errors import QuadctlError
from quadctl.runtime.outdir import LOCK_NAME, OutputError, atomic_write, inside
from quadctl.sim.config import SimConfig, SimError, check_work
from quadctl.sim.metrics import sine_metrics, step_metrics
from quadctl.tuning.errors import WeightsError
from quadctl.tuning.weights import load_weights_file, thesis_weights
from quadctl.vehicle import VehicleError, load_vehicle

BASE = {
    "name": "hostile",
    "vehicle": "flyart",
    "settings": {"rate_hz": 1000.0, "sensor_delay_s": 0.01, "log_rate_hz": 100.0},
    "controllers": [{"name": "backstepping"}],
    "scenarios": [
        {"id": "ps", "scenario": "pitch-step", "amplitude_deg": [0.0, 20.0], "duration_s": 1.0},
        {"id": "ys", "scenario": "yaw-step", "amplitude_deg": 30.0, "duration_s": 1.0},
    ],
}


def _doc(**changes: object) -> dict:
    d = json.loads(json.dumps(BASE))
    d.update(changes)
    return d


def _cli(argv: list[str]) -> tuple[int, list[str]]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue().strip().splitlines()


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """Fly BASE once: three runs of one duration, one batched chunk."""
    out = tmp_path_factory.mktemp("flown")
    spec = campaign_from_dict(BASE, "hostile")
    counts = run_campaign(spec, out, progress=False)
    return spec, out, counts


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as d:
        return {
            k: d[k] for k in ("pos_E", "quat_wxyz", "omega_B", "rotor_speed", "wrench", "throttle")
        }


# ------------------------------------------------------------------ 1. paths stay inside --out


@pytest.mark.parametrize(
    "doc",
    [
        _doc(name="../../X"),
        _doc(controllers=[{"name": "backstepping", "label": "../../../X"}]),
        _doc(scenarios=[{"id": "/abs/dir/README", "scenario": "pitch-step", "duration_s": 1.0}]),
        _doc(controllers=[{"name": "backstepping", "label": "a\x00b"}]),
        _doc(controllers=[{"name": "backstepping", "label": "L" * 300}]),
        _doc(controllers=[{"name": "backstepping", "label": "a/b"}]),
        _doc(name=".."),
    ],
)
def test_names_that_become_paths_are_safe(doc: dict) -> None:
    with pytest.raises(CampaignError, match="must be a safe name"):
        campaign_from_dict(doc, "c.toml")


def test_campaign_cannot_write_outside_out(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    readme = tmp_path / "README.md"
    readme.write_text("keep me")
    for text in (
        'name = "../../X"\n[[controllers]]\nname = "backstepping"\n[[scenarios]]\nscenario = '
        '"pitch-step"\n',
        f'name = "y"\n[[controllers]]\nname = "backstepping"\n[[scenarios]]\nid = '
        f'"{tmp_path}/README"\n'
        'scenario = "pitch-step"\n',
    ):
        (work / "c.toml").write_text(text)
        before = {str(p) for p in tmp_path.rglob("*")}
        rc, err = _cli(["campaign", "c.toml", "--no-progress"])
        assert rc == 2 and len(err) == 1 and "safe name" in err[0]
        assert {str(p) for p in tmp_path.rglob("*")} == before
    assert readme.read_text() == "keep me"


def test_inside_refuses_leaving_paths(tmp_path: Path) -> None:
    assert inside(tmp_path, "runs", "x") == tmp_path / "runs" / "x"
    for bad in ("../x", "/etc/passwd", "a/../../x", "."):
        with pytest.raises(OutputError, match="leaves the output folder"):
            inside(tmp_path, bad)


# ------------------------------------------------------------------ 2. loaders: only quadctl errors


def _vehicle_text(**changes: object) -> str:
    d = {**fz.VEHICLE, **changes}
    return fz.to_toml(d)


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"prop_radius": 1e-90}, "prop_radius"),
        ({"prop_radius": 1e160}, "prop_radius"),
        ({"mass": 1e-300}, "mass"),
        ({"motor_gain": 1e-310}, "motor_gain"),
        ({"name": {"a": 1}}, "name"),
    ],
)
def test_vehicle_bounds_name_the_key(changes: dict, key: str, tmp_path: Path) -> None:
    p = tmp_path / "v.toml"
    p.write_text(_vehicle_text(**changes))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow RuntimeWarning before the one-line error
        with pytest.raises(VehicleError, match=f"key '{key}'"):
            load_vehicle(p)


def _loaders(tmp_path: Path) -> dict:
    base = thesis_weights("backstepping", "attitude")
    return {
        "vehicle": (VehicleError, lambda p: load_vehicle(p), fz.to_toml(fz.VEHICLE)),
        "gains": (GainsError, lambda p: load_gains("backstepping", p), fz.to_toml(fz.GAINS)),
        "campaign": (CampaignError, lambda p: load_campaign(p), fz.to_toml(BASE)),
        "weights": (
            WeightsError,
            lambda p: load_weights_file(p, base, ("roll", "pitch", "yaw")),
            fz.to_toml(fz.WEIGHTS),
        ),
    }


@pytest.mark.parametrize("kind", ["vehicle", "gains", "campaign", "weights"])
def test_each_file_kind_refuses_unreadable_files_with_its_own_error(
    kind: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    error, load, text = _loaders(tmp_path)[kind]
    good = tmp_path / "good.toml"
    good.write_bytes(b"\xef\xbb\xbf" + text.encode())  # a byte-order mark is fine
    load(good)
    cases = {
        "latin1.toml": (text + "\n# caf\xe9\n").encode("latin-1"),
        "truncated.toml": text.encode()[: len(text) // 2],
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(error, match="not UTF-8|not valid TOML|key '"):
            load(tmp_path / name)
    (tmp_path / "adir").mkdir()
    for bad, match in (
        (tmp_path / "adir", "is a folder"),
        (tmp_path / ("L" * 300 + ".toml"), "too long"),
        (tmp_path / "plain" / "x.toml", "not found|Not a directory"),
    ):
        (tmp_path / "plain").write_text("")
        with pytest.raises(error, match=match):
            load(bad)

    def denied(self: Path) -> bytes:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(
        Path, "read_bytes", denied
    )  # the tests run as root: chmod would not stop them
    with pytest.raises(error, match="cannot read it \\(Permission denied\\)"):
        load(good)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"settings": []}, "key 'settings'"),
        ({"settings": 5}, "key 'settings'"),
        ({"controllers": 5}, "key 'controllers'"),
        ({"scenarios": 5}, "key 'scenarios'"),
        (
            {"controllers": [{"name": "backstepping", "gains": [[1]]}]},
            "key 'controllers\\[0\\].gains'",
        ),
        ({"metrics": [[1]]}, "key 'metrics\\[0\\]'"),
        ({"controllers": []}, "key 'controllers'"),
        (
            {"scenarios": [{"scenario": "pitch-step", "controllers": []}]},
            "key 'scenarios\\[0\\].controllers'",
        ),
        ({"name": {"a": 1}}, "key 'name': Input should be a valid string"),
    ],
)
def test_campaign_wrong_types_and_zero_runs(changes: dict, match: str) -> None:
    with pytest.raises(CampaignError, match=match):
        campaign_from_dict(_doc(**changes), "c.toml")


# ------------------------------------------------------------------ 3. bad --out before any work


def _no_flight(*args: object, **kwargs: object) -> None:
    raise AssertionError("flew before checking --out")


def test_bad_out_fails_before_any_work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import quadctl.campaigns.run as run_mod
    import quadctl.sim.api as api

    monkeypatch.setattr(api, "simulate", _no_flight)
    monkeypatch.setattr(run_mod, "fly_batch", _no_flight)
    (tmp_path / "file").write_text("x")
    camp = tmp_path / "c.toml"
    camp.write_text(fz.to_toml(BASE))
    for out, match in (
        (tmp_path / "file", "exists and is not a folder"),
        (tmp_path / "file" / "sub", "a part of the path is a file"),
        (tmp_path / ("O" * 300), "too long"),
    ):
        for argv in (
            ["simulate", "--scenario", "pitch-step", "--duration", "1", "--out", str(out)],
            ["campaign", str(camp), "--out", str(out), "--no-progress"],
        ):
            rc, err = _cli(argv)
            assert rc == 2 and len(err) == 1 and match in err[0], (argv, err)


# ----------------------------------------------------------- 4. metrics not defined, never a crash


def test_undefined_metrics_are_nan_not_errors() -> None:
    t = np.linspace(0.0, 1.0, 101)
    assert all(
        math.isnan(v) for v in step_metrics(t, 0 * t, 0.5, 0.0, 0.0).values()
    )  # zero amplitude
    assert all(
        math.isnan(v) for v in step_metrics(t, t, 2.0, 0.0, 1.0).values()
    )  # ends before the step
    assert all(math.isnan(v) for v in sine_metrics(t * 10, 0 * t, 0 * t, 2.0).values())  # zero sine


def test_zero_amplitude_run_in_a_campaign_is_not_defined_in_strict_json(flown: tuple) -> None:
    spec, out, counts = flown
    assert counts == {"ok": 3}
    text = (out / "runs" / "ps@0deg__backstepping" / "metrics.json").read_text()
    m = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in metrics.json"))
    assert m["axes"]["pitch"]["rise_time_s"] is None
    assert "zero amplitude" in m["not_defined"]["axes.pitch.rise_time_s"]
    index = build_report(spec, out)
    assert "ps@0deg__backstepping" in index.read_text()


# ------------------------------------------------------------------ 5. bounded work


def test_a_flight_never_runs_past_its_duration() -> None:
    with pytest.raises(SimError, match="longer than the duration"):
        SimConfig(duration=1.0, log_dt=5.0)
    with pytest.raises(SimError, match="not a whole number of log periods"):
        SimConfig(duration=0.5, log_dt=0.2)
    cfg = SimConfig(duration=0.5, log_dt=0.01)
    assert cfg.n_log * cfg.log_every * cfg.dt == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize(
    "option, value, match",
    [
        ("--log-rate", "1e-9", "longer than the duration"),
        ("--control-rate", "1e-9", "longer than the duration"),
        ("--duration", "1e9", "argument --duration: must be a number in (0, 3600] s"),
        ("--delay", "1e9", "argument --delay: must be a number in [0, 1] s"),
        ("--rate", "1e308", "argument --rate"),
        ("--omega", "1e150", "argument --omega: must be a number in [0.001, 100] rad/s"),
        ("--max-work", "10", "estimated work"),
    ],
)
def test_rates_durations_delays_and_work_are_bounded_before_any_work(
    option: str, value: str, match: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import quadctl.sim.api as api

    monkeypatch.setattr(api, "simulate", _no_flight)
    scenario = "figure8" if option == "--omega" else "pitch-step"
    rc, err = _cli(
        [
            "simulate",
            "--scenario",
            scenario,
            "--duration",
            "1",
            option,
            value,
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 2 and len(err) == 1 and match in err[0], err


def test_work_limit_is_raisable() -> None:
    cfg = SimConfig(duration=100.0, dt=1e-5, log_dt=0.01)
    with pytest.raises(SimError, match="estimated work 1.6e\\+08 .* \\(10000000 steps x 16\\)"):
        check_work(cfg, 16)
    check_work(
        SimConfig(duration=100.0, dt=1e-5, log_dt=0.01, max_work=1e9), 16
    )  # raised: accepted
    with pytest.raises(CampaignError, match="rate_hz"):
        campaign_from_dict(_doc(settings={"rate_hz": 1e7}), "c.toml")


# -------------------------------------------------------------- 6. campaign settings with the file


@pytest.mark.parametrize(
    "settings, match",
    [
        ({"sensor_delay_s": 0.0105}, "sensor_delay must be a positive integer multiple"),
        ({"rate_hz": 3.0}, "greater than or equal to 10"),
        (
            {"log_rate_hz": 7.0},
            "log_dt \\(in controller periods\\) must be a positive integer multiple",
        ),
    ],
)
def test_campaign_settings_checked_with_the_file(settings: dict, match: str) -> None:
    with pytest.raises(CampaignError, match=match):
        campaign_from_dict(_doc(settings=settings), "c.toml")


def test_cli_log_rate_uses_the_same_rule(tmp_path: Path) -> None:
    rc, err = _cli(
        [
            "simulate",
            "--scenario",
            "pitch-step",
            "--duration",
            "1",
            "--log-rate",
            "7",
            "--out",
            str(tmp_path),
        ]
    )
    assert (
        rc == 2 and "log_dt (in controller periods) must be a positive integer multiple" in err[0]
    )


PLUGIN_RAISES = """
import dataclasses
from quadctl.controllers import Controller
from quadctl.core.pytree import pytree_dataclass

@pytree_dataclass
class G:
    k: float = dataclasses.field(default=1.0)

def update(t, meas, ref, state, gains, vehicle, *, dt, attitude_only):
    {body}

CONTROLLER = Controller(name="{name}", description="d", gains_type=G, gains_source="none",
                        init=lambda g, v: (), update=update)
"""


def _plugin(tmp_path: Path, name: str, body: str) -> Path:
    p = tmp_path / f"{name.replace('-', '_')}.py"
    p.write_text(PLUGIN_RAISES.replace("{name}", name).replace("{body}", body))
    return p


def test_campaign_with_errored_runs_exits_non_zero_and_says_how_many(tmp_path: Path) -> None:
    plugin = _plugin(tmp_path, "raises-in-update", "raise RuntimeError('boom')")
    camp = tmp_path / "c.toml"
    camp.write_text(
        fz.to_toml(
            _doc(
                controllers=[{"name": "raises-in-update"}],
                scenarios=[{"scenario": "pitch-step", "duration_s": 1.0}],
            )
        )
    )
    rc, err = _cli(
        [
            "campaign",
            str(camp),
            "--plugin",
            str(plugin),
            "--out",
            str(tmp_path / "o"),
            "--no-progress",
        ]
    )
    assert rc == 3 and err == [
        "quadctl campaign: 1 of 1 runs errored (their messages are in the report)"
    ]
    m = json.loads(
        (tmp_path / "o" / "runs" / "pitch-step__raises-in-update" / "metrics.json").read_text()
    )
    assert "update() raised RuntimeError: boom" in m["error"]


# -------------------------------------------------------------- 7. the result store checks itself


def test_corrupted_results_are_redone_and_equal_the_uninterrupted_run(
    flown: tuple, tmp_path: Path
) -> None:
    spec, full, _ = flown
    out = tmp_path / "out"
    shutil.copytree(full, out)
    runs = {r.run_id: out / "runs" / r.run_id / "result.npz" for r in spec.runs}
    truncated, emptied, deleted = sorted(runs)
    runs[truncated].write_bytes(runs[truncated].read_bytes()[:500])
    runs[emptied].write_bytes(b"")
    runs[deleted].unlink()
    why = {r.run_id: check_run(out, spec, r) for r in spec.runs}
    assert why == {
        truncated: "result.npz does not match its checksum",
        emptied: "result.npz does not match its checksum",
        deleted: "result.npz missing",
    }
    missing: dict[str, str] = {}
    assert load_run_metrics(out, spec, missing) == [] and set(missing) == set(runs)
    page = build_report(spec, out).read_text()  # verified before the report: no crash, says why
    assert "not shown" in page and "result.npz missing" in page
    assert sum(run_campaign(spec, out, progress=False).values()) == 3  # redo what fails
    for r in spec.runs:  # the re-flown runs equal the uninterrupted ones, bit for bit
        a, b = _arrays(full / "runs" / r.run_id / "result.npz"), _arrays(runs[r.run_id])
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    call = json.loads((out / LAST_CALL).read_text())
    assert call["reused"] == [] and set(call["flown"]) == set(runs)


def test_a_second_writer_is_refused(flown: tuple, tmp_path: Path) -> None:
    spec, full, _ = flown
    out = tmp_path / "out"
    shutil.copytree(full, out)
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another writer holds the folder
        with pytest.raises(OutputError, match="another quadctl command is writing into"):
            run_campaign(spec, out, progress=False)
        with pytest.raises(OutputError, match="another quadctl command is writing into"):
            build_report(spec, out)
    finally:
        os.close(fd)
    assert run_campaign(spec, out, progress=False) == {}  # lock released: all reused


def test_report_shows_only_runs_of_its_own_settings(flown: tuple, tmp_path: Path) -> None:
    spec, full, _ = flown
    out = tmp_path / "out"
    shutil.copytree(full, out)
    other = campaign_from_dict(
        _doc(name="other", controllers=[{"name": "backstepping", "gains": {"a3": 3.0}}]), "b"
    )
    missing: dict[str, str] = {}
    assert load_run_metrics(out, other, missing) == []
    assert set(missing.values()) == {"inputs changed"}
    assert len(load_run_metrics(out, spec)) == 3


# ------------------------------------------------------------------ 8. batch independence


def test_a_run_flown_alone_equals_the_same_run_in_a_batch(flown: tuple, tmp_path: Path) -> None:
    _, full, _ = flown
    alone = campaign_from_dict(_doc(scenarios=[BASE["scenarios"][1]]), "alone")
    assert len(alone.runs) == 1
    run_campaign(alone, tmp_path, progress=False)
    a = _arrays(tmp_path / "runs" / "ys__backstepping" / "result.npz")
    b = _arrays(full / "runs" / "ys__backstepping" / "result.npz")
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


# ------------------------------------------------------------------ 9. plugin contract


@pytest.mark.parametrize(
    "name, body, match",
    [
        (
            "wrench-of-three",
            "import jax.numpy as jnp\n    from quadctl.core.signals import ControlOutput\n"
            "    return ControlOutput(state=(), wrench=jnp.zeros(3), status=jnp.int32(0), "
            "euler_des=jnp.zeros(3))",
            "returned wrench of shape \\(3,\\)",
        ),
        (
            "raises-at-trace",
            "raise ValueError('bad law')",
            "update\\(\\) raised ValueError: bad law",
        ),
        ("exits-in-update", "import sys\n    sys.exit(0)", "update\\(\\) called sys.exit"),
        ("returns-tuple", "return (1, 2)", "must return a ControlOutput"),
    ],
)
def test_plugin_contract_is_checked_with_one_message(
    name: str, body: str, match: str, tmp_path: Path
) -> None:
    from quadctl.controllers.plugins import load_plugin
    from quadctl.references import Hover
    from quadctl.sim.api import simulate

    load_plugin(_plugin(tmp_path, name, body))
    with pytest.raises(ControllerError, match=match):
        simulate(name, Hover(), config=SimConfig(duration=0.05, log_dt=0.01))
    rc, err = _cli(
        [
            "simulate",
            "--plugin",
            str(tmp_path / f"{name.replace('-', '_')}.py"),
            "--controller",
            name,
            "--scenario",
            "hover",
            "--duration",
            "0.05",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0]


def test_nan_wrench_is_flagged_and_kept_out_of_every_log(tmp_path: Path) -> None:
    from quadctl.controllers.plugins import load_plugin
    from quadctl.references import Hover
    from quadctl.sim.api import simulate

    body = (
        "import jax.numpy as jnp\n    from quadctl.core.signals import ControlOutput\n"
        "    return ControlOutput(state=(), wrench=jnp.full(4, jnp.nan), status=jnp.int32(0), "
        "euler_des=jnp.zeros(3))"
    )
    load_plugin(_plugin(tmp_path, "nan-wrench", body))
    res = simulate(
        "nan-wrench", Hover(), config=SimConfig(duration=0.05, log_dt=0.01), criteria=False
    )
    assert res.status_name == "diverged" and float(res.t_event) == 0.0
    for name in ("wrench", "throttle", "euler_des", "pos_E", "rotor_speed", "saturation"):
        assert np.all(np.isfinite(getattr(res, name))), name


def test_plugin_exit_at_import_is_reported(tmp_path: Path) -> None:
    p = tmp_path / "exits.py"
    p.write_text("import sys\nsys.exit(0)\n")
    rc, err = _cli(["controllers", "--plugin", str(p)])
    assert rc == 2 and len(err) == 1 and "called sys.exit(0) while importing" in err[0]


# ------------------------------------------------------------------ 10. the smaller ones


def test_smaller_defects(tmp_path: Path) -> None:
    rc, err = _cli(["tune", "--controller", "backstepping", "--seed", "-1", "--out", str(tmp_path)])
    assert rc == 2 and err == [
        "quadctl: error: argument --seed: must be an integer in [0, 4294967295], got '-1' "
        "(see quadctl tune --help)"
    ]
    rc, err = _cli(["simulate", "--controller", "x" * 1_000_000, "--out", str(tmp_path)])
    assert rc == 2 and len(err) == 1 and len(err[0]) < 600  # a quoted value is capped
    rc, err = _cli(
        ["simulate", "--scenario", "figure8", "--amplitude", "10", "--out", str(tmp_path)]
    )
    assert rc == 2 and "scenario 'figure8' does not use 'amplitude_deg'" in err[0]
    rc, err = _cli(["simulate", "--scenario", "pitch-step", "--omega", "1", "--out", str(tmp_path)])
    assert rc == 2 and "scenario 'pitch-step' does not use 'omega'" in err[0]


def test_simulate_batch_refuses_zero_gains() -> None:
    import jax

    from quadctl.controllers.gains import GeometricGains
    from quadctl.references import Hover
    from quadctl.sim.api import simulate_batch

    zero = jax.tree_util.tree_map(lambda a: np.zeros(2), GeometricGains())
    with pytest.raises(GainsError, match="gain 'kx' must be positive, got 0.0"):
        simulate_batch(
            "geometric", Hover(), batched=["gains"], gains=zero, config=SimConfig(duration=0.05)
        )


# ----------------------------------------------------------- stale results, permissions


@pytest.mark.slow
def test_changed_inputs_rerun_and_the_report_says_what_was_reused(tmp_path: Path) -> None:
    vehicle = tmp_path / "v.toml"
    vehicle.write_text(fz.to_toml(fz.VEHICLE))
    spec = campaign_from_dict(_doc(vehicle=str(vehicle)), "c")
    out = tmp_path / "out"
    assert sum(run_campaign(spec, out, progress=False).values()) == 3
    assert run_campaign(spec, out, progress=False) == {}
    assert "reused from an earlier call</td><td>3:" in build_report(spec, out).read_text()
    vehicle.write_text(fz.to_toml({**fz.VEHICLE, "motor_time_constant": 0.2}))
    spec = campaign_from_dict(_doc(vehicle=str(vehicle)), "c")
    assert (
        sum(run_campaign(spec, out, progress=False).values()) == 3
    )  # a changed file reruns its runs
    call = json.loads((out / LAST_CALL).read_text())
    assert call["reused"] == [] and set(call["flown"].values()) == {"inputs changed"}
    html = build_report(spec, out).read_text()
    assert "reused from an earlier call</td><td>0:" in html
    assert "flown by the last call (why)</td><td>all 3 (inputs changed)" in html  # one line


def test_plugin_code_is_part_of_the_run_key(tmp_path: Path) -> None:
    from quadctl.campaigns.store import run_key
    from quadctl.controllers.plugins import load_plugin

    body = (
        "import jax.numpy as jnp\n    from quadctl.core.signals import ControlOutput\n"
        "    return ControlOutput(state=(), wrench=jnp.zeros(4), status=jnp.int32(0), "
        "euler_des=jnp.zeros(3))"
    )
    p = _plugin(tmp_path, "keyed-law", body)
    load_plugin(p)
    spec = campaign_from_dict(_doc(controllers=[{"name": "keyed-law"}]), "c")
    k1 = run_key(spec, spec.runs[0])
    p.write_text(p.read_text() + "\n# changed\n")
    load_plugin(p)
    assert run_key(spec, spec.runs[0]) != k1


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_results_are_written_with_the_users_umask(umask: int, tmp_path: Path) -> None:
    old = os.umask(umask)
    try:
        atomic_write(tmp_path / "x.csv", lambda fh: fh.write(b"1"))
        plain = tmp_path / "plain"
        plain.write_text("1")
    finally:
        os.umask(old)
    assert (
        stat.S_IMODE((tmp_path / "x.csv").stat().st_mode)
        == stat.S_IMODE(plain.stat().st_mode)
        == 0o666 & ~umask
    )


def test_quadctl_error_is_the_base_of_every_file_error() -> None:
    for e in (VehicleError, GainsError, CampaignError, WeightsError, OutputError, SimError):
        assert issubclass(e, QuadctlError)


def test_every_file_simulate_writes_follows_the_umask(tmp_path: Path) -> None:
    """log.csv, log.npz, metrics and PNGs alike: readable by others under umask 022."""
    from quadctl.cli import main

    old = os.umask(0o022)
    try:
        out = tmp_path / "run"
        argv = ["simulate", "--controller", "backstepping", "--scenario", "pitch-step"]
        assert main(argv + ["--duration", "1", "--out", str(out)]) == 0
    finally:
        os.umask(old)
    files = [p for p in out.rglob("*") if p.is_file()]
    assert {p.suffix for p in files} >= {".csv", ".npz", ".png"}
    modes = {p.name: oct(stat.S_IMODE(p.stat().st_mode)) for p in files}
    assert set(modes.values()) == {"0o644"}, modes
