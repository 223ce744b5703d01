"""Lab Streaming Layer support shared by the marker outlet (core) and the ``lsl_inlet`` sensor plugin."""
