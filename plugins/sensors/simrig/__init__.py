"""The simulated rig: a synthetic shooter and a synthetic NIR camera whose
frames go through the real detection pipeline, so the whole experiment loop
runs, and can be measured against ground truth, with no hardware.

Modules: ``min_jerk`` (movement profile), ``shooter`` (who shoots what, when,
where), ``geometry`` (projector -> camera homography), ``camera_model``
(frame timing and rendering), ``camera_rig`` (camera + detection pipeline),
``session`` (the clock-agnostic rig used by the sensor plugin),
``offline`` (drive a session on a simulated clock), ``selftest`` (latency
measurement).
"""
