"""Analysis of session logs: tables, summaries, figures, reports, model-discrepancy fits."""

from .loader import SessionData, load_session

__all__ = ["SessionData", "load_session"]
