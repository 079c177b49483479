"""Writing an identified vehicle as a TOML file that every command accepts."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from quadctl.sysid.identify import NAMES, FitResult, pwm_map_of_params, rotor_scales, vehicle_of
from quadctl.vehicle.params import VehicleParams

UNITS = {
    "thrust_linear_N": "N",
    "thrust_quadratic_N": "N",
    "voltage_exponent": "-",
    "rotor_scale_delta_1": "-",
    "rotor_scale_delta_2": "-",
    "rotor_scale_delta_3": "-",
    "motor_time_constant": "s",
    "inertia_xx": "kg m^2",
    "inertia_yy": "kg m^2",
    "torque_coefficient_KQ": "N m s^2",
    "drag_linear_x": "N s/m",
    "drag_linear_y": "N s/m",
    "drag_linear_z": "N s/m",
    "command_differential_gain": "-",
}


def _num(x: float) -> str:
    return f"{float(x):.6g}"


def _vec(v: Any) -> str:
    return "[" + ", ".join(_num(x) for x in np.asarray(v, float)) + "]"


def vehicle_toml(
    result: FitResult,
    template: VehicleParams,
    template_name: str,
    name: str,
    logs: list[str],
    validation: list[str] | None = None,
    command: str = "",
) -> str:
    """Return the identified vehicle as TOML text, with a header saying how it was obtained."""
    import jax.numpy as jnp

    p = result.params
    v = vehicle_of(jnp.asarray(p), template)
    pmap = pwm_map_of_params(p, result.delay_s, "identified")
    scales = np.asarray(rotor_scales(jnp.asarray(p)))
    # the largest rotor speed: full command on a full battery, the strongest rotor, +10 %
    full = (pmap.c1 + pmap.c2) * (4.2 / pmap.voltage_reference_V) ** 0 * scales.max()
    omega_max = 1.1 * math.sqrt(max(full, 1e-9) / float(template.K_T))
    hover = math.sqrt(float(template.mass) * 9.81 / (4 * float(template.K_T)))
    omega_max = max(omega_max, 1.2 * hover)

    def how(*names: str) -> str:
        held = [n for n in names if n in result.fixed]
        return "held fixed, ASSUMED" if held else "identified"

    lines = _fit_header(result, template_name, name, validation, command)
    lines += [
        f"# Mass ({_num(template.mass)} kg), arm, K_T, rotor geometry and the motor gain are the "
        "template's:",
        "# thrust and inertia are identified relative to that mass (only T/m and I/m are seen).",
        "# Izz is the template's ratio Izz/(Ixx+Iyy) times the identified Ixx+Iyy. The rotor "
        "scales",
        f"# are {', '.join(f'{x:.3f}' for x in scales)}; max_rotor_speed is full command + 10 %.",
        "",
        f'name = "{name}"',
        f'description = "identified from real flights (template {template_name}); see header"',
        "",
        f"mass = {_num(template.mass)}             # kg (template)",
        f"arm_length = {_num(template.arm_length)}      # m (template)",
        f"inertia = {_vec(v.inertia)}   # kg m^2 ({how('inertia_xx', 'inertia_yy')}; Izz by ratio)",
        f"prop_radius = {_num(template.prop_radius)}     # m (template)",
        f"solidity = {_num(template.solidity)}",
        f"thrust_coefficient_KT = {_num(template.K_T)}   # N s^2 (template; the map sets thrust)",
        f"torque_coefficient_KQ = {_num(v.K_Q)}  # N m s^2 ({how('torque_coefficient_KQ')})",
        f"lift_slope = {_num(template.lift_slope)}",
        f"air_density = {_num(template.air_density)}",
        f"max_rotor_speed = {_num(omega_max)}  # rad/s",
        f"motor_gain = {_num(template.motor_gain)}",
        f"motor_time_constant = {_num(v.motor_time_constant)}  # s ({how('motor_time_constant')})",
        f"drag_linear = {_vec(v.drag_linear)}  # N s/m (identified)",
        "drag_quadratic = [0.0, 0.0, 0.0]",
        "rotor_drag = [0.0, 0.0, 0.0]",
        "",
        "[pwm_map]",
        "thrust_constant_N = 0.0",
        f"thrust_linear_N = {_num(pmap.c1)}",
        f"thrust_quadratic_N = {_num(pmap.c2)}",
        "pwm_full_scale = 65535.0",
        f"voltage_reference_V = {_num(pmap.voltage_reference_V)}",
        f"voltage_exponent = {_num(pmap.voltage_exponent)}",
        f"delay_s = {_num(pmap.delay_s)}",
        f"differential_gain = {_num(pmap.differential_gain)}",
        f"rotor_scale = {_vec(scales)}",
        "",
    ]
    return "\n".join(lines)


def _fit_header(
    result: FitResult,
    template_name: str,
    name: str,
    validation: list[str] | None,
    command: str,
) -> list[str]:
    """Return the header's comment lines: logs and time ranges, residuals, parameters, CIs."""
    p = result.params
    lines = [
        f"# {name}: identified from real flights by `quadctl identify` "
        f"(template '{template_name}').",
        f"# {command}" if command else "#",
        "# Logs used for the fit (usable time ranges [s]: airborne, gyro and motors unsaturated):",
    ]
    for d in result.data:
        src = os.path.basename(d.source)
        spans = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in d.time_ranges[:4])
        more = f" and {len(d.time_ranges) - 4} more" if len(d.time_ranges) > 4 else ""
        cut = "; ".join(f"{k}: {n}" for k, n in d.cut.items() if n)
        lines.append(f"#   {src}: {d.idx.size} samples in {spans}{more} (cut: {cut or 'none'})")
    if all(d.accel_E is None for d in result.data):
        lines.append(
            "# No log has a pose: linear drag is not identified (kept at its starting value)."
        )
    if validation:
        lines.append("# Held out for validation (not used in the fit): " + ", ".join(validation))
    lines += [
        "# Residual RMS at the optimum: "
        + ", ".join(
            f"{k} {val:.3g} {'rad/s^2' if k == 'angular' else 'm/s^2'}"
            for k, val in sorted(result.rms.items())
        ),
        f"# Command delay {1000 * result.delay_s:.0f} ms (loss by delay [ms]: "
        + ", ".join(f"{1000 * k:.0f}: {c:.4g}" for k, c in result.loss_by_delay.items())
        + ")",
        "# Identified parameters with 95 % confidence half-widths (Hessian of the fit, inflated",
        "# by the residuals' correlation length):",
    ]
    if result.fixed:
        lines.append(
            "# Parameters held fixed are the template's unless the command above gives a value."
        )
    for n, val, ci in zip(NAMES, p, result.ci95):
        if n in result.fixed:
            lines.append(f"#   {n:<24} = {val:.5g} {UNITS[n]} (held fixed, ASSUMED: not fitted)")
        else:
            lines.append(f"#   {n:<24} = {val:.5g} +- {ci:.3g} {UNITS[n]}")
    return lines
