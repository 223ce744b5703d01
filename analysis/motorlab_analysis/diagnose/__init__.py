"""Generic model-discrepancy diagnosis: fitting, cross-validation, selection, report, figure.

Knows no target by name; see pipeline.py for the procedure and
docs/diagnose.md for why it is built this way.
"""

from .pipeline import Diagnosis, diagnose

__all__ = ["Diagnosis", "diagnose"]
