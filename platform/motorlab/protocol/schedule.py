"""plan_session: a protocol + participant -> the exact, seeded list of screens and trials.

The plan is a pure function of (protocol, participant, session, ledger
entry): rerunning it gives the same items, keys and seeds, which is what
``platform run --resume`` relies on to skip finished trials.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Union

from .. import registry
from ..errors import BadInput
from .counterbalance import assign_order
from .models import DEFAULT_ACTIVATOR_TIMEOUT_S, DEFAULT_OUTPUT, Block, Protocol, ScreenSpec
from .plugins import Declared, Resolver, declaration, default_resolver, resolve_values
from .seeds import rng, trial_seed

LEDGER_NAME = "counterbalancing-ledger.json"
# For the duration estimate: how long a "wait for hit" screen usually stays up.
WAIT_SCREEN_ESTIMATE_S = 10.0


@dataclass(frozen=True)
class Screen:
    """An instruction / break / end screen shown between trials."""

    kind: str  # "welcome" | "instructions" | "break" | "end"
    key: str  # stable id, e.g. "P01/main/instructions"
    text: str
    duration_s: float | None  # None: shown until a hit (wait_for_hit)
    wait_for_hit: bool
    block: str | None = None


@dataclass(frozen=True)
class TrialSpec:
    """Everything the runner needs for one trial (names fixed in docs/ARCHITECTURE.md)."""

    index: int  # 0-based position among the session's trials
    key: str  # "P01/main/r1/c-low-delay/t003": participant/block/repetition/condition/trial-in-block
    participant: str
    block: str
    block_index: int  # 0-based position of the block in this participant's session
    practice: bool
    repetition: int  # 1-based
    condition: str
    target: str  # target plugin name
    target_params: dict[str, Any]  # plugin defaults < protocol target.params < condition params
    sensors: list[tuple[str, dict[str, Any]]]  # (sensor plugin name, resolved settings)
    activator_delay_s: float
    timeout_s: float
    iti_s: float
    end_condition: str  # "all_down" | "timeout"
    seed: int
    activator_timeout_s: float = DEFAULT_ACTIVATOR_TIMEOUT_S  # no activator hit by then: the trial is not started
    activator_repeats: int = 0  # how many more times a trial that was not started is tried

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["sensors"] = [[n, s] for n, s in self.sensors]
        return d


Item = Union[Screen, TrialSpec]


@dataclass(frozen=True)
class SessionPlan:
    study: str
    participant: str
    session: int
    block_order: list[str]
    counterbalance_slot: int | None  # row of the design, None when not counterbalanced
    items: list[Item] = field(default_factory=list)

    @property
    def trials(self) -> list[TrialSpec]:
        return [i for i in self.items if isinstance(i, TrialSpec)]

    @property
    def screens(self) -> list[Screen]:
        return [i for i in self.items if isinstance(i, Screen)]

    def estimated_duration_s(self) -> float:
        """Upper bound: every trial runs to its timeout after waiting the longest
        for its activator, having first used up its repeats; screens that wait
        for a key count WAIT_SCREEN_ESTIMATE_S."""
        total = 0.0
        for it in self.items:
            if isinstance(it, TrialSpec):
                not_started = it.activator_timeout_s + it.iti_s
                total += it.activator_repeats * not_started + it.activator_timeout_s + it.activator_delay_s + it.timeout_s + it.iti_s
            else:
                total += it.duration_s if it.duration_s is not None else WAIT_SCREEN_ESTIMATE_S
        return total


def participants(protocol: Protocol) -> list[str]:
    p = protocol.participants
    if p.ids is not None:
        return list(p.ids)
    return [f"{p.prefix}{i:0{p.digits}d}" for i in range(1, (p.count or 0) + 1)]


def output_path(protocol: Protocol, participant: str, session: int = 1, base_dir: str | Path | None = None) -> Path:
    """Where a session's log goes: the protocol's ``output`` template, under ``base_dir``.

    The loader refuses templates that are absolute or contain '..'; this checks
    the filled-in path again, so a log can never land outside ``base_dir``."""
    rel = Path(protocol.output.format(study=protocol.study, participant=participant, session=session))
    if rel.is_absolute() or ".." in rel.parts:
        raise BadInput(f"output {protocol.output!r} gives {rel}, outside the --out folder; "
                       "valid: a relative path without '..' segments, e.g. " + DEFAULT_OUTPUT)
    return rel if base_dir is None else Path(base_dir) / rel


def ledger_path(protocol: Protocol, base_dir: str | Path | None = None) -> Path:
    """The study's counterbalancing ledger: in the deepest output folder shared by all participants."""
    parts = Path(protocol.output).parts
    shared: list[str] = []
    for part in parts[:-1]:
        if "{participant}" in part or "{session}" in part:
            break
        shared.append(part.format(study=protocol.study))
    rel = Path(*shared, LEDGER_NAME) if shared else Path(LEDGER_NAME)
    return rel if rel.is_absolute() or base_dir is None else Path(base_dir) / rel


def _declarations(protocol: Protocol, resolver: Resolver | None) -> tuple[Declared, list[Declared]]:
    d = protocol._declared
    if d.get("target") is not None and resolver is None:
        return d["target"], d["sensors"]
    resolver = resolver or default_resolver
    return (declaration("target", protocol.target.plugin, resolver),
            [declaration("sensor", s.plugin, resolver) for s in protocol.sensors])


def plan_session(protocol: Protocol, participant_id: str, ledger_path: str | Path | None,
                 session: int = 1, resolver: Resolver | None = None) -> SessionPlan:
    """The seeded, counterbalanced sequence of Screen and TrialSpec items for one session."""
    everyone = participants(protocol)
    if participant_id not in everyone:
        shown = ", ".join(everyone[:10]) + (" ..." if len(everyone) > 10 else "")
        raise BadInput(f"participant {participant_id!r} is not in the protocol"
                       f"{registry.did_you_mean(participant_id, everyone)}; participants: {shown}")
    if not isinstance(session, int) or isinstance(session, bool) or session < 1:
        raise BadInput(f"session must be a positive integer, got {session!r}")
    target_decl, sensor_decls = _declarations(protocol, resolver)
    base = protocol.base_dir
    sensors = [(s.plugin, resolve_values(d, s.settings, base_dir=base)) for s, d in zip(protocol.sensors, sensor_decls)]
    order, slot = assign_order(protocol, participant_id, everyone, ledger_path)

    items: list[Item] = []
    pid = participant_id
    scr = protocol.screens
    if scr.welcome:
        items.append(_screen("welcome", f"{pid}/welcome", scr.welcome))
    n_trials = 0
    for bi, name in enumerate(order):
        block = protocol.block(name)
        if bi > 0 and scr.between_blocks:
            text = scr.between_blocks.text.format(next_block=name, blocks_done=bi, blocks_total=len(order))
            items.append(_screen("break", f"{pid}/break-{bi}", scr.between_blocks, text=text, block=name))
        if block.instructions:
            items.append(_screen("instructions", f"{pid}/{name}/instructions", block.instructions, block=name))
        for t in _block_trials(protocol, block, bi, pid, session, target_decl, sensors, start=n_trials):
            items.append(t)
            n_trials += 1
    if scr.end:
        items.append(_screen("end", f"{pid}/end", scr.end))
    return SessionPlan(protocol.study, pid, session, order, slot, items)


def _screen(kind: str, key: str, spec: ScreenSpec, text: str | None = None, block: str | None = None) -> Screen:
    return Screen(kind, key, spec.text if text is None else text, spec.duration_s, spec.wait_for_hit, block)


def _block_trials(protocol: Protocol, block: Block, block_index: int, pid: str, session: int,
                  target_decl: Declared, sensors: list[tuple[str, dict[str, Any]]], start: int) -> list[TrialSpec]:
    base = protocol.base_dir
    trial = protocol.trial
    over = block.trial
    timeout = over.timeout_s if over.timeout_s is not None else trial.timeout_s
    iti = over.iti_s if over.iti_s is not None else trial.iti_s
    end = over.end_condition or trial.end_condition
    block_delay = over.activator_delay_s if over.activator_delay_s is not None else trial.activator_delay_s
    act_timeout = over.activator_timeout_s if over.activator_timeout_s is not None else trial.activator_timeout_s
    act_repeats = over.activator_repeats if over.activator_repeats is not None else trial.activator_repeats
    out: list[TrialSpec] = []
    n = 0
    for rep in range(1, block.repetitions + 1):
        # weight = how many times a condition occurs in each repetition
        conds = [c for c in block.conditions for _ in range(c.weight)]
        if block.order == "random":
            perm = rng(protocol.seed, pid, session, block.name, rep, "condition-order").permutation(len(conds))
            conds = [conds[i] for i in perm]
        for cond in conds:
            n += 1
            key = f"{pid}/{block.name}/r{rep}/c-{cond.name}/t{n:03d}"
            out.append(TrialSpec(
                index=start + len(out),
                key=key,
                participant=pid,
                block=block.name,
                block_index=block_index,
                practice=block.practice,
                repetition=rep,
                condition=cond.name,
                target=protocol.target.plugin,
                target_params=resolve_values(target_decl, protocol.target.params, cond.params, base_dir=base),
                sensors=[(name, dict(settings)) for name, settings in sensors],
                activator_delay_s=float(cond.activator_delay_s if cond.activator_delay_s is not None else block_delay),
                timeout_s=float(timeout),
                iti_s=float(iti),
                end_condition=end,
                seed=trial_seed(protocol.seed, pid, session, key),
                activator_timeout_s=float(act_timeout),
                activator_repeats=int(act_repeats),
            ))
    return out
