"""quadctl: nonlinear attitude and position control of quadrotor UAVs.

Model a vehicle, pick or write a controller, tune it, fly it in simulation, compare.
Conventions (NED/FRD, rotor layout, units) are in :mod:`quadctl.core.conventions`.

Importing quadctl before JAX starts applies the fast XLA:CPU loop setting and one CPU host
device per core (:mod:`quadctl.core.xla_flags`; opt out with ``QUADCTL_FAST_CPU_LOOPS=0``).
"""

from quadctl.core import xla_flags as _xla_flags

_xla_flags.apply_on_import()

__version__ = "0.1.0"
