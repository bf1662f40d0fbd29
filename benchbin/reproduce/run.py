"""The loop of ``benchbin reproduce``: each stage in order, skipped when fresh (``cache.py``),
resumed when killed under the same key, started again from an empty folder otherwise; one progress
line when a stage starts, is skipped or ends, with the time so far and the estimates
(``estimate.py``). Lines go to ``say``; nothing here prints."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

from ..dotted import first_difference, show
from ..provenance import git_commit
from ..errors import BenchbinError, InputError
from .cache import (
    CHAIN_FILE,
    claim_folder,
    fingerprints,
    is_fresh,
    outputs_intact,
    read_state,
    stage_key,
    write_state,
)
from .estimate import clock, duration, estimate, measured_rates
from .stages import Chain

UNFINISHED = ("running", "failed", "interrupted")


@dataclass
class Outcome:
    stage: str
    status: str  # cached | ran | resumed | would run | would skip
    elapsed_s: float = 0.0
    key: str | None = None
    outputs: dict = field(default_factory=dict)
    estimate_s: float | None = None


def selected_stages(chain: Chain, only: Sequence[str] | None) -> list:
    """The stages to run, in chain order: all, or those ``only`` names (InputError for a name that
    is no stage)."""
    if not only:
        return list(chain.stages)
    wanted = {chain.stage(n).name for n in only}  # chain.stage raises for an unknown name
    return [s for s in chain.stages if s.name in wanted]


def _why(state: dict | None, key: str, material: dict, resume: bool) -> str:
    if state is None:
        return "not run before"
    if state.get("key") == key:
        if state.get("status") in UNFINISHED:
            last = {"running": "did not finish", "failed": "failed", "interrupted": "was interrupted"}
            return f"its last run {last[state['status']]}" + ("" if resume else "; it cannot resume")
        return "its outputs are missing or changed"
    diff = first_difference(state.get("material") or {}, material)
    if diff is None:
        return "its key changed"
    path, old, new = diff
    return f"its key changed at {path} (was {_short(show(old))}, now {_short(show(new))})"


def _short(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def reproduce(
    chain: Chain,
    only: Sequence[str] | None = None,
    dry_run: bool = False,
    say: Callable[[str], None] | None = None,
) -> list[Outcome]:
    """Run (or with ``dry_run`` only plan) the chain's stages; returns what happened to each."""
    say = say or (lambda line: None)
    out = chain.out
    selected = selected_stages(chain, only)
    names = [s.name for s in chain.stages]
    if dry_run:
        if (out / CHAIN_FILE).exists():
            claim_folder(out, chain.scale.name, names)  # only checks an existing folder's scale
    else:
        claim_folder(out, chain.scale.name, names)
    states = {n: read_state(out, n) for n in names}
    families = {s.name: s.family for s in chain.stages}
    chosen = {s.name for s in selected}
    for stage in selected:  # --only: what a chosen stage consumes must be built already
        for dep in stage.inputs:
            if dep not in chosen and not outputs_intact(states[dep], out):
                raise InputError(
                    f"stage {stage.name!r} needs the outputs of stage {dep!r}, which {out} does not hold "
                    f"(built and intact): run --only {dep} first, or the chain without --only"
                )
    t0 = time.monotonic()
    total = len(chain.stages)
    pending: set[str] = set()  # dry run: stages that would run (their consumers would run too)
    outcomes: list[Outcome] = []
    for stage in selected:
        i = names.index(stage.name) + 1
        tag = f"[{i}/{total}] {stage.name}"
        measured = measured_rates({n: s for n, s in states.items() if s and not s.get("resumed")}, families)
        est = estimate(stage.family, stage.units(chain), measured)
        state = states[stage.name]
        stale_inputs = [d for d in stage.inputs if d in pending or not outputs_intact(states[d], out)]
        if stale_inputs:
            if not dry_run:  # every input ran before it in this loop, or --only checked it
                raise BenchbinError(f"stage {stage.name}: its inputs {stale_inputs} are not built")
            pending.add(stage.name)
            say(f"{tag}: would run after {', '.join(stale_inputs)}; {est.text()}")
            outcomes.append(Outcome(stage.name, "would run", estimate_s=est.seconds))
            continue
        key, material = stage_key(stage.name, stage.key_material(chain), {d: states[d] for d in stage.inputs})
        if is_fresh(state, key, out):
            say(f"{tag}: cached (key {key[:12]}), skipped; {clock(time.monotonic() - t0)} so far")
            outcomes.append(Outcome(stage.name, "would skip" if dry_run else "cached", 0.0, key, state["outputs"]))
            continue
        resume = stage.resumable and state is not None and state.get("key") == key and state.get("status") in UNFINISHED
        why = _why(state, key, material, resume)
        rest = _chain_left(chain, selected, stage, states, measured, est.seconds)
        if dry_run:
            pending.add(stage.name)
            say(f"{tag}: would run ({why}); {stage.unit}: {_units(stage, chain)}; {est.text()}; chain {rest}")
            outcomes.append(Outcome(stage.name, "would run", key=key, estimate_s=est.seconds))
            continue
        if not resume:
            stage.clean(chain)
        same = state is not None and state.get("key") == key
        attempts = (state.get("attempts", 0) if same else 0) + 1
        # the sittings before this one (a killed process records none: its time is lost)
        before = (
            float(state.get("elapsed_before_s") or 0.0) + float(state.get("elapsed_s") or 0.0)
            if same and resume
            else 0.0
        )
        started = time.time()
        common = dict(
            key=key,
            material=material,
            started=_stamp(started),
            units=stage.units(chain),
            unit=stage.unit,
            family=stage.family,
            resumed=resume,
            attempts=attempts,
            elapsed_before_s=before,
            git_commit=git_commit(),
        )
        states[stage.name] = write_state(out, stage.name, status="running", ended=None, outputs={}, **common)
        say(
            f"{tag}: {'resuming' if resume else 'starting'} ({why}); {stage.unit}: {_units(stage, chain)}; "
            f"{est.text()}; chain {rest}; {clock(time.monotonic() - t0)} so far"
        )
        s0 = time.monotonic()
        try:
            lines = stage.run(chain, resume)
            outputs = fingerprints(stage.outputs(chain), out)
            missing = sorted(p for p, fp in outputs.items() if fp is None)
            if missing:
                raise BenchbinError(f"stage {stage.name} ended without its outputs: {', '.join(missing)}")
        except BaseException as exc:
            status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
            states[stage.name] = write_state(
                out,
                stage.name,
                status=status,
                ended=_stamp(time.time()),
                elapsed_s=time.monotonic() - s0,
                outputs={},
                error=f"{type(exc).__name__}: {exc}"[:2000],
                **common,
            )
            say(f"{tag}: {status} after {duration(time.monotonic() - s0)}: {type(exc).__name__}")
            raise
        elapsed = time.monotonic() - s0
        states[stage.name] = write_state(
            out, stage.name, status="done", ended=_stamp(time.time()), elapsed_s=elapsed, outputs=outputs, **common
        )
        for line in lines:
            say(f"  {stage.name}: {line}")
        measured = measured_rates({n: s for n, s in states.items() if s and not s.get("resumed")}, families)
        left = _chain_left(chain, selected, stage, states, measured, 0.0, after=True)
        say(f"{tag}: done in {duration(elapsed)}; {clock(time.monotonic() - t0)} so far; chain {left}")
        outcomes.append(Outcome(stage.name, "resumed" if resume else "ran", elapsed, key, outputs, est.seconds))
    return outcomes


def _units(stage, chain) -> str:
    n = stage.units(chain)
    return "not known yet" if n is None else f"{n:,.0f}"


def _chain_left(chain, selected, stage, states, measured, this_s, after: bool = False) -> str:
    """What is left of the selected stages from ``stage`` on (after it with ``after``), counting a
    later stage done under some key as done (it reruns if its key changed)."""
    later = selected[selected.index(stage) + 1 :]
    seconds = 0.0 if after else (this_s or 0.0)
    unknown = 0 if after or this_s is not None else 1
    todo = 0 if after else 1
    for s in later:
        st = states.get(s.name)
        if st is not None and st.get("status") == "done":
            continue
        todo += 1
        e = estimate(s.family, s.units(chain), measured)
        if e.seconds is None:
            unknown += 1
        else:
            seconds += e.seconds
    if todo == 0:
        return "done"
    text = f"left ~{duration(seconds)} in {todo} stage{'s' if todo != 1 else ''}"
    return text + (f" ({unknown} without an estimate)" if unknown else "")


def _stamp(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t))
