"""Infrastructure under the loop: XLA settings, the compilation and export caches, output folders.

Nothing here is about quadrotors; it is how quadctl runs on a machine. May import
:mod:`quadctl.core` and nothing else of quadctl; every package above may import it.
"""
