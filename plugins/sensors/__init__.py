"""NIR laser-camera sensors: camera source, calibration, spot detection, hit
latch, Kalman tracking, latency compensation, and the `nir_camera` plugin.

The simulated rig (synthetic shooter + camera) lives in ``sensors.simrig``
and feeds its frames through the same detector. Interfaces: README.md.
"""

__version__ = "0.1.0"
