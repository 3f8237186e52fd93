"""Positioning from LED detections and inertial sensors (thesis chapter 4).

Modules: :mod:`~vlcsim.positioning.geometry` (frames, extrinsics, projection),
:mod:`~vlcsim.positioning.quaternion` (JPL quaternions), :mod:`~vlcsim.positioning.static`
(PnP, 2-LED, 1-LED + height, accelerometer + magnetometer orientation),
:mod:`~vlcsim.positioning.propagation` (RK4/Simpson IMU integration),
:mod:`~vlcsim.positioning.imu` (trajectories, IMU and camera-frame simulation),
:mod:`~vlcsim.positioning.ekf` (the filter) and :mod:`~vlcsim.positioning.montecarlo` (its
evaluation). The package import is light: no submodule is imported eagerly.
"""
