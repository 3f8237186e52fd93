"""vlcsim: a physically based optical camera channel simulator for VLC positioning.

Stages, in pipeline order: timing, waveforms, scene, render, camera, sensor, detect, imu,
positioning, sweep, dataset. Importing the package does not import Mitsuba; ``vlcsim.variant``
does, on first use.
"""

__version__ = "0.1.0"
