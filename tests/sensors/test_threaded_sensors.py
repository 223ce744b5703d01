"""The sensors that run a thread are written on motorlab.api.ThreadedSensor, not on copies of it."""

from motorlab.api import ThreadedSensor


def test_the_thread_sensors_share_the_base():
    from sensors.lsl_inlet import LslInletSensor
    from sensors.nir_camera import NIRCameraSensor
    from sensors.simulated_rig import SimulatedRigSensor

    from motorlab.testing import ScriptedHitSensor

    for cls in (LslInletSensor, NIRCameraSensor, ScriptedHitSensor, SimulatedRigSensor):
        assert issubclass(cls, ThreadedSensor)
        assert "start" not in vars(cls) and "stop" not in vars(cls)  # the base's, not a copy
