"""`platform recover LOG.mcap -o OUT.mcap`: salvage a log whose writer died."""

from __future__ import annotations

from ..command_spec import Arg, Command
from ..cliargs import output_file


def run(args) -> int:
    from ..logging.reader import recover

    r = recover(args.log, output_file(args.output))
    state = "complete (had a footer)" if r.complete else f"torn ({r.torn_reason})"
    print(f"{r.source}: {state}")
    print(f"saved {r.messages} messages on {len(r.messages_per_topic)} topics, {r.schemas} schemas, {r.channels} channels, "
          f"metadata: {', '.join(r.metadata) or 'none'}, attachments: {', '.join(r.attachments) or 'none'}")
    if r.first_ns is not None:
        print(f"time span: {r.first_ns / 1e9:.3f} s to {r.last_ns / 1e9:.3f} s on the session clock ({(r.last_ns - r.first_ns) / 1e9:.3f} s)")
    _print_counts(r.messages_per_topic)
    if r.dropped_chunks:
        print(f"CORRUPT: left out {r.dropped_chunks} chunk(s) whose CRC does not match or that do not decompress, "
              f"with {sum(r.dropped_per_topic.values())} messages:")
        _print_counts(r.dropped_per_topic)
    if r.undecodable_per_topic:
        print(f"CORRUPT: left out {sum(r.undecodable_per_topic.values())} JSON messages that do not decode:")
        _print_counts(r.undecodable_per_topic)
    print(f"wrote {r.output}")
    return 1 if r.corrupt else 0


def _print_counts(per_topic: dict[str, int]) -> None:
    width = max((len(t) for t in per_topic), default=5)
    for topic, n in per_topic.items():
        print(f"  {topic.ljust(width)}  {n}")


COMMAND = Command(
    "recover",
    help="rewrite a torn session log (no footer, torn last chunk) into a valid MCAP file",
    description="Keeps every complete record (schemas, channels, messages, metadata, attachments) "
        "of LOG.mcap and writes them as a valid, indexed MCAP file OUT.mcap. The input is never modified. "
        "A torn end (the writer was killed) is not an error: exit 0. A complete chunk whose CRC does not match, "
        "or a JSON message that does not decode, is corruption: it is left out, counted by topic, and the exit status is 1.",
    run=run,
    args=(
        Arg("log", metavar="LOG.mcap", help="the (possibly torn) session log"),
        Arg("-o", "--output", metavar="OUT.mcap", required=True, help="where to write the recovered log"),
    ),
)
register = COMMAND.register
