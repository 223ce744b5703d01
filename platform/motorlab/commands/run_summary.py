"""The per-trial summary table printed at the end of `platform run`."""

from __future__ import annotations

from typing import Any


def summary_table(pid: str, trials: list[Any], result: Any, earlier: dict[int, dict[str, Any]]):
    from rich.table import Table

    now = {r.index: r for r in result.trials}
    t = Table(title=f"{pid}: {len(now) + len(earlier)} of {len(trials)} trials", show_lines=False)
    for col, just in (("#", "right"), ("trial", "left"), ("condition", "left"), ("status", "left"), ("hits", "right"), ("misses", "right"), ("time s", "right"), ("log part", "left")):
        t.add_column(col, justify=just)
    for spec in trials:
        i = int(spec.index)
        if i in now:
            r = now[i]
            o = r.outcome
            status = o.get("end_reason", "") if r.status == "end" else f"aborted: {r.reason}"
            row = (o.get("hits", ""), o.get("misses", ""), o.get("duration_s"), str(result.part))
        elif i in earlier:
            ev = earlier[i]
            o = ev.get("outcome") or {}
            status = o.get("end_reason", "") if ev.get("event") == "end" else f"aborted: {ev.get('reason', '')}"
            row = (o.get("hits", ""), o.get("misses", ""), o.get("duration_s"), "earlier")
        else:
            status, row = "not run", ("", "", None, "")
        dur = "" if row[2] is None else f"{row[2]:.2f}"
        t.add_row(str(i), str(spec.key), str(spec.condition), status, str(row[0]), str(row[1]), dur, row[3])
    return t
