"""Frames, units and physical constants: the single source of truth.

Frames (docs/design.md, section 1)
----------------------------
- ``E``: inertial frame, NED (x North, y East, z Down). Altitude is ``-z``; the
  ground plane is ``z = 0`` and the vehicle always has ``z <= 0``.
- ``B``: body frame, FRD (x forward, y right, z down), origin at the centre of gravity.
- ``R_EB`` maps body coordinates to Earth coordinates (``v_E = R_EB @ v_B``);
  ``T_BE = R_EB.T`` is the thesis's matrix of eq. (2.5).
- Euler angles are ZYX (yaw psi, then pitch theta, then roll phi):
  ``R_EB = R_z(psi) R_y(theta) R_x(phi)``.
- Quaternions are scalar-first and say so in their names: ``quat_wxyz``.
- Thrust acts along ``-z_B``. Rotors (X configuration), seen from above:
  1 front-left, 2 front-right, 3 rear-right, 4 rear-left; 1 and 3 spin clockwise.

Units: SI everywhere inside the library (m, s, kg, N, N m, rad, rad/s). Degrees only at
the edges (CLI flags, plot axes, report tables), always labelled.
"""

from __future__ import annotations

GRAVITY = 9.81
"""Gravitational acceleration [m/s^2], acting along +z_E (down)."""

AIR_DENSITY = 1.225
"""Sea-level air density [kg/m^3] used by the presets' derived coefficients."""

# Rotor geometry table: (x_B sign, y_B sign, spin) per rotor, the rotor at
# (sx * b / sqrt(2), sy * b / sqrt(2), 0) in B.  spin = +1 for clockwise seen from above,
# i.e. a positive rotation about +z_B (down); the drag reaction on the body is then
# -spin * K_Q * Omega^2 about z_B, which gives the last row of (2.37).
ROTOR_LAYOUT = (
    # (sx, sy, spin)    rotor
    (+1.0, -1.0, +1.0),  # 1 front-left, clockwise
    (+1.0, +1.0, -1.0),  # 2 front-right, counter-clockwise
    (-1.0, +1.0, +1.0),  # 3 rear-right, clockwise
    (-1.0, -1.0, -1.0),  # 4 rear-left, counter-clockwise
)
"""Rotor positions (signs of x_B, y_B) and spin directions, docs/design.md, section 1."""
