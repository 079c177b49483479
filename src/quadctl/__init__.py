"""quadctl: nonlinear attitude and position control of quadrotor UAVs.

Model a vehicle, pick or write a controller, tune it, fly it in simulation, compare.
Conventions (NED/FRD, rotor layout, units) are in :mod:`quadctl.core.conventions`.
"""

__version__ = "0.1.0"
