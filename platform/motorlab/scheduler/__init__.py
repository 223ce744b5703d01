"""Runs a session plan in real time: frame loop, trial state machine, hit resolver, resume."""

from .session import SessionConfig, SessionResult, SessionRunner, items_to_run

__all__ = ["SessionConfig", "SessionResult", "SessionRunner", "items_to_run"]
