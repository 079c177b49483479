"""Flight data out: MCAP logs for Foxglove and PlotJuggler, the interactive 3D view."""
