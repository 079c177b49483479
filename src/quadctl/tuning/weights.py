"""Shaping functions (weights) of the mixed-sensitivity requirements (thesis 3.3.1).

The requirements are ``||W_S S||_inf <= gamma``, ``||W_T T||_inf <= gamma`` and
``||W_K KS||_inf <= gamma`` (3.47), so ``1/|W(j w)|`` is the frequency-dependent upper
bound on ``|S|``, ``|T|`` and ``|KS|`` (Figs. 3.2-3.5, 3.10).  Standard first-order weights
(Skogestad & Postlethwaite, *Multivariable Feedback Control*, 2nd ed., sec. 2.8):

    W_S(s) = (s / M_S + w_B) / (s + w_B A_S)          1/|W_S|: A_S at DC, M_S at HF,
                                                       crosses 0 dB near w_B
    W_T(s) = (s + w_BT / M_T) / (A_T s + w_BT)        1/|W_T|: M_T at DC, A_T at HF,
                                                       crosses 0 dB near w_BT
    W_K(s) = (s + w_BK) / (A_K s + M_K w_BK)          1/|W_K|: M_K at DC, A_K at HF,
                                                       starts to fall at w_BK

``S`` and ``T`` are dimensionless, so their bounds cross 0 dB at the named frequency.  ``KS``
(reference to control) carries units -- [rad/s^2 per rad] for the attitude loop (control
per unit inertia, 3.45) and [m/s^2 per m] for the position loop -- so ``M_K`` and ``A_K``
are bounds in those units and ``w_BK`` is the corner where the bound starts to fall.

Frequencies (thesis): attitude, backstepping ``w_B = 3``, ``w_BT = 7``, ``w_BK = 18.09``
rad/s (text of 3.3.1); attitude, integral backstepping ``4.5 / 6.5 / 18.09`` (Table 3.4);
position loop ``0.1 / 0.2 / 18.09`` (Table 3.1).  The gains A, M are not printed in the
thesis (only the plots Figs. 3.2-3.5); the defaults below are documented choices, see
``docs/tuning.md``.

A fourth requirement, disturbance rejection ``||W_D SG||_inf <= gamma`` (the role of systune's
``TuningGoal.Rejection``), bounds the map ``SG`` from an external disturbance acting on the
axis (a moment for roll, pitch and yaw, a force for x, y, z; :data:`quadctl.tuning.linearise.
DISTURBANCES`) to the axis's output, in the thesis's units: the disturbance as the
acceleration it causes (moment / inertia [rad/s^2], force / mass [m/s^2]), so ``SG`` is in
[s^2] (rad per rad/s^2, m per m/s^2). It has the form of ``W_S``:

    W_D(s) = (s / M_D + w_I) / (s + w_I A_D)          1/|W_D|: A_D at DC, M_D at HF,
                                                       omega / w_I in between

On a double integrator with the PID ``(k_p, k_d, k_i)`` (per unit inertia or mass),
``SG(s) = s / (s^3 + k_d s^2 + k_p s + k_i)``: a proportional-derivative law leaves
``SG(0) = 1/k_p`` (a constant disturbance gives a steady offset), an integral one
``|SG(j w)| ~ w / k_i`` at low frequency, so the bound ``w / w_I`` asks ``k_i >= w_I / gamma``
and ``M_D`` bounds the transient. It applies only where the loop can meet it: on an axis
whose loop has no integral action (``SG(0) != 0``) the tuner drops it
(:func:`quadctl.tuning.sampled_tune.tune_sampled_axis`). It is none by default and exists
for the sampled-loop tuner only (``quadctl tune --model sim``).

Users may give any stable, proper weight as numerator/denominator coefficient lists in a
TOML weights file (:func:`load_weights_file`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from quadctl.core.errors import QuadctlError
from quadctl.core.schema import FileModel, ShortText, finite, read_toml, validate
from quadctl.tuning.errors import TuningError, WeightsError

REQUIREMENTS = ("S", "T", "KS", "D")
"""Names of the requirements: the three of (3.47), then disturbance rejection."""

# Default low/high-frequency gains of the first-order weights (docs/tuning.md, "Weights").
DEFAULT_M_S = 2.0  # |S| <= 2 (6 dB) at high frequency (Skogestad's usual peak bound)
DEFAULT_A_S = 1e-3  # |S| <= -60 dB at DC
DEFAULT_M_T = 1.25  # |T| <= 1.25 (+1.9 dB) at low frequency ("around 0 dB", 3.3.1)
DEFAULT_A_T = 1e-3  # |T| <= -60 dB at high frequency
DEFAULT_M_K_ATTITUDE = 150.0  # rad/s^2 per rad: ~ the flyart symmetric roll authority
DEFAULT_A_K_ATTITUDE = 45.0  # rad/s^2 per rad at high frequency (0.3 M_K)
DEFAULT_M_K_POSITION = 10.0  # m/s^2 per m: ~1 g of command per metre of error
DEFAULT_A_K_POSITION = 3.0  # m/s^2 per m at high frequency (0.3 M_K)


@dataclass(frozen=True)
class Weight:
    """A stable, proper shaping function ``W(s) = num(s) / den(s)``.

    Attributes
    ----------
    num, den
        Coefficients, highest power first.
    label
        Short description used in plots and reports (e.g. ``"first-order, wB=3"``).
    """

    num: np.ndarray
    den: np.ndarray
    label: str = "custom"

    def __post_init__(self) -> None:
        """Validate: finite coefficients, proper, poles in the open left half-plane."""
        num = np.trim_zeros(np.atleast_1d(np.asarray(self.num, dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(self.den, dtype=float)), "f")
        if num.size == 0 or den.size == 0:
            raise TuningError(f"weight '{self.label}': numerator and denominator must be non-zero")
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise TuningError(f"weight '{self.label}': coefficients must be finite")
        if num.size > den.size:
            raise TuningError(f"weight '{self.label}': must be proper (deg num <= deg den)")
        try:
            with np.errstate(all="ignore"):
                poles = np.roots(den)
        except np.linalg.LinAlgError:
            poles = np.array([np.nan])
        if not np.all(np.isfinite(poles)):
            raise TuningError(
                f"weight '{self.label}': the denominator's roots cannot be computed "
                "(coefficients too badly scaled)"
            )
        if poles.size and np.max(poles.real) >= 0.0:
            raise TuningError(
                f"weight '{self.label}': poles must lie in the open left half-plane, "
                f"got {np.round(poles, 6).tolist()}"
            )
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """Complex response ``W(j w)`` at ``w`` [rad/s]."""
        s = 1j * np.asarray(w, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def mag(self, w: np.ndarray) -> np.ndarray:
        """``|W(j w)|`` at ``w`` [rad/s]."""
        return np.abs(self.freqresp(w))


def sensitivity_weight(w_b: float, m: float = DEFAULT_M_S, a: float = DEFAULT_A_S) -> Weight:
    """``W_S(s) = (s/M + w_B) / (s + w_B A)``; ``1/|W_S|`` rises from A to M through 0 dB at w_B.

    Parameters
    ----------
    w_b
        Bandwidth requirement w_B [rad/s] (the thesis's omega_B).
    m
        High-frequency bound M on |S| (peak sensitivity bound) [-].
    a
        Low-frequency bound A on |S| [-].
    """
    _check_positive(w_b=w_b, M=m, A=a)
    return Weight(np.array([1.0 / m, w_b]), np.array([1.0, w_b * a]), f"W_S(wB={w_b:g})")


def complementary_weight(w_bt: float, m: float = DEFAULT_M_T, a: float = DEFAULT_A_T) -> Weight:
    """``W_T(s) = (s + w_BT/M) / (A s + w_BT)``; ``1/|W_T|`` falls from M to A through 0 dB at w_BT.

    Parameters
    ----------
    w_bt
        Robustness bandwidth w_BT [rad/s] (the thesis's omega_BT).
    m
        Low-frequency bound M on |T| [-].
    a
        High-frequency bound A on |T| [-].
    """
    _check_positive(w_bt=w_bt, M=m, A=a)
    return Weight(np.array([1.0, w_bt / m]), np.array([a, w_bt]), f"W_T(wBT={w_bt:g})")


def control_weight(w_bk: float, m: float, a: float) -> Weight:
    """``W_K(s) = (s + w_BK) / (A s + M w_BK)``; ``1/|W_K|`` falls from M (DC) to A (HF).

    Parameters
    ----------
    w_bk
        Corner frequency w_BK [rad/s] (the thesis's omega_BK) where the bound starts to fall.
    m
        Low-frequency bound M on |KS| [control units per reference unit].
    a
        High-frequency bound A on |KS| [same units].
    """
    _check_positive(w_bk=w_bk, M=m, A=a)
    return Weight(np.array([1.0, w_bk]), np.array([a, m * w_bk]), f"W_K(wBK={w_bk:g})")


def rejection_weight(w_i: float, m: float, a: float) -> Weight:
    """``W_D(s) = (s/M + w_I) / (s + w_I A)``; ``1/|W_D|`` is A at DC, M at HF, w/w_I between.

    The bound on ``|SG|``, the disturbance-to-output map in [s^2] (module docstring).

    Parameters
    ----------
    w_i
        Integral rate w_I [1/s^3]: the bound ``w / w_I`` asks an integral gain
        ``k_i >= w_I`` (per unit inertia or mass) at ``gamma = 1``.
    m
        High-frequency bound M on ``|SG|`` [s^2] (the transient's peak).
    a
        Low-frequency bound A on ``|SG|`` [s^2] (below ``A w_I`` rad/s).
    """
    _check_positive(w_i=w_i, M=m, A=a)
    return Weight(np.array([1.0 / m, w_i]), np.array([1.0, w_i * a]), f"W_D(wI={w_i:g})")


def _check_positive(**kw: float) -> None:
    for k, v in kw.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise TuningError(f"weight parameter '{k}' must be a positive number, got {v!r}")


@dataclass(frozen=True)
class FirstOrderSpec:
    """Parameters of one first-order weight (kept so a weights file can override a few).

    Attributes
    ----------
    w
        Frequency [rad/s]: w_B, w_BT or w_BK (w_I [1/s^3] of the rejection weight).
    M, A
        Low/high-frequency gains as defined in the module docstring.
    """

    w: float
    M: float
    A: float


@dataclass(frozen=True)
class WeightSet:
    """The weights of one loop; a requirement whose weight is None is not imposed.

    Attributes
    ----------
    S, T, KS
        Weights of the sensitivity, complementary sensitivity and control sensitivity.
    D
        Weight of the disturbance rejection ``SG`` (module docstring); None: not imposed.
    specs
        First-order parameters behind each weight (None for user transfer functions).
    source
        Where the weights come from (thesis table or file name).
    """

    S: Weight | None
    T: Weight | None
    KS: Weight | None
    specs: dict[str, FirstOrderSpec | None] = field(default_factory=dict)
    source: str = "custom"
    D: Weight | None = None

    def items(self) -> list[tuple[str, Weight]]:
        """``(name, weight)`` of the imposed requirements, in the order S, T, KS, D."""
        return [(n, getattr(self, n)) for n in REQUIREMENTS if getattr(self, n) is not None]


_BUILDERS = {
    "S": sensitivity_weight,
    "T": complementary_weight,
    "KS": control_weight,
    "D": rejection_weight,
}


def first_order_set(
    w_b: float,
    w_bt: float,
    w_bk: float,
    m_k: float,
    a_k: float,
    *,
    m_s: float = DEFAULT_M_S,
    a_s: float = DEFAULT_A_S,
    m_t: float = DEFAULT_M_T,
    a_t: float = DEFAULT_A_T,
    source: str = "custom",
) -> WeightSet:
    """Build a :class:`WeightSet` of first-order weights (frequencies in rad/s)."""
    specs = {
        "S": FirstOrderSpec(w_b, m_s, a_s),
        "T": FirstOrderSpec(w_bt, m_t, a_t),
        "KS": FirstOrderSpec(w_bk, m_k, a_k),
    }
    return _from_specs(specs, source)


def _from_specs(specs: dict[str, FirstOrderSpec | None], source: str) -> WeightSet:
    ws = {n: (None if sp is None else _BUILDERS[n](sp.w, sp.M, sp.A)) for n, sp in specs.items()}
    return WeightSet(ws["S"], ws["T"], ws["KS"], dict(specs), source, ws.get("D"))


DEFAULT_SHAPING = {
    "attitude": (3.0, 7.0, 18.09, "thesis 3.3.1"),
    "position": (0.1, 0.2, 18.09, "thesis Table 3.1"),
}
"""The thesis's backstepping shaping frequencies (w_B, w_BT, w_BK) [rad/s] and their source,
for a controller whose record names none for a loop."""


def thesis_weights(controller: str, loop: str) -> WeightSet:
    """Return the shaping frequencies of ``controller``'s record with this module's default gains.

    Parameters
    ----------
    controller
        A registered controller (its ``tuning_weights``; loops it leaves out use
        :data:`DEFAULT_SHAPING`).
    loop
        ``"attitude"`` or ``"position"``.
    """
    from quadctl.controllers import get_controller

    if loop not in DEFAULT_SHAPING:
        raise TuningError(f"no thesis weights for controller '{controller}', loop '{loop}'")
    try:
        record = get_controller(controller)
    except QuadctlError as exc:
        raise TuningError(str(exc)) from None
    w_b, w_bt, w_bk, where = record.tuning_weights.get(loop, DEFAULT_SHAPING[loop])
    m_k, a_k = (
        (DEFAULT_M_K_ATTITUDE, DEFAULT_A_K_ATTITUDE)
        if loop == "attitude"
        else (DEFAULT_M_K_POSITION, DEFAULT_A_K_POSITION)
    )
    return first_order_set(
        w_b, w_bt, w_bk, m_k, a_k, source=f"{where} (wB={w_b:g}, wBT={w_bt:g}, wBK={w_bk:g} rad/s)"
    )


# --- weights files ----------------------------------------------------------------------

_FO_KEYS = {"wB", "M", "A"}
_TF_KEYS = {"num", "den"}


def _coeffs(v: object, where: str) -> np.ndarray:
    if not isinstance(v, list) or not v:
        raise TuningError(f"{where}: must be a non-empty list of numbers")
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise TuningError(f"{where}: must be a list of numbers, got {x!r}")
    return np.asarray(v, dtype=float)


def _requirement_from_table(
    name: str, table: object, base: FirstOrderSpec | None, where: str
) -> tuple[Weight | None, FirstOrderSpec | None]:
    if not isinstance(table, dict):
        raise TuningError(f"{where}: must be a table")
    unknown = sorted(set(table) - _FO_KEYS - _TF_KEYS - {"enabled"})
    if unknown:
        raise TuningError(
            f"{where}: unknown key(s) {unknown}; use wB/M/A (first order) or num/den, "
            "and optionally enabled"
        )
    enabled = table.get("enabled", True)
    if not isinstance(enabled, bool):
        raise TuningError(f"{where}: 'enabled' must be true or false")
    if not enabled:
        return None, None
    has_fo, has_tf = bool(_FO_KEYS & set(table)), bool(_TF_KEYS & set(table))
    if has_fo and has_tf:
        raise TuningError(f"{where}: give either wB/M/A or num/den, not both")
    if has_tf:
        if not _TF_KEYS <= set(table):
            raise TuningError(f"{where}: a transfer-function weight needs both 'num' and 'den'")
        num = _coeffs(table["num"], f"{where}.num")
        den = _coeffs(table["den"], f"{where}.den")
        return Weight(num, den, f"{where} (file)"), None
    if base is None and not _FO_KEYS <= set(table):
        raise TuningError(f"{where}: first-order weight needs wB, M and A")
    vals = {}
    for k in _FO_KEYS:
        v = table.get(k, None if base is None else getattr(base, "w" if k == "wB" else k))
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise TuningError(f"{where}.{k}: must be a positive number, got {v!r}")
        vals[k] = float(v)
    spec = FirstOrderSpec(vals["wB"], vals["M"], vals["A"])
    return _BUILDERS[name](spec.w, spec.M, spec.A), spec


def _apply(base: WeightSet, doc: dict[str, Any], where: str) -> WeightSet:
    specs = dict(base.specs)
    ws = {n: getattr(base, n) for n in REQUIREMENTS}
    for name in REQUIREMENTS:
        if name in doc:
            w, sp = _requirement_from_table(name, doc[name], specs.get(name), f"{where}[{name}]")
            ws[name], specs[name] = w, sp
    return replace(base, S=ws["S"], T=ws["T"], KS=ws["KS"], D=ws["D"], specs=specs)


COEFF_LIMIT = 1e12
"""Largest magnitude of a transfer-function coefficient in a weights file."""
_Coeffs = Annotated[list[finite(-COEFF_LIMIT, COEFF_LIMIT)], Field(min_length=1, max_length=16)]
_Pos = finite(gt=0.0)


class RequirementTable(FileModel):
    """One requirement of a weights file: first order (wB, M, A) or num/den, or disabled."""

    wB: _Pos | None = None  # the thesis's name
    M: _Pos | None = None
    A: _Pos | None = None
    num: _Coeffs | None = None
    den: _Coeffs | None = None
    enabled: bool = True


class AxisTables(FileModel):
    """Per-axis overrides ``[axis.<name>.S]`` etc."""

    S: RequirementTable | None = None
    T: RequirementTable | None = None
    KS: RequirementTable | None = None
    D: RequirementTable | None = None


class WeightsFile(AxisTables):
    """Schema of a weights file (see :func:`load_weights_file`)."""

    axis: dict[str, AxisTables] = {}
    source: ShortText = ""


def _tables(m: AxisTables) -> dict[str, dict[str, Any]]:
    return {
        n: getattr(m, n).model_dump(exclude_none=True)
        for n in REQUIREMENTS
        if getattr(m, n) is not None
    }


def load_weights_file(
    path: str | Path, base: WeightSet, axes: tuple[str, ...]
) -> dict[str, WeightSet]:
    """Read a TOML weights file over ``base`` for each of ``axes``.

    The file holds up to four tables ``[S]``, ``[T]``, ``[KS]``, ``[D]`` for every axis, and
    optional per-axis overrides ``[axis.<name>.S]`` etc.  Each table is either a first-order
    weight (``wB`` [rad/s], ``M``, ``A``; omitted keys keep ``base``'s value; for ``[D]``,
    which ``base`` never holds, all three, ``wB`` being w_I [1/s^3]), or any
    stable proper transfer function (``num = [...]``, ``den = [...]``, highest power of s
    first), or ``enabled = false`` to drop the requirement::

        [S]
        wB = 3.0
        M = 2.0
        [KS]
        num = [1.0, 18.09]
        den = [45.0, 2713.5]
        [axis.yaw.T]
        wB = 5.0

    Returns
    -------
    dict
        Axis name -> :class:`WeightSet`.

    Raises
    ------
    TuningError
        Missing or malformed file, unknown keys or axes, non-positive parameters, improper
        or unstable weights, or no requirement left for an axis.
    """
    doc, src = read_toml(path, WeightsError, "weights")
    m = validate(WeightsFile, doc, src, WeightsError)
    try:
        common = _apply(replace(base, source=str(path)), _tables(m), src)
        bad = sorted(set(m.axis) - set(axes))
        if bad:
            raise WeightsError(f"{src}: unknown axis table(s) {bad}; this loop has {list(axes)}")
        out = {}
        for ax in axes:
            sub = m.axis.get(ax, AxisTables())
            out[ax] = _apply(common, _tables(sub), f"{src}:axis.{ax}")
            if not out[ax].items():
                raise WeightsError(f"{src}: every requirement of axis '{ax}' is disabled")
    except WeightsError:
        raise
    except TuningError as exc:  # a rule of Weight (proper, stable): name the file
        raise WeightsError(str(exc) if src in str(exc) else f"{src}: {exc}") from None
    return out
