"""Wind: steady wind, discrete (1 - cos) gusts and Dryden turbulence, all in NED [m/s].

Dryden turbulence follows the low-altitude forms of MIL-F-8785C (section 3.7) /
MIL-HDBK-1797 (appendix A, 4.9), for altitudes h below 1000 ft, with ``W20`` the mean wind
speed 20 ft (6 m) above ground. In feet::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2                 (scales)
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4   (intensities)

The velocity components (u along the horizontal mean wind, v horizontal to its right, w
down) are white noise through the shaping filters (``V`` the mean airspeed, Taylor's
frozen-turbulence hypothesis)::

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u/V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2    (w alike)

whose one-sided power spectral densities over the angular frequency omega [rad/s] are::

    Phi_u(omega) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)
    Phi_v(omega) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2

with ``int_0^inf Phi d omega = sigma^2``. The filters are realised as one 5-state linear
stochastic system ``dx = A x dt + B dW`` (``E[dW dW^T] = pi I dt`` reproduces the PSDs
above) and discretised exactly at the physics step (Van Loan's method: transition
``e^{A dt}`` and the exact noise covariance), so the sampled process has exactly the
model's autocorrelation at the sample instants; the initial filter state is drawn from
the stationary covariance, so the process is stationary from t = 0. The scales and
intensities are evaluated once per run at a nominal altitude (``dryden_low_altitude``);
the vehicle's altitude changes during a flight are not fed back (a quadrotor flies at a
nearly constant height compared with the scale lengths, which are tens of metres).

Discrete gust (MIL-F-8785C 3.7.5): ``v(t) = (V_m / 2)(1 - cos(pi (t - t0) / d))`` rises over
the time ``d`` to ``V_m``, holds for ``hold`` seconds (``hold = inf`` is the MIL form, which
stays at ``V_m``) and falls back the same way.

References
----------
MIL-F-8785C, Military specification: flying qualities of piloted airplanes, 1980, 3.7.
MIL-HDBK-1797, Flying qualities of piloted aircraft, 1997, appendix A.
Van Loan, C. F. (1978). Computing integrals involving the matrix exponential. IEEE TAC 23(3).
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from quadctl.core.pytree import pytree_dataclass, static_field

FT = 0.3048
"""One foot [m]."""
_MIN_ALTITUDE_FT = 10.0
_MAX_ALTITUDE_FT = 1000.0
_MIN_AIRSPEED = 1.0  # m/s: the frozen-turbulence filters need V > 0


def dryden_low_altitude(w20: Any, altitude: Any) -> tuple[np.ndarray, np.ndarray]:
    """Dryden intensities and scale lengths at low altitude (MIL-F-8785C 3.7.2.3).

    Parameters
    ----------
    w20
        Mean wind speed 6 m (20 ft) above ground [m/s].
    altitude
        Height above ground [m]; clipped to [10 ft, 1000 ft], the range of the low-altitude
        forms.

    Returns
    -------
    sigma, length
        (sigma_u, sigma_v, sigma_w) [m/s] and (L_u, L_v, L_w) [m], each (3,), numpy float64
        (evaluated on the host, once per run).
    """
    h = np.clip(np.asarray(altitude, dtype=np.float64) / FT, _MIN_ALTITUDE_FT, _MAX_ALTITUDE_FT)
    base = 0.177 + 0.000823 * h  # h in ft
    l_uv = h / base**1.2 * FT
    l_w = h * FT
    sigma_w = 0.1 * np.asarray(w20, dtype=np.float64)
    sigma_uv = sigma_w / base**0.4
    return np.stack([sigma_uv, sigma_uv, sigma_w]), np.stack([l_uv, l_uv, l_w])


@pytree_dataclass
class Wind:
    """Wind at the vehicle: steady + discrete gust + Dryden turbulence, NED [m/s].

    Build it with :func:`make_wind`. ``turbulence`` (static) switches the Dryden filters
    off entirely (no cost) when False.
    """

    steady_E: Array
    """Steady wind velocity in NED [m/s], (3,) (the air mass moves with it)."""
    gust_E: Array
    """Amplitude V_m of the discrete gust in NED [m/s], (3,)."""
    gust_start: Array
    """Gust onset t0 [s]."""
    gust_rise: Array
    """Rise time d [s] of the 1 - cos ramp (the gust length over the airspeed)."""
    gust_hold: Array
    """Time the gust stays at V_m before falling back [s]; ``inf`` keeps it (MIL form)."""
    sigma: Array
    """Turbulence intensities (sigma_u, sigma_v, sigma_w) [m/s], (3,)."""
    length: Array
    """Turbulence scale lengths (L_u, L_v, L_w) [m], (3,)."""
    airspeed: Array
    """Mean airspeed V [m/s] of the frozen-turbulence filters."""
    turbulence: bool = static_field(True)
    """Whether the Dryden filters run (static)."""


def make_wind(
    steady_E: Any = (0.0, 0.0, 0.0),
    *,
    turbulence_w20: float | None = None,
    altitude: float = 2.0,
    airspeed: float | None = None,
    gust_E: Any = (0.0, 0.0, 0.0),
    gust_start: float = 0.0,
    gust_rise: float = 1.0,
    gust_hold: float = 0.0,
) -> Wind:
    """Build a ``Wind`` from engineering inputs.

    Parameters
    ----------
    steady_E
        Steady wind in NED [m/s], (3,); e.g. ``(0, 5, 0)`` blows towards East.
    turbulence_w20
        Wind speed at 6 m [m/s] that sets the Dryden intensities; ``None`` gives no
        turbulence, ``0`` a zero-intensity (but running) filter.
    altitude
        Nominal height above ground [m] for the scales and intensities.
    airspeed
        Mean airspeed V [m/s] of the filters; default the steady wind speed (a hovering
        vehicle), at least 1 m/s.
    gust_E, gust_start, gust_rise, gust_hold
        Discrete gust amplitude [m/s] (3,), onset [s], rise time [s], hold time [s].
    """
    steady = np.asarray(steady_E, dtype=np.float64).reshape(3)
    w20 = 0.0 if turbulence_w20 is None else float(turbulence_w20)
    sigma, length = dryden_low_altitude(w20, altitude)
    v = float(np.linalg.norm(steady)) if airspeed is None else float(airspeed)
    return Wind(
        steady_E=steady,
        gust_E=np.asarray(gust_E, dtype=np.float64).reshape(3),
        gust_start=np.float64(gust_start),
        gust_rise=np.float64(gust_rise),
        gust_hold=np.float64(gust_hold),
        sigma=np.asarray(sigma, dtype=np.float64),
        length=np.asarray(length, dtype=np.float64),
        airspeed=np.float64(max(v, _MIN_AIRSPEED)),
        turbulence=turbulence_w20 is not None,
    )


def gust_profile(t: Array, wind: Wind) -> Array:
    """Discrete gust velocity at time ``t`` [m/s], (3,): 1 - cos up, hold, 1 - cos down."""
    d = wind.gust_rise
    s = t - wind.gust_start
    up = 0.5 * (1.0 - jnp.cos(jnp.pi * jnp.clip(s / d, 0.0, 1.0)))
    s_down = s - d - wind.gust_hold
    down = 0.5 * (1.0 - jnp.cos(jnp.pi * jnp.clip(s_down / d, 0.0, 1.0)))
    return (up - down) * wind.gust_E


# ----- Dryden shaping filters as one linear stochastic system ---------------------------------
NOISE_INTENSITY = math.pi
"""Intensity q of the driving white noise, ``E[dW dW^T] = q dt``, that makes the filters'
output PSD the one-sided ``Phi(omega)`` of the module docstring."""


def dryden_state_space(sigma: Array, length: Array, airspeed: Array) -> tuple[Array, Array, Array]:
    """Return (A (5,5), B (5,3), C (3,5)) of the u, v, w filters.

    States [x_u, x_v1, x_v2, x_w1, x_w2].

    Controllable canonical forms: ``H_u = (K_u/a_u)/(s + 1/a_u)`` and
    ``H_v = (K_v/a_v^2)(1 + sqrt(3) a_v s)/(s + 1/a_v)^2`` with ``a = L/V``,
    ``K_u = sigma_u sqrt(2 a_u / pi)``, ``K_v = sigma_v sqrt(a_v / pi)``.
    """
    a = length / airspeed  # time constants L/V [s]
    k_u = sigma[0] * jnp.sqrt(2.0 * a[0] / jnp.pi)
    z = jnp.zeros(())
    rows_a = [
        [-1.0 / a[0], z, z, z, z],
        [z, z, jnp.ones(()), z, z],
        [z, -1.0 / a[1] ** 2, -2.0 / a[1], z, z],
        [z, z, z, z, jnp.ones(())],
        [z, z, z, -1.0 / a[2] ** 2, -2.0 / a[2]],
    ]
    A = jnp.stack([jnp.stack([jnp.asarray(v, dtype=float) for v in r]) for r in rows_a])
    B = jnp.zeros((5, 3)).at[0, 0].set(1.0).at[2, 1].set(1.0).at[4, 2].set(1.0)
    k_v = sigma[1] * jnp.sqrt(a[1] / jnp.pi)
    k_w = sigma[2] * jnp.sqrt(a[2] / jnp.pi)
    C = jnp.zeros((3, 5))
    C = C.at[0, 0].set(k_u / a[0])
    C = C.at[1, 1].set(k_v / a[1] ** 2).at[1, 2].set(k_v * jnp.sqrt(3.0) / a[1])
    C = C.at[2, 3].set(k_w / a[2] ** 2).at[2, 4].set(k_w * jnp.sqrt(3.0) / a[2])
    return A, B, C


class DrydenDiscrete(NamedTuple):
    """The exact discretisation of the Dryden filters at one step."""

    Phi: Array
    """Transition e^{A dt}, (5, 5)."""
    chol_Q: Array
    """Cholesky factor of the exact noise covariance over one step, (5, 5)."""
    chol_P: Array
    """Cholesky factor of the stationary state covariance, (5, 5)."""
    C: Array
    """Output matrix, (3, 5): (u, v, w) = C x."""


def dryden_discretise(wind: Wind, dt: float) -> DrydenDiscrete:
    """Exact discretisation (Van Loan 1978) of the filters at step ``dt`` [s]."""
    A, B, C = dryden_state_space(wind.sigma, wind.length, wind.airspeed)
    Qc = NOISE_INTENSITY * B @ B.T
    n = A.shape[0]
    M = jnp.block([[-A, Qc], [jnp.zeros((n, n)), A.T]]) * dt
    E = jax.scipy.linalg.expm(M)
    Phi = E[n:, n:].T
    Q = Phi @ E[:n, n:]
    Q = 0.5 * (Q + Q.T)
    # stationary covariance: A P + P A^T + Qc = 0 (Kronecker form, 25 x 25, once per run)
    eye = jnp.eye(n)
    P = jnp.linalg.solve(jnp.kron(eye, A) + jnp.kron(A, eye), -Qc.reshape(-1)).reshape(n, n)
    P = 0.5 * (P + P.T)
    return DrydenDiscrete(
        Phi=Phi,
        chol_Q=jnp.linalg.cholesky(Q),
        chol_P=jnp.linalg.cholesky(P),
        C=C,
    )


@functools.lru_cache(maxsize=1)
def _discretise_one() -> Any:
    return jax.jit(dryden_discretise, static_argnums=1)


def dryden_per_flight(wind: Wind, dt: float) -> DrydenDiscrete:
    """Discretise the Dryden filters of each flight on the host, one flight at a time.

    The one place the filters are discretised for a run (:func:`quadctl.sim.perturbation.
    with_dryden` calls it for :func:`quadctl.sim.api.simulate` and ``simulate_batch``):
    one compiled, unbatched :func:`dryden_discretise` per flight, in float64. Never inside
    a batched rollout, where it would be a batched LAPACK factorisation, which on a CPU
    with as many host devices as cores can hang (XLA:CPU's LAPACK batch map waits on the
    intra-op thread pool that the other device's call occupies).

    Parameters
    ----------
    wind
        One ``Wind``, or a batch of them (every array leaf with a leading batch axis).
    dt
        Physics step [s].

    Returns
    -------
    DrydenDiscrete
        numpy float64 arrays, with the batch axis of ``wind`` if it has one.
    """
    batched = np.ndim(wind.sigma) == 2
    with jax.enable_x64(True):
        fn = _discretise_one()
        if not batched:
            return DrydenDiscrete(*(np.asarray(a) for a in fn(wind, float(dt))))
        n = int(np.shape(wind.sigma)[0])
        leaves, tree = jax.tree_util.tree_flatten(wind)
        leaves = [np.asarray(a) for a in leaves]
        each = [
            fn(jax.tree_util.tree_unflatten(tree, [a[i] for a in leaves]), float(dt))
            for i in range(n)
        ]
        return DrydenDiscrete(*(np.stack([np.asarray(d[k]) for d in each]) for k in range(4)))


def turbulence_axes(wind: Wind) -> Array:
    """Return the turbulence axes (u, v, w) as the columns of a (3, 3) NED matrix.

    u along the horizontal steady wind (North when there is none), v 90 deg to its right,
    w down.
    """
    h = wind.steady_E[:2]
    n = jnp.sqrt(h @ h)
    safe = jnp.where(n > 1e-9, n, 1.0)
    u2 = jnp.where(n > 1e-9, h / safe, jnp.array([1.0, 0.0]))
    u = jnp.concatenate([u2, jnp.zeros(1)])
    v = jnp.array([-u2[1], u2[0], 0.0])
    return jnp.stack([u, v, jnp.array([0.0, 0.0, 1.0])], axis=1)


def wind_init(disc: DrydenDiscrete | None, key: Array) -> Array:
    """Draw the initial filter state (5,) from the stationary distribution.

    Zero without turbulence.
    """
    if disc is None:
        return jnp.zeros(5)
    return disc.chol_P @ jax.random.normal(key, (5,))


def wind_step(x: Array, disc: DrydenDiscrete | None, key: Array) -> Array:
    """Advance the filter state one step: ``x+ = Phi x + chol(Q) n``, n ~ N(0, I)."""
    if disc is None:
        return x
    return disc.Phi @ x + disc.chol_Q @ jax.random.normal(key, (5,))


def wind_velocity(t: Array, x: Array, wind: Wind, disc: DrydenDiscrete | None) -> Array:
    """Wind velocity in NED [m/s], (3,), at time ``t`` with filter state ``x``."""
    w = wind.steady_E + gust_profile(t, wind)
    if disc is not None:
        w = w + turbulence_axes(wind) @ (disc.C @ x)
    return w
