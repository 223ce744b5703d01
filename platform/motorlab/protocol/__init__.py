"""Protocols: validated YAML study descriptions, and the per-session plan built from them.

    protocol = load_protocol("protocols/pilot.yaml")       # ProtocolError lists every problem
    for pid in participants(protocol):
        plan = plan_session(protocol, pid, ledger_path(protocol, out_dir))
        log = output_path(protocol, pid, 1, out_dir)

How to write a protocol: docs/protocols.md.
"""

from .counterbalance import williams_square
from .issues import Issue, ProtocolError
from .loader import load_protocol, load_protocol_bytes
from .models import Protocol
from .plugins import Resolver, default_resolver
from .schedule import Screen, SessionPlan, TrialSpec, ledger_path, output_path, participants, plan_session
from .seeds import derive_seed

__all__ = [
    "Issue", "Protocol", "ProtocolError", "Resolver", "Screen", "SessionPlan", "TrialSpec", "default_resolver",
    "derive_seed", "ledger_path", "load_protocol", "load_protocol_bytes", "output_path", "participants",
    "plan_session", "williams_square",
]
