"""Hostile inputs for the loaders and the command line (hypothesis strategies).

Shared by the fuzz tests (``tests/test_fuzz.py``, a fixed seed and a bounded number of
examples) and the larger run by hand (``benchmarks/fuzz_inputs.py``). Every generated
document starts from a valid one and is mutated: values replaced by hostile ones (wrong
types, NaN, +-inf, 1e-310, 1e308, huge integers, NUL bytes, path-like names, long strings),
keys deleted or added, and the bytes damaged (UTF-8 byte-order mark, Latin-1 bytes,
truncation, an empty file). Every generated command line is malformed by construction.
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

# ----------------------------------------------------------------------------- TOML text


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON escapes are valid TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return (
            "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
        )
    raise TypeError(type(v))


def to_toml(doc: dict[str, Any]) -> str:
    """Serialise a document as TOML (top-level keys, inline tables and arrays)."""
    return "".join(f"{json.dumps(str(k))} = {_toml_value(v)}\n" for k, v in doc.items())


# ----------------------------------------------------------------------------- values

SPECIAL_FLOATS = [
    0.0,
    -0.0,
    -1.0,
    1e-300,
    1e-90,
    1e-310,
    5e-324,
    1e160,
    1e300,
    1.7e308,
    1e9,
    1e7,
    3.0,
    0.0105,
    float("nan"),
    float("inf"),
    float("-inf"),
    1e-9,
    7.0,
]
SPECIAL_STRINGS = [
    "",
    "../../X",
    "/abs/dir/README",
    "a" * 300,
    "x\x00y",
    "nan",
    "a/b",
    ".",
    "..",
    "é",
]

scalars = st.one_of(
    st.sampled_from(SPECIAL_FLOATS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.sampled_from([0, -1, 1, 2**63, 3]),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(SPECIAL_STRINGS),
)
hostile = st.one_of(
    scalars,
    scalars,
    st.lists(scalars, max_size=4),
    st.just([[1]]),
    st.just([]),
    st.dictionaries(st.text(max_size=6), scalars, max_size=3),
)


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append(prefix + (k,))
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append(prefix + (i,))
            out += _paths(v, prefix + (i,))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for k in path[:-1]:
        doc = doc[k]
    return doc


@st.composite
def mutated_document(draw: Any, base: dict[str, Any]) -> dict[str, Any]:
    """Return ``base`` with one to three values replaced, keys deleted or unknown keys added."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        try:
            parent = _parent(doc, path)
        except (KeyError, IndexError, TypeError):
            continue
        if op == "replace":
            parent[path[-1]] = copy.deepcopy(draw(hostile))
        elif op == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(["bogus", "colour", "x" * 300]))] = copy.deepcopy(
                draw(hostile)
            )
    return doc


@st.composite
def document_bytes(draw: Any, base: dict[str, Any]) -> bytes:
    """Return a mutated document as file contents, sometimes damaged at the byte level."""
    doc = draw(mutated_document(base)) if draw(st.integers(0, 9)) else copy.deepcopy(base)
    data = to_toml(doc).encode()
    damage = draw(st.sampled_from(["none"] * 7 + ["bom", "latin1", "truncate", "garbage", "empty"]))
    if damage == "bom":
        data = b"\xef\xbb\xbf" + data
    elif damage == "latin1":
        i = draw(st.integers(0, len(data)))
        data = data[:i] + b"\xe9\xff" + data[i:]
    elif damage == "truncate":
        data = data[: draw(st.integers(0, len(data)))]
    elif damage == "garbage":
        data = draw(st.binary(max_size=64))
    elif damage == "empty":
        data = b""
    return data


# ----------------------------------------------------------------------------- bases

VEHICLE = {
    "name": "fuzz",
    "mass": 1.0,
    "arm_length": 0.25,
    "inertia": [0.012, 0.012, 0.022],
    "prop_radius": 0.127,
    "solidity": 0.1,
    "thrust_coefficient": 0.011,
    "torque_coefficient_KQ": 1.6e-7,
    "lift_slope": 6.283185307179586,
    "air_density": 1.225,
    "max_rotor_speed": 800.0,
    "motor_gain": 5.2,
    "motor_time_constant": 0.092,
}
GAINS = {"controller": "backstepping", "source": "fuzz", "gains": {"a1": 6.0, "a2": 6.0, "a5": 5.0}}
CAMPAIGN = {
    "name": "fuzz",
    "description": "d",
    "vehicle": "flyart",
    "settings": {"rate_hz": 1000.0, "sensor_delay_s": 0.01, "log_rate_hz": 100.0},
    "controllers": [
        {"name": "backstepping", "label": "bs"},
        {"name": "geometric", "gains": {"kx": 2.0}, "mixer_priority": "thrust"},
    ],
    "scenarios": [
        {"id": "ps", "scenario": "pitch-step", "amplitude_deg": 20.0, "duration_s": 1.0},
        {
            "id": "f8",
            "scenario": "figure8",
            "omega_rad_s": [0.5, 1.0],
            "duration_s": 2.0,
            "controllers": ["bs"],
        },
    ],
    "metrics": ["rise_time_s", "status"],
}
MONTECARLO = {
    "name": "fuzz-mc",
    "settings": {"rate_hz": 1000.0, "sensor_delay_s": 0.01},
    "controllers": [{"name": "pid", "label": "p"}, {"name": "geometric", "gains": {"kx": 2.0}}],
    "scenarios": [{"id": "f8", "scenario": "figure8", "omega_rad_s": 0.5, "duration_s": 2.0}],
    "montecarlo": {
        "scenario": "f8",
        "controllers": ["p"],
        "flights": 8,
        "batch": 4,
        "seed": 7,
        "sensors": "optitrack-imu",
        "log_rate_hz": 50.0,
        "max_sensor_delay_s": 0.02,
        "wind_bins": [0.0, 5.0, 10.0],
        "wind": {"turbulence": True, "altitude": 2.0},
        "success": {"max_rms_error": 0.3, "max_error": 1.0, "max_saturation_time": 0.5},
        "stop": {"ci_width": 0.1, "min_flights": 4},
        "uncertainty": {
            "wind_speed": {"dist": "uniform", "low": 0.0, "high": 10.0},
            "mass": {"dist": "normal", "mean": 0.0, "std": 0.05, "relative": True},
            "sensor_delay": {
                "dist": "truncnormal",
                "mean": 0.01,
                "std": 0.005,
                "low": 0.005,
                "high": 0.02,
            },
            "controller_rate": {"dist": "uniform", "low": 250.0, "high": 1000.0},
        },
    },
    "faults": {"cases": ["none", "dead1", "delay-50ms"], "max_rms_error": 0.3, "max_error": 1.0},
}
"""A campaign with [montecarlo] and [faults] sections (the robustness stages' schema)."""
WEIGHTS = {
    "S": {"wB": 3.0, "M": 2.0},
    "KS": {"num": [1.0, 18.09], "den": [45.0, 2713.5]},
    "axis": {"yaw": {"T": {"wB": 5.0}}},
}


def vehicle_files() -> Any:
    """File contents for :func:`quadctl.vehicle.load_vehicle`."""
    return document_bytes(VEHICLE)


def gains_files() -> Any:
    """File contents for :func:`quadctl.controllers.gains.load_gains` (backstepping)."""
    return document_bytes(GAINS)


def campaign_files() -> Any:
    """File contents for :func:`quadctl.campaigns.load_campaign`."""
    return document_bytes(CAMPAIGN)


def montecarlo_files() -> Any:
    """Campaign files with robustness sections for :func:`quadctl.campaigns.load_campaign`."""
    return document_bytes(MONTECARLO)


def weights_files() -> Any:
    """File contents for :func:`quadctl.tuning.weights.load_weights_file` (attitude loop)."""
    return document_bytes(WEIGHTS)


def load_with(kind: str, path: Path) -> Any:
    """Call the loader of ``kind`` on ``path``."""
    if kind == "vehicle":
        from quadctl.vehicle import load_vehicle

        return load_vehicle(path)
    if kind == "gains":
        from quadctl.controllers.gains import load_gains

        return load_gains("backstepping", path)
    if kind in ("campaign", "montecarlo"):
        from quadctl.campaigns import load_campaign

        return load_campaign(path)
    from quadctl.tuning.weights import load_weights_file, thesis_weights

    return load_weights_file(
        path, thesis_weights("backstepping", "attitude"), ("roll", "pitch", "yaw")
    )


STRATEGIES = {
    "vehicle": vehicle_files,
    "gains": gains_files,
    "campaign": campaign_files,
    "montecarlo": montecarlo_files,
    "weights": weights_files,
}


def accepted_defect(kind: str, obj: Any) -> str | None:
    """Why an accepted document is still wrong (None if it is fine)."""
    import numpy as np

    if kind == "vehicle":
        derived = [
            obj.hover_rotor_speed,
            obj.max_throttle,
            obj.damping,
            obj.mixer,
            obj.mixer_inv,
            obj.thrust_coefficient,
            obj.weight,
        ]
        with np.errstate(all="ignore"):
            if not all(np.all(np.isfinite(np.asarray(d))) for d in derived):
                return "non-finite derived quantity"
    if kind in ("campaign", "montecarlo") and not obj.runs:
        return "zero runs"
    return None


def classify(kind: str, data: bytes, folder: Path) -> str:
    """Load ``data`` as a ``kind`` file in ``folder``: ``ok``, ``quadctl`` or the defect."""
    from quadctl.core.errors import QuadctlError

    p = folder / f"{kind}.toml"
    p.write_bytes(data)
    try:
        obj = load_with(kind, p)
    except QuadctlError as exc:
        msg = str(exc)
        if "\n" in msg:
            return "multi-line message"
        if len(msg) > 1000:
            return "message over 1000 characters"
        return "quadctl"
    except Exception as exc:  # what the fuzzer counts
        return f"exception {type(exc).__name__}"
    return accepted_defect(kind, obj) or "ok"


# ----------------------------------------------------------------------------- command lines


def hostile_files(root: Path) -> dict[str, str]:
    """Hostile paths under ``root`` (created on disk) for file options."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "latin1.toml").write_bytes(b'name = "caf\xe9"\n')
    (root / "garbage.toml").write_bytes(b"\x00\x01[[[ not toml")
    (root / "empty.toml").write_bytes(b"")
    (root / "adir").mkdir(exist_ok=True)
    (root / "plain_file").write_text("x")
    fifo = root / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    (root / "raises.py").write_text("raise RuntimeError('boom')\n")
    (root / "exits.py").write_text("import sys\nsys.exit(0)\n")
    (root / "nothing.py").write_text("x = 1\n")
    (root / "escape.toml").write_text(
        'name = "../../escaped"\n[[controllers]]\nname = "backstepping"\n'
        '[[scenarios]]\nscenario = "pitch-step"\nduration_s = 0.2\n'
    )
    (root / "zero_runs.toml").write_text(
        'name = "zero"\ncontrollers = []\nscenarios = [{scenario = "pitch-step"}]\n'
    )
    (root / "label_escape.toml").write_text(
        'name = "lab"\n[[controllers]]\nname = "backstepping"\nlabel = "../../../X"\n'
        '[[scenarios]]\nscenario = "pitch-step"\nduration_s = 0.2\n'
    )
    (root / "id_abs.toml").write_text(
        f'name = "abs"\n[[controllers]]\nname = "backstepping"\n'
        f'[[scenarios]]\nid = "{root}/README"\nscenario = "pitch-step"\nduration_s = 0.2\n'
    )
    (root / "bad_delay.toml").write_text(
        'name = "bd"\n[settings]\nsensor_delay_s = 0.0105\n[[controllers]]\nname = "backstepping"\n'
        '[[scenarios]]\nscenario = "pitch-step"\nduration_s = 0.2\n'
    )
    (root / "bad_log.toml").write_text(
        'name = "bl"\n[settings]\nlog_rate_hz = 7.0\n[[controllers]]\nname = "backstepping"\n'
        '[[scenarios]]\nscenario = "pitch-step"\nduration_s = 0.2\n'
    )
    return {
        "missing": str(root / "no" / "such.toml"),
        "dir": str(root / "adir"),
        "latin1": str(root / "latin1.toml"),
        "garbage": str(root / "garbage.toml"),
        "empty": str(root / "empty.toml"),
        "long": str(root / ("L" * 300 + ".toml")),
        "fifo": str(fifo),
        "under_file": str(root / "plain_file" / "x.toml"),
    }


def hostile_outs(root: Path) -> list[str]:
    """``--out`` values that cannot be an output folder."""
    return [
        str(root / "plain_file"),
        str(root / "plain_file" / "sub"),
        str(root / ("O" * 300)),
        "/proc/quadctl-fuzz-out",
    ]


_NUM_BAD = ["nan", "inf", "-inf", "-1", "abc", "", "1e999", "1e308"]
_POSITIVE_BAD = _NUM_BAD + ["0"]


def _sim_options(files: dict[str, str], outs: list[str], root: Path) -> dict[str, list[str]]:
    bad_files = list(files.values())
    return {
        "--controller": ["nope", "", "../x"],
        "--scenario": ["nope", "figure-9"],
        "--vehicle": bad_files + ["nope"],
        "--gains": bad_files + ["nope"],
        "--plugin": bad_files
        + [str(root / "raises.py"), str(root / "exits.py"), str(root / "nothing.py")],
        "--omega": _POSITIVE_BAD + ["1e150"],
        "--amplitude": ["nan", "inf", "-inf", "abc", "", "1e9", "95", "-181"],
        "--duration": _POSITIVE_BAD + ["1e9", "1e-9"],
        "--rate": _POSITIVE_BAD + ["1e7", "1e-9", "3"],
        "--control-rate": _POSITIVE_BAD + ["1e-9", "7"],
        "--log-rate": _POSITIVE_BAD + ["1e-9", "7"],
        "--delay": _NUM_BAD + ["1e9", "0.0105"],
        "--mixer-priority": ["both", ""],
        "--out": outs,
        "--bogus-option": ["1"],
    }


@st.composite
def bad_command_lines(draw: Any, root: Path) -> list[str]:
    """One malformed ``quadctl`` invocation (each must fail with one line, status 2 or 3).

    The well-formed part of each command line is cheap (a 0.2 s attitude step), so an
    invocation that is wrongly accepted costs seconds, not minutes.
    """
    files = hostile_files(root / "files")
    outs = hostile_outs(root / "files")
    good_out = str(root / "out")
    cmd = draw(
        st.sampled_from(
            ["simulate"] * 5 + ["campaign"] * 2 + ["tune", "analyze", "controllers", "top"]
        )
    )
    if cmd == "top":
        return draw(
            st.sampled_from([[], ["fly"], ["--bogus"], ["simulate", "--help=3"], ["--version=1"]])
        )
    if cmd == "simulate":
        opts = _sim_options(files, outs, root)
        opt = draw(st.sampled_from(sorted(opts)))
        val = draw(st.sampled_from(opts[opt]))
        argv = ["simulate", "--scenario", "pitch-step", "--duration", "0.2", "--out", good_out]
        if opt == "--scenario" and draw(st.booleans()):
            argv = ["simulate", "--duration", "0.2", "--out", good_out]
        return argv + [opt, val]
    if cmd == "campaign":
        which = draw(
            st.sampled_from(
                [
                    "missing",
                    "dir",
                    "latin1",
                    "garbage",
                    "empty",
                    "long",
                    "fifo",
                    "nope",
                    "escape",
                    "zero_runs",
                    "label_escape",
                    "id_abs",
                    "bad_delay",
                    "bad_log",
                    "jobs",
                    "out",
                ]
            )
        )
        if which in files:
            return ["campaign", files[which], "--out", good_out, "--no-progress"]
        if which == "nope":
            return ["campaign", "no-such-campaign", "--out", good_out]
        if which == "jobs":
            j = draw(st.sampled_from(["0", "-1", "abc", "1.5", ""]))
            return ["campaign", str(root / "files" / "escape.toml"), "--jobs", j, "--out", good_out]
        if which == "out":
            return ["campaign", "thesis", "--out", draw(st.sampled_from(outs)), "--no-progress"]
        argv = ["campaign", str(root / "files" / f"{which}.toml"), "--no-progress"]
        if which in ("label_escape", "id_abs", "bad_delay", "bad_log", "zero_runs"):
            argv += ["--out", good_out]
        return argv
    if cmd == "tune":
        opts = {
            "--controller": ["nope", "", "../x"],
            "--loop": ["altitude", ""],
            "--axis": ["x", "nope"],
            "--weights": list(files.values()),
            "--delay": _NUM_BAD + ["1e9"],
            "--inner": ["none"],
            "--gains": list(files.values()),
            "--seed": ["-1", "abc", "1.5", str(2**70)],
            "--out": outs,
        }
        opt = draw(st.sampled_from(sorted(opts)))
        argv = ["tune", "--controller", "backstepping", "--axis", "roll", "--out", good_out]
        return argv + [opt, draw(st.sampled_from(opts[opt]))]
    if cmd == "analyze":
        opts = {
            "--controller": ["nope", ""],
            "--gains": list(files.values()),
            "--delay": _NUM_BAD + ["1e9"],
            "--axis": ["nope", "w"],
            "--vehicle": list(files.values()) + ["nope"],
        }
        opt = draw(st.sampled_from(sorted(opts)))
        base = [
            "analyze",
            "--controller",
            "geometric" if opt == "--vehicle" else "backstepping",
            "--axis",
            "roll",
        ]
        return base + [opt, draw(st.sampled_from(opts[opt]))]
    bad = list(files.values()) + [
        str(root / "files" / n) for n in ("raises.py", "exits.py", "nothing.py")
    ]
    return ["controllers", "--plugin", draw(st.sampled_from(bad))]
