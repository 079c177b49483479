"""The bottom layer: conventions, errors, signals, run status, pytree helpers, Lie algebra.

Nothing here imports anything of quadctl outside :mod:`quadctl.core`; every other package
may import from here.
"""
