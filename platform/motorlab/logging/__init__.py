"""Session logs: one crash-safe MCAP file per participant session (see schemas.py)."""

from .schemas import SCHEMAS, TOPICS, schema_name_for, sensor_topic
from .writer import SessionLog

__all__ = ["SCHEMAS", "TOPICS", "SessionLog", "schema_name_for", "sensor_topic"]
