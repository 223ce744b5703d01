"""`platform recover LOG.mcap -o OUT.mcap`: salvage a log whose writer died."""

from __future__ import annotations

from ..cliargs import output_file


def register(sub) -> None:
    p = sub.add_parser(
        "recover",
        help="rewrite a torn session log (no footer, torn last chunk) into a valid MCAP file",
        description="Keeps every complete record (schemas, channels, messages, metadata, attachments) "
        "of LOG.mcap and writes them as a valid, indexed MCAP file OUT.mcap. The input is never modified.",
    )
    p.add_argument("log", metavar="LOG.mcap", help="the (possibly torn) session log")
    p.add_argument("-o", "--output", metavar="OUT.mcap", required=True, help="where to write the recovered log")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..logging.reader import recover

    r = recover(args.log, output_file(args.output))
    state = "complete (had a footer)" if r.complete else f"torn ({r.torn_reason})"
    print(f"{r.source}: {state}")
    print(f"saved {r.messages} messages on {len(r.messages_per_topic)} topics, {r.schemas} schemas, {r.channels} channels, "
          f"metadata: {', '.join(r.metadata) or 'none'}, attachments: {', '.join(r.attachments) or 'none'}")
    if r.first_ns is not None:
        print(f"time span: {r.first_ns / 1e9:.3f} s to {r.last_ns / 1e9:.3f} s on the session clock ({(r.last_ns - r.first_ns) / 1e9:.3f} s)")
    width = max((len(t) for t in r.messages_per_topic), default=5)
    for topic, n in r.messages_per_topic.items():
        print(f"  {topic.ljust(width)}  {n}")
    print(f"wrote {r.output}")
    return 0
