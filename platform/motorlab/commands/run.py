"""`platform run PROTOCOL.yaml [--out DIR] [--participant ID] [--resume]`."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..command_spec import Arg, Command
from ..cliargs import output_dir, read_json_file
from ..errors import BadInput


def _calibration(protocol: Any) -> dict[str, Any] | None:
    """Each sensor's calibration file, {plugin: {path, content}}, for the sensors and the log.

    load_protocol has checked each file exists and holds a JSON object; it is read
    again here, so a file changed or removed since then is refused too, never
    silently dropped (the session would run uncalibrated).
    """
    cal: dict[str, Any] = {}
    for i, s in enumerate(protocol.sensors):
        path = getattr(s, "calibration", None)
        if not path:
            continue
        p = Path(path)
        if not p.is_absolute() and getattr(protocol, "base_dir", None):
            p = Path(protocol.base_dir) / p
        where = f"{p} (sensors[{i}].calibration, sensor {s.plugin})"
        fix = "give the JSON file written by `platform calibrate`, or remove 'calibration:' to run uncalibrated"
        content = read_json_file(p, "calibration file", where, fix)
        if not isinstance(content, dict):
            kind = {list: "an array", str: "a string", bool: "a boolean", type(None): "null"}.get(type(content), "a number")
            raise BadInput(f"{where}: calibration file holds {kind}, not a JSON object; {fix}")
        cal[s.plugin] = {"path": str(p), "content": content}
    return cal or None


class _ProgressBar:
    """A live bar on a terminal; plain progress lines otherwise (logs, CI, tests)."""

    def __init__(self, console: Any, pid: str, total: int, done: int):
        self.console, self.pid, self.total, self.done = console, pid, total, done
        self._progress = None
        self._task = None

    def __enter__(self) -> "_ProgressBar":
        if self.console.is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                                      console=self.console, transient=True, auto_refresh=False)  # no refresh thread: it stole frames
            self._progress.__enter__()
            self._task = self._progress.add_task(f"{self.pid} trials", total=self.total, completed=self.done)
        return self

    def line(self, text: str, done: int) -> None:
        if self._progress is not None:
            self._progress.console.print(text)
            self._progress.update(self._task, completed=done, refresh=True)
        else:
            self.console.print(text)

    def __exit__(self, *exc: Any) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)


def resume_command(args, pid: str) -> str:
    """The exact command that continues this participant's session."""
    import shlex

    words = ["platform", "run", args.protocol, "--out", args.out, "--participant", pid]
    if args.session != 1:
        words += ["--session", str(args.session)]
    if args.headless:
        words.append("--headless")
    if args.no_realtime:
        words.append("--no-realtime")
    return " ".join(shlex.quote(str(w)) for w in words + ["--resume"])


def interrupted_message(args, pid: str, path: Path) -> str:
    return (f"{pid}: interrupted; the log so far is {path} (closed and valid; finished trials are kept).\n"
            f"Continue this session at its first unfinished trial with:\n  {resume_command(args, pid)}")


@dataclass
class _Start:
    """Where a participant's session (re)starts: its plan, what is finished, which part and file."""

    plan: Any
    finished: dict[int, dict[str, Any]] = field(default_factory=dict)
    part: int = 1
    path: Path | None = None
    earlier: list[str] = field(default_factory=list)
    legacy_seeds: bool = False

    @property
    def trials(self) -> list[Any]:
        return self.plan.trials


def _start_point(args, protocol: Any, pid: str, base: Path, plan: Any, out: Any, err: Any) -> _Start | None:
    """A fresh start, or with --resume the first unfinished trial (None: nothing left to run)."""
    from dataclasses import replace

    from ..protocol import TrialSpec
    from ..protocol.seeds import trial_seed
    from ..scheduler.resume import existing_parts, prepare_resume

    parts = existing_parts(base)
    if parts and not args.resume:
        raise BadInput(f"{parts[-1][1]}: a log for participant {pid} session {args.session} already exists; "
                       "pass --resume to continue it, or choose another --out")
    if not parts:
        return _Start(plan, path=base)
    st = prepare_resume(base, pid, plan.trials)
    for r in st.repaired:
        err.print(f"[yellow]repaired torn log[/] {r.output}: kept {r.messages} messages (original kept as {r.output}.torn)")
    for w in st.warnings:
        err.print(f"[yellow]warning:[/] {w}")
    start = _Start(plan, st.finished, st.next_part, st.next_path, [str(p) for p in st.parts])
    if st.legacy_seeds:  # a log from before seeds fit in 53 bits: the session keeps its own seeds
        start.legacy_seeds = True
        start.plan = replace(plan, items=[replace(t, seed=trial_seed(protocol.seed, pid, args.session, t.key, legacy=True))
                                          if isinstance(t, TrialSpec) else t for t in plan.items])
    trials, finished = start.trials, start.finished
    if len(finished) >= len(trials):
        out.print(f"{pid}: all {len(trials)} trials already finished in {', '.join(start.earlier)}; nothing to resume")
        return None
    first = min(t.index for t in trials if t.index not in finished)
    # 1-based, as the progress lines count ("trial 3/8")
    err.print(f"{pid}: resuming at trial {first + 1}/{len(trials)} ({len(finished)} of {len(trials)} finished) into {start.path}")
    return start


def _session_config(args, protocol: Any, pid: str, start: _Start, calibration: Any) -> Any:
    from ..protocol.seeds import derive_seed
    from ..scheduler import SessionConfig

    raw_yaml = (protocol._source_text or "").encode() if getattr(protocol, "_source_text", None) is not None else Path(args.protocol).read_bytes()
    disp = protocol.display
    return SessionConfig(
        study=protocol.study,
        participant=pid,
        items=list(start.plan.items),
        out_path=start.path,
        part=start.part,
        finished=start.finished,
        earlier_parts=start.earlier,
        # Sensors (the synthetic shooter) draw per participant and session, so two
        # participants never shoot identically; per-trial streams derive from this.
        seed=derive_seed(int(protocol.seed), pid, args.session, "sensors", legacy=start.legacy_seeds),
        protocol_json=protocol.model_dump(mode="json"),
        protocol_yaml=raw_yaml,
        protocol_path=str(Path(args.protocol).resolve()),
        projector_size=tuple(disp.projector_size),
        fullscreen=bool(disp.fullscreen),
        frame_rate_hz=float(disp.fps),
        calibration=calibration,
        realtime=not args.no_realtime,
        session=args.session,
        scene=protocol.scene.model_dump(),
        lsl_markers=bool(protocol.lsl.markers),
        lsl_wait_s=float(protocol.lsl.wait_for_recorder_s),
    )


def _print_result(args, out: Any, pid: str, start: _Start, result: Any, fps: float) -> None:
    from ..scheduler.hit_latency import describe as describe_latency
    from ..scheduler.resume import read_outcomes
    from .run_summary import summary_table

    outcomes = read_outcomes([Path(p) for p in start.earlier]) if start.earlier else {}
    out.print(summary_table(pid, start.trials, result, outcomes))
    unstarted = sorted({r.index for r in result.trials} - {r.index for r in result.trials if r.status != "not_started"})
    if unstarted:
        out.print(f"{pid}: {len(unstarted)} trial(s) not started (no activator hit in time): "
                  + ", ".join(str(i + 1) for i in unstarted) + f"; run them with:\n  {resume_command(args, pid)}", soft_wrap=True)
    drop = f"{result.dropped} of {result.frames} frames dropped ({100 * result.dropped / max(result.frames, 1):.2f} %)"
    for line in describe_latency(result.latency, fps):
        out.print(f"{pid}: {line}")
    out.print(f"{pid}: log written to {result.path} ({drop})")


def _run_participant(args, protocol: Any, pid: str, calibration: Any, out: Any, err: Any) -> None:
    from ..protocol import ledger_path, output_path, plan_session
    from ..scheduler import SessionRunner
    from .run_summary import trial_status

    base_dir = Path(args.out)
    base = output_path(protocol, pid, args.session, base_dir)
    ledger = ledger_path(protocol, base_dir)
    for folder in dict.fromkeys((ledger.parent, base.parent)):  # before anything is written: exit 2, not a traceback
        output_dir(folder, "--out")
    start = _start_point(args, protocol, pid, base, plan_session(protocol, pid, ledger, session=args.session), out, err)
    if start is None:
        return
    trials = start.trials
    bar = _ProgressBar(err, pid, len(trials), len(start.finished))

    def progress(res, done, total):
        bar.line(f"[{pid}] trial {res.index + 1}/{total} {res.key}: {trial_status(res.status, res.outcome, res.reason, markup=True)}", done)

    cfg = _session_config(args, protocol, pid, start, calibration)
    err.print(f"[bold]{pid}[/]: {len(trials) - len(start.finished)} trials, about {start.plan.estimated_duration_s():.0f} s at most, log {start.path}")
    try:
        with bar:
            result = SessionRunner(cfg, on_trial=progress).run()
    except KeyboardInterrupt:
        print(interrupted_message(args, pid, start.path), file=sys.stderr, flush=True)  # unwrapped: to copy and paste
        raise
    _print_result(args, out, pid, start, result, float(protocol.display.fps))


def run(args) -> int:
    from rich.console import Console

    from ..protocol import load_protocol, participants

    out = Console() if sys.stdout.isatty() else Console(width=160)  # logs of a run keep whole trial keys
    err = Console(stderr=True)
    if args.headless or not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ["SDL_VIDEODRIVER"] = os.environ.get("SDL_VIDEODRIVER") or "dummy"
    protocol = load_protocol(args.protocol)
    calibration = _calibration(protocol)  # before any participant's folders, ledger or log are touched
    for pid in [args.participant] if args.participant else participants(protocol):
        _run_participant(args, protocol, pid, calibration, out, err)
    sys.stdout.flush()
    return 0


COMMAND = Command(
    "run",
    help="run a protocol: every participant (or one), one MCAP log per session",
    description="Runs the protocol's sessions in real time and writes one crash-safe MCAP log per session. "
        "With --resume, continues an interrupted session at its first unfinished trial (same order and seeds); "
        "torn logs are repaired in place (the original kept as .torn) and the rest goes to <log>.partN.mcap.",
    run=run,
    args=(
        Arg("protocol", metavar="PROTOCOL.yaml"),
        Arg("--out", metavar="DIR", default=".", help="base folder for the protocol's output paths (default: current folder)"),
        Arg("--participant", metavar="ID", help="run only this participant (default: all, in protocol order)"),
        Arg("--resume", action="store_true", help="continue interrupted sessions instead of refusing to overwrite them"),
        Arg("--session", type=int, default=1, metavar="N", help="session number for multi-session studies (default 1)"),
        Arg("--headless", action="store_true", help="no window (SDL dummy video driver); implied when there is no display"),
        Arg("--no-realtime", action="store_true", help="do not ask for real-time (SCHED_FIFO) priority for the frame loop"),
    ),
)
register = COMMAND.register
