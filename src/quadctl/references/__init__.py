"""Reference signals: attitude steps and sines (thesis 4.2), hover, the figure-8."""

from quadctl.references.attitude import AttitudeSine as AttitudeSine
from quadctl.references.attitude import AttitudeStep as AttitudeStep
from quadctl.references.trajectories import Figure8 as Figure8
from quadctl.references.trajectories import Hover as Hover
