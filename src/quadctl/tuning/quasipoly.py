"""Quasi-polynomials and transfer functions with exact transport delays.

A *quasi-polynomial* is a finite sum ``Phi(s) = sum_k p_k(s) exp(-s h_k)`` of polynomials
``p_k`` (coefficients highest power first, as :func:`numpy.polyval`) times pure delays
``h_k >= 0`` [s].  A :class:`DelayTF` is a ratio of two of them.  This is the exact algebra
of the thesis's tuning model (3.46) with the 0.02 s sensor delay of section 3.3: a delay
``exp(-j w tau)`` is kept exact in the frequency domain and only approximated (Pade) where
a rational model is needed (time responses, cross-checks against python-control).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

Number = Union[int, float, complex]

_DELAY_TOL = 1e-12  # s: delays closer than this are merged into one term


def _trim(c: np.ndarray) -> np.ndarray:
    """Drop leading (highest-power) zeros; the zero polynomial is ``[0.0]``."""
    c = np.atleast_1d(np.asarray(c, dtype=float))
    nz = np.flatnonzero(c)
    return c[nz[0] :] if nz.size else np.zeros(1)


def polyadd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sum of two coefficient arrays (highest power first); faster than ``numpy.polyadd``."""
    if a.size < b.size:
        a, b = b, a
    out = a.astype(float, copy=True)
    out[a.size - b.size :] += b
    return out


def polymul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two coefficient arrays (highest power first)."""
    return np.convolve(a, b)


@dataclass(frozen=True)
class QuasiPoly:
    """``sum_k p_k(s) exp(-s h_k)`` with real polynomial coefficients.

    Attributes
    ----------
    terms
        Tuple of ``(coeffs, delay)`` pairs: ``coeffs`` highest power first, ``delay`` [s].
        Terms with equal delays are merged and zero terms dropped by :meth:`make`.
    """

    terms: tuple[tuple[np.ndarray, float], ...]

    # --- construction -------------------------------------------------------------------
    @classmethod
    def make(cls, terms: list[tuple[np.ndarray, float]]) -> QuasiPoly:
        """Normalise ``terms``: merge equal delays, trim leading zeros, drop zero terms."""
        merged: list[tuple[np.ndarray, float]] = []
        for c, h in terms:
            c = _trim(c)
            h = float(h)
            if h < 0.0 or not np.isfinite(h):
                raise ValueError(f"delay must be finite and >= 0, got {h}")
            for i, (c2, h2) in enumerate(merged):
                if abs(h2 - h) <= _DELAY_TOL:
                    merged[i] = (_trim(polyadd(c2, c)), h2)
                    break
            else:
                merged.append((c, h))
        merged = [(c, h) for c, h in merged if np.any(c != 0.0)]
        merged.sort(key=lambda t: t[1])
        return cls(tuple(merged))

    @classmethod
    def poly(cls, coeffs: np.ndarray | list[float], delay: float = 0.0) -> QuasiPoly:
        """Make a single term ``p(s) exp(-s delay)``."""
        return cls.make([(np.asarray(coeffs, dtype=float), delay)])

    @classmethod
    def const(cls, value: float) -> QuasiPoly:
        """Make the constant ``value``."""
        return cls.poly([float(value)])

    # --- algebra --------------------------------------------------------------------------
    def __add__(self, other: QuasiPoly | float) -> QuasiPoly:
        """Sum of two quasi-polynomials (or with a constant)."""
        o = other if isinstance(other, QuasiPoly) else QuasiPoly.const(float(other))
        return QuasiPoly.make(list(self.terms) + list(o.terms))

    __radd__ = __add__

    def __neg__(self) -> QuasiPoly:
        """``-Phi``."""
        return QuasiPoly.make([(-c, h) for c, h in self.terms])

    def __sub__(self, other: QuasiPoly | float) -> QuasiPoly:
        """Difference."""
        o = other if isinstance(other, QuasiPoly) else QuasiPoly.const(float(other))
        return self + (-o)

    def __mul__(self, other: QuasiPoly | float) -> QuasiPoly:
        """Product: polynomials convolve, delays add."""
        if not isinstance(other, QuasiPoly):
            return QuasiPoly.make([(c * float(other), h) for c, h in self.terms])
        return QuasiPoly.make(
            [(polymul(c1, c2), h1 + h2) for c1, h1 in self.terms for c2, h2 in other.terms]
        )

    __rmul__ = __mul__

    # --- evaluation and structure ------------------------------------------------------------
    def __call__(self, s: np.ndarray | Number) -> np.ndarray:
        """Evaluate at complex frequencies ``s`` [rad/s] (vectorised)."""
        s = np.asarray(s, dtype=complex)
        out = np.zeros_like(s)
        for c, h in self.terms:
            v = np.polyval(c, s)
            out = out + (v * np.exp(-s * h) if h > 0.0 else v)
        return out

    @property
    def is_zero(self) -> bool:
        """True for the zero quasi-polynomial."""
        return len(self.terms) == 0

    @property
    def principal(self) -> np.ndarray:
        """The delay-free part ``p_0(s)`` (coefficients), ``[0.0]`` if there is none."""
        for c, h in self.terms:
            if h <= _DELAY_TOL:
                return c
        return np.zeros(1)

    @property
    def delayed(self) -> tuple[tuple[np.ndarray, float], ...]:
        """The terms with a strictly positive delay."""
        return tuple((c, h) for c, h in self.terms if h > _DELAY_TOL)

    @property
    def degree(self) -> int:
        """Highest polynomial degree over all terms (-1 for the zero quasi-polynomial)."""
        return max((len(c) - 1 for c, _ in self.terms), default=-1)

    @property
    def is_retarded(self) -> bool:
        """True if the delay-free part has strictly the highest degree (retarded type).

        Only then is the number of right-half-plane roots finite and decided by the
        argument principle of :mod:`quadctl.tuning.stability`.
        """
        n0 = len(self.principal) - 1
        if not np.any(self.principal != 0.0):
            return False
        return all(len(c) - 1 < n0 for c, _ in self.delayed)

    def pade(self, order: int) -> tuple[np.ndarray, np.ndarray]:
        """Rational approximation ``N(s) / M(s)`` with each delay replaced by its Pade form.

        Parameters
        ----------
        order
            Order of the (order, order) Pade approximant of each ``exp(-s h)``.

        Returns
        -------
        num, den
            Polynomial coefficients (highest power first): ``Phi(s) ~ num(s) / den(s)``,
            ``den`` the product of the Pade denominators of the distinct delays.
        """
        from control import pade as _pade

        pades = {}
        for _, h in self.delayed:
            n, d = _pade(h, order)
            pades[h] = (np.asarray(n, float), np.asarray(d, float))
        den_all = np.ones(1)
        for _, d in pades.values():
            den_all = polymul(den_all, d)
        num = np.zeros(1)
        for c, h in self.terms:
            if h <= _DELAY_TOL:
                term = polymul(c, den_all)
            else:
                n, _ = pades[h]
                others = np.ones(1)
                for h2, (_, d2) in pades.items():
                    if h2 != h:
                        others = polymul(others, d2)
                term = polymul(polymul(c, n), others)
            num = polyadd(num, term)
        return _trim(num), _trim(den_all)


@dataclass(frozen=True)
class DelayTF:
    """Transfer function ``num(s) / den(s)`` of two quasi-polynomials.

    Attributes
    ----------
    num, den
        Numerator and denominator quasi-polynomials.
    """

    num: QuasiPoly
    den: QuasiPoly

    @classmethod
    def rational(
        cls, num: np.ndarray | list[float], den: np.ndarray | list[float], delay: float = 0.0
    ) -> DelayTF:
        """``exp(-s delay) num(s) / den(s)`` from coefficient lists (highest power first)."""
        return cls(QuasiPoly.poly(num, delay), QuasiPoly.poly(den))

    @classmethod
    def delay(cls, tau: float) -> DelayTF:
        """Make the pure delay ``exp(-s tau)``, ``tau`` [s]."""
        return cls(QuasiPoly.poly([1.0], tau), QuasiPoly.const(1.0))

    def __mul__(self, other: DelayTF | float) -> DelayTF:
        """Series connection."""
        if not isinstance(other, DelayTF):
            return DelayTF(self.num * float(other), self.den)
        return DelayTF(self.num * other.num, self.den * other.den)

    __rmul__ = __mul__

    def __call__(self, s: np.ndarray | Number) -> np.ndarray:
        """Evaluate at complex frequencies ``s`` [rad/s]."""
        return self.num(s) / self.den(s)

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """Complex frequency response at ``w`` [rad/s]: ``F(j w)``."""
        return self(1j * np.asarray(w, dtype=float))

    def pade(self, order: int) -> tuple[np.ndarray, np.ndarray]:
        """Rational approximation (numerator, denominator) with Pade delays of ``order``."""
        nn, nd = self.num.pade(order)
        dn, dd = self.den.pade(order)
        return _trim(polymul(nn, dd)), _trim(polymul(dn, nd))
