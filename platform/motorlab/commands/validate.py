"""`platform validate PROTOCOL.yaml`: check a protocol without running it.

Exit 0 with a short summary, or exit 2 with every problem located
(file:line:column, field path, bad value, valid choices) on stderr.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..command_spec import Arg, Command


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def run(args) -> int:
    # Imported here so `platform --help` stays fast.
    from ..protocol import load_protocol, participants, plan_session
    from ..protocol.counterbalance import balance_warning, counterbalanced_blocks, full_order, orders as design_orders

    protocol = load_protocol(args.protocol)
    people = participants(protocol)
    # Trial count and duration do not depend on the participant: plan the first one,
    # against a throw-away ledger (validating must not take a slot in the real one).
    with tempfile.TemporaryDirectory() as tmp:
        plan = plan_session(protocol, people[0], Path(tmp) / "ledger.json")
    method = protocol.counterbalance.method
    if method == "random" and len(counterbalanced_blocks(protocol)) > 1:
        orders = [f"seeded per participant over {', '.join(counterbalanced_blocks(protocol))}"]
    elif method == "latin_square":
        orders = [" > ".join(full_order(protocol, o)) for o in design_orders(protocol)]
    else:
        orders = [" > ".join(plan.block_order)]
    shown = ", ".join(people[:6]) + (f", ... ({len(people)} in all)" if len(people) > 6 else "")
    print(f"{args.protocol}: OK")
    print(f"  study         {protocol.study} (seed {protocol.seed})")
    print(f"  target        {protocol.target.plugin}; sensors: {', '.join(s.plugin for s in protocol.sensors)}")
    print(f"  participants  {len(people)}: {shown}")
    print(f"  blocks        {len(protocol.blocks)}: "
          + ", ".join(f"{b.name}{' (practice)' if b.practice else ''}" for b in protocol.blocks))
    print(f"  block orders  {len(orders) if method != 'random' else 'random'} ({method}): " + "; ".join(orders[:4])
          + (" ..." if len(orders) > 4 else ""))
    print(f"  trials        {len(plan.trials)} per session")
    print(f"  duration      at most ~{_minutes(plan.estimated_duration_s())} per session (every activator wait and trial to its timeout)")
    warning = balance_warning(protocol, len(people))
    if warning:
        print(f"  warning       {warning}")
    return 0


COMMAND = Command(
    "validate",
    help="check a protocol file (schema, plugin names, parameter ranges, file references)",
    description="Check a protocol without running it. Exit 0 and a summary, or exit 2 and every problem.",
    run=run,
    args=(
        Arg("protocol", metavar="PROTOCOL.yaml", help="protocol file to check"),
    ),
)
register = COMMAND.register
