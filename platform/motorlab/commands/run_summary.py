"""The per-trial summary table printed at the end of `platform run`."""

from __future__ import annotations

from typing import Any


def trial_status(status: str, outcome: dict[str, Any], reason: str, markup: bool = False) -> str:
    """One trial's result in words: its end reason (with hits, misses, time in progress lines),
    or why it was aborted or not started."""
    if status == "end":
        o = outcome
        if not markup:
            return str(o.get("end_reason", ""))
        return f"{o.get('end_reason')} hits={o.get('hits')} misses={o.get('misses')} {o.get('duration_s', 0):.2f} s"
    label = {"aborted": "aborted", "not_started": "not started"}.get(status, status)
    return f"[red]{label}[/]: {reason}" if markup else f"{label}: {reason}"


def summary_table(pid: str, trials: list[Any], result: Any, earlier: dict[int, dict[str, Any]]):
    from rich.table import Table

    now = {r.index: r for r in result.trials}  # a repeated trial: its last attempt
    finished = sum(r.status != "not_started" for r in now.values()) + len(earlier)
    t = Table(title=f"{pid}: {finished} of {len(trials)} trials finished", show_lines=False)
    for col, just in (("#", "right"), ("trial", "left"), ("condition", "left"), ("status", "left"), ("hits", "right"), ("misses", "right"), ("time s", "right"), ("log part", "left")):
        t.add_column(col, justify=just)
    for spec in trials:
        i = int(spec.index)
        if i in now:
            r = now[i]
            o = r.outcome
            status = trial_status(r.status, o, r.reason)
            row = (o.get("hits", ""), o.get("misses", ""), o.get("duration_s"), str(result.part))
        elif i in earlier:
            ev = earlier[i]
            o = ev.get("outcome") or {}
            status = trial_status(str(ev.get("event")), o, str(ev.get("reason", "")))
            row = (o.get("hits", ""), o.get("misses", ""), o.get("duration_s"), "earlier")
        else:
            status, row = "not run", ("", "", None, "")
        dur = "" if row[2] is None else f"{row[2]:.2f}"
        t.add_row(str(i + 1), str(spec.key), str(spec.condition), status, str(row[0]), str(row[1]), dur, row[3])
    return t
