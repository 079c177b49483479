"""``replay`` and ``identify`` as the command line runs them (read, compute, write)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from quadctl.core.precision import float64
from quadctl.flightlogs.read import read_flight_log
from quadctl.runtime.outdir import atomic_write, inside, locked, prepare_out_dir
from quadctl.sysid.flight import SysidError, prepare_flight
from quadctl.sysid.pwm import pwm_map_of
from quadctl.sysid.replay import constant_velocity, score_model, table
from quadctl.vehicle.params import VehicleError, load_vehicle

SENSORS_TEMPLATE = "optitrack-imu"
"""The sensors preset whose other values an identified IMU file keeps."""
BASELINE_VEHICLE = "crazyflie"
"""The shipped preset every replay is compared with (with Foerster's PWM map)."""


def _write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda fh: fh.write(text.encode()))


@float64
def run_replay(
    log: str,
    vehicle: str,
    out: str | Path,
    horizon_s: float = 1.0,
    stride_s: float = 0.1,
    align: bool = True,
) -> dict[str, Any]:
    """Replay ``log`` with ``vehicle`` and the baselines; write metrics.json, table, plot.

    Raises
    ------
    QuadctlError
        A bad log (FlightLogError), vehicle (VehicleError), folder (OutputError), or a log
        that cannot be replayed (SysidError).
    """
    out_dir = prepare_out_dir(out)
    t0 = time.perf_counter()
    record = read_flight_log(log)
    params = load_vehicle(vehicle)
    pmap = pwm_map_of(vehicle)
    flight = prepare_flight(record, align=align)
    score, xs, starts = score_model(vehicle, flight, pmap, params, horizon_s, stride_s)
    scores = [score, constant_velocity(flight, horizon_s, stride_s)]
    if vehicle != BASELINE_VEHICLE:
        base, _, _ = score_model(
            f"{BASELINE_VEHICLE} (as shipped)",
            flight,
            pwm_map_of(BASELINE_VEHICLE),
            load_vehicle(BASELINE_VEHICLE),
            horizon_s,
            stride_s,
        )
        scores.append(base)
    text = table(scores)
    metrics = {
        "log": record.source,
        "vehicle": vehicle,
        "pwm_map": pmap.source or "identified",
        "horizon_s": horizon_s,
        "stride_s": stride_s,
        "windows": int(starts.size),
        "mocap_alignment_deg": flight.alignment_deg,
        "one_step_accel_rmse_mps2": score.one_step_accel_rmse_mps2,
        "one_step_accel_rmse_imu_mps2": score.one_step_accel_rmse_imu_mps2,
        "horizons": [
            {
                "horizon_s": h.horizon_s,
                "position_median_m": h.position_median_m,
                "position_p90_m": h.position_p90_m,
                "velocity_median_mps": h.velocity_median_mps,
                "velocity_p90_mps": h.velocity_p90_mps,
                "attitude_median_deg": h.attitude_median_deg,
                "attitude_p90_deg": h.attitude_p90_deg,
                "rate_median_dps": h.rate_median_dps,
                "rate_p90_dps": h.rate_p90_dps,
            }
            for h in score.horizons
        ],
        "baselines": {s.name: s.as_dict() for s in scores[1:]},
        "defects": [d.detail for d in record.defects],
    }
    from quadctl.sysid.figures import replay_figure

    with locked(out_dir):
        _write_text(inside(out_dir, "metrics.json"), json.dumps(metrics, indent=2) + "\n")
        _write_text(inside(out_dir, "replay.txt"), text + "\n")
        replay_figure(flight, xs, starts, horizon_s, out_dir, "replay.png")
    metrics["table"] = text
    metrics["seconds"] = time.perf_counter() - t0
    return metrics


@float64
def run_identify(
    logs: list[str],
    template: str,
    out: str | Path,
    name: str = "identified",
    validation: list[str] | None = None,
    command: str = "",
    fixed: dict[str, float | None] | None = None,
    staged: bool = False,
) -> dict[str, Any]:
    """Identify a vehicle from ``logs``; write ``NAME.toml``, fit.json, fit.html and figures.

    ``fixed`` holds parameters during the fit and ``staged`` fits the rotor scales to the
    angular accelerations alone (:func:`quadctl.sysid.identify.identify`).

    With a rest before take-off in a log, also ``NAME-imu.toml`` (a sensors file, the IMU
    noise densities from the Allan deviation, :mod:`quadctl.sysid.allan`) and allan.png.

    Raises
    ------
    QuadctlError
        A bad log, template or folder, or logs too short to fit.
    """
    from quadctl.sysid.allan import imu_noise
    from quadctl.sysid.figures import allan_figure, fit_figures, fit_page
    from quadctl.sysid.identify import fitted_predictions, identify
    from quadctl.sysid.vehicle_file import vehicle_toml

    out_dir = prepare_out_dir(out)
    t0 = time.perf_counter()
    records = [read_flight_log(p) for p in logs]
    params = load_vehicle(template)
    result = identify(records, params, fixed=fixed or {}, staged=staged)
    text = vehicle_toml(
        result, params, template, name, [r.source for r in records], validation, command
    )
    target = inside(out_dir, f"{name}.toml")
    fit = _fit_summary(result, records, template, fixed, staged)
    with locked(out_dir):
        _write_text(inside(out_dir, "fit.json"), json.dumps(fit, indent=2) + "\n")
        _write_text(target, text)
        try:
            load_vehicle(target)  # what simulate will do with it: refuse here, not later
        except VehicleError as exc:
            raise SysidError(
                f"the logs do not determine a valid vehicle (parameters in fit.json): {exc}"
            ) from None
        preds = fitted_predictions(result, params)
        images = fit_figures(preds, [r.source for r in records], out_dir)
        sections = _page_sections(text, result, records)
        noise = imu_noise(records)
        if noise is not None:
            imu_text = _write_imu_noise(noise, name, out_dir, fit)
            images.append(allan_figure(noise, out_dir))
            sections.append(("IMU noise at rest (sensors file)", imu_text))
        fit_page(out_dir, f"quadctl identify: {name}", sections, images)
    if not result.data:
        raise SysidError("no log to fit")
    return {"vehicle_file": str(target), "fit": fit, "seconds": time.perf_counter() - t0}


def _fit_summary(
    result: Any,
    records: list[Any],
    template: str,
    fixed: dict[str, float | None] | None,
    staged: bool,
) -> dict[str, Any]:
    """Return fit.json's content: logs, delay, residuals, parameters with 95 % intervals, cuts."""
    from quadctl.sysid.identify import NAMES
    from quadctl.sysid.vehicle_file import UNITS

    return {
        "logs": [r.source for r in records],
        "template": template,
        "delay_s": result.delay_s,
        "fixed": sorted(fixed or {}),
        "staged": staged,
        "residual_rms": result.rms,
        "loss_by_delay": {str(k): v for k, v in result.loss_by_delay.items()},
        "parameters": {
            n: {"value": float(v), "ci95": float(c), "unit": UNITS[n]}
            for n, v, c in zip(NAMES, result.params, result.ci95)
        },
        "cut": {d.source: d.cut for d in result.data},
        "usable_time_ranges_s": {d.source: d.time_ranges for d in result.data},
        "defects": {r.source: [d.detail for d in r.defects] for r in records},
    }


def _page_sections(text: str, result: Any, records: list[Any]) -> list[tuple[str, str]]:
    """Return fit.html's text sections: the vehicle file, the segments cut out, the defects."""
    cut = "\n".join(
        f"{d.source}: "
        + "; ".join(f"{k}: {n} samples" for k, n in d.cut.items())
        + f"; kept {d.idx.size} samples"
        for d in result.data
    )
    defects = "\n".join(f"{r.source}: {d.detail}" for r in records for d in r.defects)
    return [("Vehicle file", text), ("Segments cut out", cut), ("Data defects", defects or "none")]


def _write_imu_noise(noise: Any, name: str, out_dir: Path, fit: dict[str, Any]) -> str:
    """Write ``NAME-imu.toml`` (a sensors file), add the noise to fit.json; return the file."""
    from quadctl.core.schema import read_package_text
    from quadctl.sysid.allan import sensors_toml

    template_text = read_package_text("quadctl.sensors", "presets", f"{SENSORS_TEMPLATE}.toml")
    imu_text = sensors_toml(noise, f"{name}-imu", template_text)
    _write_text(inside(out_dir, f"{name}-imu.toml"), imu_text)
    fit["imu_noise"] = {
        "gyro_density_radps_rthz": noise.gyro.density.tolist(),
        "accel_density_mps2_rthz": noise.accel.density.tolist(),
        "gyro_bias_instability_radps": noise.gyro.bias_instability.tolist(),
        "accel_bias_instability_mps2": noise.accel.bias_instability.tolist(),
        "rest_s": noise.seconds,
        "source": noise.sources[0],
    }
    _write_text(inside(out_dir, "fit.json"), json.dumps(fit, indent=2) + "\n")
    return imu_text
