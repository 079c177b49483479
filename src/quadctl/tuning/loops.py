"""Per-axis linear loop models of the tuning step (thesis 3.3, docs/design.md, section 5).

Attitude axis (per unit inertia, 3.45)-(3.46), in series with the motor lag (4.1) and
the sensor/estimation delay of section 3.3 (0.02 s), exact in the frequency domain:

    P(s) = 1 / (s^2 (1 + T_m s)),    T_m = 0.092 s,    D(s) = exp(-s tau)

Controller: the linearisation of the backstepping laws with the reference derivatives
taken as zero is a two-degree-of-freedom PID (docs/design.md, section 4): proportional and
integral action on the error, derivative action on the measured rate,

    u = K_I/s (r - y_m) + K_P (r - y_m) - K_D s y_m,      y_m = D y,

i.e. ``C_r = K_P + K_I/s`` acts on the reference, ``C_y = C_r + K_D s`` on the measurement.
With ``y = P u`` the closed loop is

    Phi = P_d C_d + P_n C_yn D               (characteristic quasi-polynomial)
    T   = P C_r / (1 + P C_y D)  = P_n C_rn / Phi         reference -> output
    S   = 1 - T                  = (Phi - P_n C_rn) / Phi reference -> error r - y
    KS  = C_r / (1 + P C_y D)    = P_d C_rn / Phi         reference -> control u
    L   = P C_y D                                          loop gain (margins)
    S_o = 1 / (1 + L)                                      output sensitivity (M_s)

with ``P = P_n/P_d`` and ``C_r = C_rn/C_d``, ``C_y = C_yn/C_d`` (``C_d = 1`` or ``s``).

Position axis (docs/design.md, section 4, (3.36), (3.40)): the laws command an acceleration
``u`` [m/s^2] with the same PD form.  ``z``: thrust acts directly, ``P = 1/(s^2 (1 + T_m s))``.
``x``/``y``: ``u`` is realised through a pitch/roll set-point ``u/g`` [rad] and the
attitude loop, so ``P = g T_att(s) / (g s^2) = T_att(s)/s^2``; the thesis takes the inner
loop as unit gain (``T_att = 1``, :func:`position_plant` with ``inner=None``), which hides
the cascade's real margins (``inner=<attitude Loop>``).  The position measurement has the
same delay ``tau``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadctl.tuning.quasipoly import DelayTF, QuasiPoly

MOTOR_TIME_CONSTANT = 0.092
"""Motor lag T_m [s] of Omega/Th = 5.2/(1 + 0.092 s) (thesis 4.1.2, docs/design.md, section 3)."""

THESIS_DELAY = 0.02
"""Sensor and attitude-estimation delay of the thesis's tuning model [s] (section 3.3)."""

ATTITUDE_AXES = ("roll", "pitch", "yaw")
POSITION_AXES = ("x", "y", "z")
INNER_AXIS = {"x": "pitch", "y": "roll"}
"""Attitude axis that realises each horizontal position channel (3.38)."""


@dataclass(frozen=True)
class PIDGains:
    """Two-degree-of-freedom PID gains of one axis, per unit inertia (or mass).

    Attributes
    ----------
    kp
        Proportional gain on the error [1/s^2] (attitude: rad/s^2 per rad).
    kd
        Derivative gain on the measured rate [1/s].
    ki
        Integral gain on the error [1/s^3]; 0 gives the PD of plain backstepping.
    """

    kp: float
    kd: float
    ki: float = 0.0

    def polys(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the controller polynomials ``(C_rn, C_yn, C_d)`` (highest power first)."""
        if self.ki != 0.0:
            return (
                np.array([self.kp, self.ki]),
                np.array([self.kd, self.kp, self.ki]),
                np.array([1.0, 0.0]),
            )
        return np.array([self.kp]), np.array([self.kd, self.kp]), np.array([1.0])


def attitude_plant(motor_time_constant: float = MOTOR_TIME_CONSTANT) -> DelayTF:
    """``1 / (s^2 (1 + T_m s))``: double integrator per unit inertia (3.46) with motor lag (4.1).

    Parameters
    ----------
    motor_time_constant
        Motor lag T_m [s]; 0 removes the lag.
    """
    return DelayTF.rational([1.0], [motor_time_constant, 1.0, 0.0, 0.0])


def position_plant(
    axis: str,
    inner: Loop | None = None,
    motor_time_constant: float = MOTOR_TIME_CONSTANT,
) -> DelayTF:
    """Plant from commanded acceleration [m/s^2] to position [m] of one axis.

    Parameters
    ----------
    axis
        ``"x"``, ``"y"`` or ``"z"``.
    inner
        The closed attitude loop (pitch for x, roll for y) realising the horizontal
        acceleration, or None for the thesis's unit-gain assumption.  Ignored for z.
    motor_time_constant
        Motor lag T_m [s] (z channel: thrust acts through the motors directly).
    """
    if axis == "z":
        return DelayTF.rational([1.0], [motor_time_constant, 1.0, 0.0, 0.0])
    if axis not in ("x", "y"):
        raise ValueError(f"unknown position axis '{axis}'")
    if inner is None:
        return DelayTF.rational([1.0], [1.0, 0.0, 0.0])
    t_att = inner.T  # set-point -> angle; g (angle -> acceleration) cancels u/g
    return DelayTF(t_att.num, t_att.den * QuasiPoly.poly([1.0, 0.0, 0.0]))


@dataclass(frozen=True)
class Loop:
    """One closed SISO loop: plant, 2-DOF PID and measurement delay.

    Attributes
    ----------
    plant
        ``P(s)`` from control to output (may contain delays, e.g. a cascaded inner loop).
    gains
        The 2-DOF PID gains.
    delay
        Measurement delay tau [s] (``D(s) = exp(-s tau)``).
    name
        Label for reports and plots.
    """

    plant: DelayTF
    gains: PIDGains
    delay: float = THESIS_DELAY
    name: str = ""

    @property
    def _c(self) -> tuple[QuasiPoly, QuasiPoly, QuasiPoly]:
        crn, cyn, cd = self.gains.polys()
        return QuasiPoly.poly(crn), QuasiPoly.poly(cyn), QuasiPoly.poly(cd)

    @property
    def phi(self) -> QuasiPoly:
        """Characteristic quasi-polynomial ``P_d C_d + P_n C_yn exp(-s tau)``."""
        crn, cyn, cd = self._c
        return self.plant.den * cd + self.plant.num * cyn * QuasiPoly.poly([1.0], self.delay)

    @property
    def T(self) -> DelayTF:  # the control-theory name
        """Complementary sensitivity: reference -> output."""
        crn, _, _ = self._c
        return DelayTF(self.plant.num * crn, self.phi)

    @property
    def S(self) -> DelayTF:
        """Sensitivity: reference -> error ``r - y`` (``1 - T``)."""
        crn, _, _ = self._c
        phi = self.phi
        return DelayTF(phi - self.plant.num * crn, phi)

    @property
    def KS(self) -> DelayTF:
        """Control sensitivity: reference -> control ``u``."""
        crn, _, _ = self._c
        return DelayTF(self.plant.den * crn, self.phi)

    @property
    def L(self) -> DelayTF:
        """Loop gain ``P C_y exp(-s tau)`` (broken at the plant input)."""
        _, cyn, cd = self._c
        return DelayTF(
            self.plant.num * cyn * QuasiPoly.poly([1.0], self.delay), self.plant.den * cd
        )

    @property
    def So(self) -> DelayTF:
        """Output sensitivity ``1/(1 + L)``; its peak is M_s."""
        _, _, cd = self._c
        return DelayTF(self.plant.den * cd, self.phi)

    def closed_loop(self, name: str) -> DelayTF:
        """``"S"``, ``"T"`` or ``"KS"`` by name."""
        return {"S": self.S, "T": self.T, "KS": self.KS}[name]


def attitude_loop(
    gains: PIDGains,
    delay: float = THESIS_DELAY,
    motor_time_constant: float = MOTOR_TIME_CONSTANT,
    name: str = "",
) -> Loop:
    """Build the attitude loop of one axis (plant of :func:`attitude_plant`)."""
    return Loop(attitude_plant(motor_time_constant), gains, delay, name)


def position_loop(
    axis: str,
    gains: PIDGains,
    inner: Loop | None = None,
    delay: float = THESIS_DELAY,
    motor_time_constant: float = MOTOR_TIME_CONSTANT,
    name: str = "",
) -> Loop:
    """Build the position loop of one axis (plant of :func:`position_plant`)."""
    return Loop(position_plant(axis, inner, motor_time_constant), gains, delay, name)
