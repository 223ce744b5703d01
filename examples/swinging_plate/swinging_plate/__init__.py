"""Example motorlab target plugin: a single plate on a damped pendulum."""
