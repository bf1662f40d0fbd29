"""``benchbin verify``: re-run a sample of a recorded run's trials and compare them with the record.

The input is a run folder (``run.json`` and the attempt records), a report folder that names its
run (``summary.json``'s ``runs``, or the ``run/`` beside it, as ``benchbin reproduce`` lays a table
stage out: ``<stage>/run/`` and ``<stage>/report/``), or such a stage folder; ``locate`` says which
it found. A report of several runs verifies each.

What is re-run. ``trials`` heaps (condition, trial index) are drawn from the run's finished trials
with a generator seeded by ``seed``; each is re-run for every policy that has a finished record of
it, in a temporary run folder, from the record alone: the protocol as run.json holds it resolved
(every default filled in; a field the record lacks, added to the schema since, reads with the
record's protocol version's defaults), the recorded trial seed (``trial_seeds``; a run from heap
manifests places the same manifests, whose sha256 must still match), the same policies and model
cards (a card whose sha256 run.json recorded, ``plugins.<label>.model``, must still have it). A
recorded value the current code reads differently refuses the check, naming run.json and the field.

What is compared, per attempt: the grasp (its values rounded to 1e-6, as ``benchbin audit``
compares plans), ``success`` and ``reason``; per trial the number of attempts and the stop reason;
and the settled heap (the re-run's manifest against ``heaps/<condition>/<trial>.json`` of the run).
Times, trial uids and a policy's ``info`` may differ freely. Before anything runs, each sampled
heap's objects are drawn again from its seed (no physics): a heap that draws other objects than the
record's trials hold (the object set or the sampler changed since) is a mismatch (``objects``) whose
trials are not re-run, and none of their attempts counts as matching.

The rule. A trial is deterministic given protocol, trial seed, code, and CPU kind and network
dtype. The CPU kind is run.json's ``machine`` (model, architecture and the instruction-set flags
numpy, Embree and oneDNN dispatch on); a run that recorded none (made before run.json held it) is
of an unknown kind. A policy's network dtype is ``plugins.<label>.config.dtype`` (the GQ-CNN and
baseline policies; the re-run's is the policy's ``inference_dtype``; bf16 recorded where this CPU
has no native bf16 re-runs in fp32). Then:

- a policy without a network (no dtype: random, force-closure, the supervisor), and a policy with
  one on the same CPU kind in the same dtype, must match exactly: the heap, every attempt's grasp,
  success and reason, the number of attempts and the stop reason. The first mismatch (trial,
  attempt, field, recorded vs now) fails the check;
- a policy with a network on another (or an unknown) CPU kind, or in another dtype, is judged by
  the share of its attempts whose success matches the record at the same attempt (an attempt one
  side has and the other not does not match), which must be at least ``threshold`` (default 0.8);
  its identical grasps are counted too, for information.

Threads: the re-run runs as the run did, in worker processes of one BLAS/torch thread each when
run.json's ``workers`` is above 1, else in this process (a run that recorded no worker count is
re-run in this process, with a note). Library versions and the git commit are not compared; where
they differ from the record's, the result says so. Errors are typed (``benchbin.errors``) and name the file and field.
"""

from __future__ import annotations

import functools
import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .. import registry
from ..cache import file_sha256
from ..dotted import MISSING, flatten, show
from ..errors import HeapManifestError, InputError, ModelError, ProtocolError, ResultsError
from ..heaps.manifest import read_manifest
from ..heaps.record import differences, manifest_relpath
from ..provenance import git_commit, versions
from ..results.resume import NOT_RESULTS
from ..results.store import load_run, read_meta
from .audit import plan_values
from .executor import run_jobs
from .heap_jobs import HeapSource, selection_from_meta
from .jobs import TrialJob
from .machine import machine_info
from .runner import model_card
from .trial import in_run_dir, run_trial

DEFAULT_TRIALS = 2
DEFAULT_THRESHOLD = 0.8
EXACT, SHARE = "exact", "share"
FIELDS = ("grasp", "success", "reason")  # an attempt's compared fields, in the order they are checked
HEAP_TEXT = 300  # how much of a heap difference a mismatch quotes


# -- what was given -----------------------------------------------------------------------------
@dataclass
class Located:
    runs: list[Path]
    found: str  # what the input is, in words


def _report_runs(folder: Path) -> list[Path] | None:
    """The runs ``folder/summary.json`` (a report) names, each found where its path leads: as
    given (absolute, or from the current folder), from the report folder, from the two folders
    above it (a report in its default place, ``reports/<name>``, names its run from the folder
    holding ``reports/``); a report of one run laid out as a reproduce stage (``report/`` beside
    ``run/``) falls back on that run."""
    summary = folder / "summary.json"
    try:
        data = json.loads(summary.read_text())
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{summary}: not valid JSON ({exc.msg})") from None
    entries = data.get("runs") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not entries:
        raise ResultsError(f"{summary}: runs: missing or empty (a report of benchbin report names its runs there)")
    sibling = folder.parent / "run"
    found = []
    for i, entry in enumerate(entries):
        given = entry.get("path") if isinstance(entry, dict) else None
        if not isinstance(given, str) or not given:
            raise ResultsError(f"{summary}: runs.{i}.path: missing (got {entry!r})")
        # the report's default place is reports/<name> under the folder it was made from
        tried = [Path(given), folder / given, folder.parent / given, folder.parent.parent / given]
        if len(entries) == 1:
            tried.append(sibling)
        hit = next((p for p in tried if (p / "run.json").is_file()), None)
        if hit is None:
            where = ", ".join(str(p) for p in dict.fromkeys(tried))
            raise ResultsError(
                f"{summary}: runs.{i}.path: the run {given!r} is not found (no run.json in {where}); "
                f"give its run folder instead"
            )
        found.append(hit)
    return found


def locate(path: str | Path) -> Located:
    """The run folder(s) behind ``path``: a run folder, a report folder, or a reproduce stage folder."""
    p = Path(path)
    if not p.exists():
        raise ResultsError(f"{p}: no such folder (give a run folder holding run.json, or a report folder)")
    if not p.is_dir():
        raise ResultsError(f"{p}: not a folder (give a run folder holding run.json, or a report folder)")
    if (p / "run.json").is_file():
        return Located([p], f"{p}: a run folder")
    if (p / "run" / "run.json").is_file():
        return Located([p / "run"], f"{p}: a stage folder (run/ and report/); verifying its run {p / 'run'}")
    if (p / "summary.json").is_file():
        runs = _report_runs(p)
        shown = ", ".join(str(r) for r in runs)
        return Located(runs, f"{p}: a report folder of {len(runs)} run{'s' if len(runs) != 1 else ''}: {shown}")
    if (p.parent / "run" / "run.json").is_file() and (p / "report.md").is_file():
        return Located([p.parent / "run"], f"{p}: a report folder; verifying the run beside it, {p.parent / 'run'}")
    raise ResultsError(
        f"{p}: neither a run folder (no run.json) nor a report folder (no summary.json, and no run/ "
        f"beside it holding run.json)"
    )


# -- the CPU kind and the policies' dtypes -------------------------------------------------------
def cpu_kind(machine: dict | None) -> dict | None:
    """The part of run.json's ``machine`` that results depend on (model, architecture, instruction
    sets), or None when the record has none (older runs) or its flags could not be read."""
    if not isinstance(machine, dict) or machine.get("isa") is None:
        return None
    return {"cpu": machine.get("cpu"), "arch": machine.get("arch"), "isa": list(machine["isa"])}


def cpu_text(kind: dict | None) -> str:
    if kind is None:
        return "unknown (the run recorded no CPU)"
    return f"{kind['cpu']} ({kind['arch']}; {' '.join(kind['isa']) or 'no listed flags'})"


@dataclass
class Plan:
    """How one policy is judged."""

    label: str
    policy: str
    recorded_dtype: str | None
    dtype_now: str | None
    rule: str = EXACT
    why: str = ""


def _meta_field(meta: dict, key: str, run_json: Path):
    if key not in meta:
        raise ResultsError(f"{run_json}: {key}: missing (benchbin verify re-runs trial runs; this record has no {key})")
    return meta[key]


def _policy_params(data: dict, run_json: Path, notes: list[str]) -> set[str]:
    """Validate each policy's recorded params with this benchbin (the card checks included); a bf16
    dtype this CPU cannot run becomes fp32 (noted). Returns the dotted paths so changed."""
    changed = set()
    for i, entry in enumerate(data.get("policies") or []):
        if not isinstance(entry, dict):
            continue
        name, params = entry.get("name"), entry.get("params") or {}
        label = entry.get("label") or name
        cls = registry.policies.load(name)
        for _ in range(2):
            try:
                cls.Config.model_validate(params)
                break
            except ValidationError as exc:
                e = exc.errors()[0]
                if tuple(e["loc"]) == ("dtype",) and params.get("dtype") == "bf16":
                    params = {**params, "dtype": "fp32"}
                    entry["params"] = params
                    changed.add(f"policies.{i}.params.dtype")
                    notes.append(
                        f"policy {label!r}: the run planned in bf16; this CPU has no native bf16, so fp32 here"
                    )
                    continue
                where = ".".join(map(str, e["loc"]))
                raise ProtocolError(str(run_json), f"protocol.policies.{i}.params.{where}", e["msg"]) from None
            except ModelError as exc:
                raise ModelError(f"{run_json}: protocol.policies.{i} ({label!r}): {exc}") from None
    return changed


def policy_configs(protocol) -> dict:
    """Each policy's validated config, by label."""
    return {e.key: registry.policies.load(e.name).Config.model_validate(e.params) for e in protocol.policy_entries()}


def _check_cards(protocol, configs: dict, meta: dict, run_json: Path) -> None:
    """Every model card whose sha256 run.json recorded still has it."""
    plugins = meta.get("plugins") or {}
    for entry in protocol.policy_entries():
        recorded = (plugins.get(entry.key) or {}).get("model")
        if not isinstance(recorded, dict) or not recorded.get("sha256"):
            continue
        now = model_card(configs[entry.key])
        if now is None:
            raise ModelError(
                f"{run_json}: plugins.{entry.key}.model.card: the run's model card {recorded.get('card')} "
                f"is not found now"
            )
        if now["sha256"] != recorded["sha256"]:
            raise ModelError(
                f"{now['card']}: sha256 {now['sha256']} differs from the run's (run.json "
                f"plugins.{entry.key}.model.sha256 {recorded['sha256']}, card {recorded.get('card')}): "
                f"the model changed since the run; verify with the model the run used"
            )


def recorded_protocol(meta: dict, run_json: Path, notes: list[str]):
    """The run's protocol as this benchbin reads it, refused (naming run.json and the field) when
    a recorded value reads differently now."""
    from ..protocol.load import validate_protocol
    from ..protocol.resolve import resolve

    if not meta.get("protocol_resolved"):
        raise ResultsError(
            f"{run_json}: protocol_resolved: the record holds the protocol as written, not with the "
            f"defaults it ran with (a run made before protocol versions), so its trials cannot be "
            f"re-run as they ran"
        )
    data = json.loads(json.dumps(_meta_field(meta, "protocol", run_json)))
    if not isinstance(data, dict):
        raise ResultsError(f"{run_json}: protocol: not a mapping")
    ignored = _policy_params(data, run_json, notes)
    protocol = validate_protocol(data, None, str(run_json))
    if not protocol.conditions or not protocol.policies:
        raise ResultsError(f"{run_json}: protocol: not a trial protocol (no conditions or no policies)")
    theirs = flatten({k: v for k, v in data.items() if k not in NOT_RESULTS})
    ours = flatten({k: v for k, v in resolve(protocol).items() if k not in NOT_RESULTS})
    for path, was in theirs.items():
        if path in ignored:
            continue
        now = ours.get(path, MISSING)
        if now != was:
            raise ResultsError(
                f"{run_json}: protocol.{path}: this benchbin reads the recorded protocol differently "
                f"(the record's {show(was)}, now {show(now)}), so the trials would not re-run as they ran"
            )
    added = [p for p, v in ours.items() if p not in theirs and v is not None]
    if added:
        notes.append(
            f"{len(added)} protocol field(s) the record does not hold read with the defaults of its "
            f"version {data.get('benchbin')}: {', '.join(added[:5])}{' ...' if len(added) > 5 else ''}"
        )
    return protocol


# -- the sample and the re-run -------------------------------------------------------------------
def sample_heaps(protocol, trials: list[dict], n: int, seed: int) -> list[tuple[str, int]]:
    """``n`` of the (condition, trial) pairs the finished trials hold (all when fewer), drawn
    with a generator seeded by ``seed``, in the protocol's order."""
    order = {c.name: i for i, c in enumerate(protocol.conditions)}
    pairs = sorted({(t["condition"], t["trial"]) for t in trials}, key=lambda p: (order.get(p[0], len(order)), p[1]))
    k = min(n, len(pairs))
    chosen = np.random.default_rng(seed).choice(len(pairs), size=k, replace=False)
    return [pairs[i] for i in sorted(int(i) for i in chosen)]


def _jobs(protocol, meta: dict, run_json: Path, records: dict, chosen: list[tuple[str, int]]) -> list[TrialJob]:
    """The trial jobs of the sample, each with the recorded seed (and manifest, for a run of recorded heaps)."""
    seeds = _meta_field(meta, "trial_seeds", run_json)
    selection = selection_from_meta(meta)
    sources = {}
    if selection is not None:
        for i, e in enumerate(selection.entries):
            sources[(e.condition, e.trial)] = (i, e)
    jobs = []
    for cond, t in chosen:
        key = f"{cond}/{t}"
        if key not in seeds:
            raise ResultsError(f"{run_json}: trial_seeds.{key}: missing (the run's trials.jsonl has trials of it)")
        source = None
        if selection is not None:
            if (cond, t) not in sources:
                raise ResultsError(f"{run_json}: heaps.manifests: no manifest of trial {key}, which the run holds")
            i, e = sources[(cond, t)]
            path = Path(e.path)
            digest = file_sha256(path) if path.is_file() else None
            if digest != e.sha256:
                state = "is gone" if digest is None else f"changed (sha256 now {digest})"
                raise HeapManifestError(
                    f"{run_json}: heaps.manifests.{i}.path: the heap manifest {path} the run placed {state}; "
                    f"the run's was sha256 {e.sha256}"
                )
            source = HeapSource(e.path, e.sha256, selection.tolerance_m, selection.moved)
        for entry in protocol.policy_entries():
            rec = records.get(f"{key}/{entry.key}")
            if rec is None:
                continue
            if rec[0]["seed"] != seeds[key]:
                raise ResultsError(
                    f"{run_json}: trial_seeds.{key}: {seeds[key]}, but trials.jsonl's record of "
                    f"{key}/{entry.key} has seed {rec[0]['seed']}: the record contradicts itself"
                )
            jobs.append(TrialJob(cond, t, entry.key, int(seeds[key]), heap_source=source))
    return jobs


def drawn_objects(protocol, base_dir: Path, condition: str, seed: int, sets: dict) -> list[str] | None:
    """The objects a sampled heap of ``condition`` gets from ``seed`` (as ``run_trial`` names them),
    drawn without physics; None where the names come from the settled scene (``packed``)."""
    from ..objects import open_object_set
    from ..sim.heap import sample_heap

    cond = next(c for c in protocol.conditions if c.name == condition)
    spec = protocol.objects_for(cond)
    key = spec.model_dump_json()
    if key not in sets:
        sets[key] = open_object_set(spec, base_dir)
    heap = sample_heap(protocol, cond, sets[key].valid_names(), seed)
    if getattr(heap, "scene", None) == "packed":
        return None
    return [sets[key].qualified(n) for n in heap.objects]


def not_rerun(key: str, policy: str, rule: str, recorded: tuple[dict, list[dict]], now: list[str]) -> TrialCheck:
    """The check of a trial whose heap draws other objects now: not re-run, none of its attempts matches."""
    n, was = len(recorded[1]), recorded[0]["objects"]
    gone, new = [o for o in was if o not in now], [o for o in now if o not in was]
    why = "the heap draws other objects now"
    if gone or new:
        why += f" (only in the record: {', '.join(gone) or 'none'}; only now: {', '.join(new) or 'none'})"
    first = Mismatch(key, None, "objects", was, now, f"{why}; not re-run")
    return TrialCheck(key, policy, rule, n, 0, n, 0, 0, None, first, rerun=False)


def verify_task(ctx, job: TrialJob):
    """An executor task: the trial, its attempts, and the inference dtype its policy planned in (the
    policy's ``inference_dtype``, where it has one)."""
    trial, attempts = run_trial(ctx, job)
    try:
        dtype = getattr(ctx.policy(job.policy), "inference_dtype", None)
    except Exception:  # the trial failed before its policy was built; its record says why
        dtype = None
    return trial.to_dict(), [a.to_dict() for a in attempts], dtype


# -- the comparison ------------------------------------------------------------------------------
def attempt_values(a: dict) -> dict:
    return {"grasp": plan_values(a), "success": bool(a["success"]), "reason": a["reason"]}


@dataclass
class Mismatch:
    trial: str  # run key condition/trial/policy
    attempt: int | None  # None: the trial as a whole (its heap, its number of attempts)
    field: str  # objects | heap | grasp | success | reason (an attempt's) | n_attempts | stop_reason (the trial's)
    recorded: object
    now: object
    note: str = ""

    def to_dict(self) -> dict:
        return dict(self.__dict__)

    def text(self, limit: int = 240) -> str:
        """In words, each value's JSON cut at ``limit`` characters (``to_dict`` keeps them whole)."""

        def shown(value) -> str:
            text = json.dumps(value)
            return text if len(text) <= limit else text[: limit - 3] + "..."

        where = f"trial {self.trial}" + (f", attempt {self.attempt}" if self.attempt is not None else "")
        note = f" ({self.note})" if self.note else ""
        return f"{where}, {self.field}: recorded {shown(self.recorded)}, now {shown(self.now)}{note}"


@dataclass
class TrialCheck:
    trial: str
    policy: str  # its label
    rule: str
    attempts_recorded: int
    attempts_now: int
    attempts_compared: int  # the larger of the two counts
    outcomes_matching: int  # attempts whose success matches at the same index
    identical: int  # attempts whose grasp, success and reason all match
    heap: str | None  # how the heap differs (None: the same, or not compared)
    mismatch: Mismatch | None  # the first exact difference (set whatever the rule; it fails only under EXACT)
    error: str | None = None  # the re-run's trial error, first line
    rerun: bool = True  # False: its heap draws other objects now, so it was not re-run

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["mismatch"] = None if self.mismatch is None else self.mismatch.to_dict()
        return out


def compare_trial(
    key: str, policy: str, rule: str, recorded: tuple[dict, list[dict]], now: tuple[dict, list[dict]], heap: str | None
) -> TrialCheck:
    rec_attempts = sorted(recorded[1], key=lambda a: a["attempt"])
    now_attempts = sorted(now[1], key=lambda a: a["attempt"])
    error = (now[0].get("error") or "").splitlines()[0] if now[0].get("error") else None
    first = None
    if heap is not None:
        first = Mismatch(key, None, "heap", str(manifest_relpath(recorded[0]["condition"], recorded[0]["trial"])), heap)
    matching = identical = 0
    for i, (a, b) in enumerate(zip(rec_attempts, now_attempts)):
        va, vb = attempt_values(a), attempt_values(b)
        matching += va["success"] == vb["success"]
        if va == vb:
            identical += 1
        elif first is None:
            f = next(f for f in FIELDS if va[f] != vb[f])
            first = Mismatch(key, i, f, va[f], vb[f])
    n_rec, n_now = len(rec_attempts), len(now_attempts)
    if first is None and n_rec != n_now:
        first = Mismatch(key, None, "n_attempts", n_rec, n_now)
    if first is None and recorded[0].get("stop_reason") != now[0].get("stop_reason"):
        first = Mismatch(key, None, "stop_reason", recorded[0].get("stop_reason"), now[0].get("stop_reason"))
    if first is not None and error:
        first.note = f"the re-run's trial ended with an error: {error}"
    return TrialCheck(key, policy, rule, n_rec, n_now, max(n_rec, n_now), matching, identical, heap, first, error)


@dataclass
class PolicyRow:
    label: str
    policy: str
    rule: str
    why: str
    recorded_dtype: str | None
    dtype_now: str | None
    threshold: float
    checks: list[TrialCheck] = field(default_factory=list)

    def _sum(self, name: str) -> int:
        return sum(getattr(c, name) for c in self.checks)

    @property
    def share(self) -> float | None:
        n = self._sum("attempts_compared")
        return None if n == 0 else self._sum("outcomes_matching") / n

    @property
    def first_mismatch(self) -> Mismatch | None:
        return next((c.mismatch for c in self.checks if c.mismatch is not None), None)

    @property
    def ok(self) -> bool:
        if self.rule == EXACT:
            return self.first_mismatch is None
        return self.share is None or self.share >= self.threshold

    def to_dict(self) -> dict:
        first = self.first_mismatch
        return {
            "label": self.label,
            "policy": self.policy,
            "rule": self.rule,
            "why": self.why,
            "recorded_dtype": self.recorded_dtype,
            "dtype_now": self.dtype_now,
            "trials": len(self.checks),
            "attempts_recorded": self._sum("attempts_recorded"),
            "attempts_now": self._sum("attempts_now"),
            "attempts_compared": self._sum("attempts_compared"),
            "outcomes_matching": self._sum("outcomes_matching"),
            "identical": self._sum("identical"),
            "share": self.share,
            "threshold": self.threshold if self.rule == SHARE else None,
            "heaps_differing": sum(1 for c in self.checks if c.heap is not None),
            "first_mismatch": None if first is None else first.to_dict(),
            "ok": self.ok,
        }


@dataclass
class VerifyResult:
    run: str
    name: str
    seed: int
    heaps: list[str]  # the sampled condition/trial pairs
    cpu_recorded: dict | None
    cpu_here: dict | None
    rows: list[PolicyRow]
    notes: list[str]
    checks: list[TrialCheck]

    @property
    def same_cpu(self) -> bool | None:
        if self.cpu_recorded is None:
            return None
        return self.cpu_recorded == self.cpu_here

    @property
    def first_mismatch(self) -> Mismatch | None:
        """The first exact difference of a policy judged exactly, in the order the trials ran."""
        exact = {r.label for r in self.rows if r.rule == EXACT}
        return next((c.mismatch for c in self.checks if c.mismatch is not None and c.policy in exact), None)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows)

    def to_dict(self) -> dict:
        first = self.first_mismatch
        return {
            "ok": self.ok,
            "run": self.run,
            "name": self.name,
            "seed": self.seed,
            "heaps": self.heaps,
            "trials": [c.trial for c in self.checks],
            "cpu": {"recorded": self.cpu_recorded, "here": self.cpu_here, "same": self.same_cpu},
            "policies": [r.to_dict() for r in self.rows],
            "first_mismatch": None if first is None else first.to_dict(),
            "checks": [c.to_dict() for c in self.checks],
            "notes": self.notes,
        }


def _plans(protocol, configs: dict, meta: dict) -> dict[str, Plan]:
    """Each policy's recorded network dtype (``plugins.<label>.config.dtype``) and its config's now."""
    plugins = meta.get("plugins") or {}
    out = {}
    for entry in protocol.policy_entries():
        recorded = ((plugins.get(entry.key) or {}).get("config") or {}).get("dtype")
        now = configs[entry.key].model_dump(mode="json").get("dtype")
        out[entry.key] = Plan(entry.key, entry.name, recorded, now)
    return out


def _judge(plan: Plan, same_cpu: bool | None) -> None:
    if plan.recorded_dtype is None and plan.dtype_now is None:
        plan.rule, plan.why = EXACT, "no network"
    elif plan.recorded_dtype is None:
        plan.rule, plan.why = SHARE, f"the run recorded no dtype ({plan.dtype_now} now)"
    elif plan.recorded_dtype != plan.dtype_now:
        plan.rule, plan.why = SHARE, f"dtype {plan.recorded_dtype} recorded, {plan.dtype_now} now"
    elif same_cpu is None:
        plan.rule, plan.why = SHARE, "the run's CPU kind is unknown"
    elif not same_cpu:
        plan.rule, plan.why = SHARE, "another CPU kind"
    else:
        plan.rule, plan.why = EXACT, f"same CPU kind and dtype ({plan.dtype_now})"


def _heap_difference(run_dir: Path, rerun_dir: Path, cond: str, trial: int) -> tuple[str | None, str | None]:
    """(how the re-run's heap differs from the recorded one, or None; a note when it was not compared)."""
    rel = manifest_relpath(cond, trial)
    if not (run_dir / rel).is_file():
        return None, f"{cond}/{trial}: the run holds no heap manifest ({rel}); heap not compared"
    if not (rerun_dir / rel).is_file():
        return None, None  # the re-run failed before its heap settled: its trial record shows it
    try:
        recorded = read_manifest(run_dir / rel)
    except HeapManifestError as exc:
        return None, f"heap not compared: {exc}"
    diff = differences(recorded, read_manifest(rerun_dir / rel))
    if not diff:
        return None, None
    text = "; ".join(diff[:3])
    return (text if len(text) <= HEAP_TEXT else text[: HEAP_TEXT - 3] + "..."), None


def verify_run(
    run_dir: str | Path,
    trials: int = DEFAULT_TRIALS,
    seed: int = 0,
    threshold: float = DEFAULT_THRESHOLD,
    on_trial=None,
) -> VerifyResult:
    """Re-run a sample of ``run_dir``'s trials and compare them with the record (module docstring).
    ``on_trial(check)`` is told of each trial compared."""
    if trials < 1:
        raise InputError(f"--trials must be at least 1 (got {trials})")
    if not 0.0 <= threshold <= 1.0:
        raise InputError(f"--threshold must be between 0 and 1 (got {threshold})")
    run_dir = Path(run_dir)
    run_json = run_dir / "run.json"
    meta = read_meta(run_dir)
    notes: list[str] = []
    protocol = recorded_protocol(meta, run_json, notes)
    configs = policy_configs(protocol)
    _check_cards(protocol, configs, meta, run_json)
    from ..backends.heap.backend import HeapBackend

    if not issubclass(registry.backends.load(protocol.backend.name), HeapBackend):
        raise InputError(
            f"{run_json}: protocol.backend.name: benchbin verify re-runs trials in a simulator; backend "
            f"{protocol.backend.name!r} is not one (a rig's trials cannot be re-run)"
        )
    run = load_run(run_dir)
    if not run.trials:
        raise ResultsError(f"{run_dir / 'trials.jsonl'}: no finished trial to verify")
    by_uid: dict[str, list] = {}
    for a in run.attempts:
        by_uid.setdefault(a["trial_uid"], []).append(a)
    records = {t["run_key"]: (t, by_uid.get(t["trial_uid"], [])) for t in run.trials}
    chosen = sample_heaps(protocol, run.trials, trials, seed)
    jobs = _jobs(protocol, meta, run_json, records, chosen)

    cpu_recorded, cpu_here = cpu_kind(meta.get("machine")), cpu_kind(machine_info())
    same_cpu = None if cpu_recorded is None else cpu_recorded == cpu_here
    if cpu_recorded is None:
        notes.append(
            "the run recorded no CPU kind (run.json has no machine): the learned policies are compared by share"
        )
    plans = _plans(protocol, configs, meta)

    protocol_dir = Path(str(meta.get("protocol_file") or "")).parent
    if not str(meta.get("protocol_file") or "") or not protocol_dir.is_dir():
        protocol_dir = Path.cwd()
        notes.append(f"the run's protocol folder is gone: relative paths are read from {protocol_dir}")
    for plan in plans.values():
        _judge(plan, same_cpu)
    heaps: dict = {}
    checks: dict[str, TrialCheck] = {}
    # a sampled heap that draws other objects now (another object set, another sampler) is a
    # mismatch found without physics: its trials are not re-run
    sets: dict = {}
    drawn = {
        (j.condition, j.trial): drawn_objects(protocol, protocol_dir, j.condition, j.seed, sets)
        for j in jobs
        if j.heap_source is None
    }
    stale = {
        pair
        for pair, names in drawn.items()
        if names is not None
        and any(
            records[f"{pair[0]}/{pair[1]}/{e.key}"][0]["objects"] != names
            for e in protocol.policy_entries()
            if f"{pair[0]}/{pair[1]}/{e.key}" in records
        )
    }
    for job in jobs:
        if (job.condition, job.trial) in stale:
            plan = plans[job.policy]
            checks[job.key] = not_rerun(
                job.key, job.policy, plan.rule, records[job.key], drawn[(job.condition, job.trial)]
            )
            if on_trial is not None:
                on_trial(checks[job.key])
    to_run = [j for j in jobs if (j.condition, j.trial) not in stale]
    # the run's threading: worker processes of one thread each, or trials in its own process
    recorded_workers = meta.get("workers")
    pool = 2 if isinstance(recorded_workers, int) and recorded_workers > 1 else 1
    if recorded_workers is None:
        notes.append(
            "the run did not record its worker count: trials re-run in this process, whose thread count may differ"
        )
    with tempfile.TemporaryDirectory(prefix="benchbin-verify-") as tmp:
        task = functools.partial(in_run_dir, task=verify_task, run_dir=tmp)
        for trial, attempts, dtype in run_jobs(protocol, protocol_dir, to_run, pool, task=task):
            plan = plans[trial["policy"]]
            if dtype is not None:  # what the policy says it planned in
                plan.dtype_now = dtype
                _judge(plan, same_cpu)
            pair = (trial["condition"], trial["trial"])
            if pair not in heaps:  # its manifest is written when its first trial's heap has settled
                heaps[pair], note = _heap_difference(run_dir, Path(tmp), *pair)
                if note:
                    notes.append(note)
            key = trial["run_key"]
            checks[key] = compare_trial(key, plan.label, plan.rule, records[key], (trial, attempts), heaps[pair])
            if on_trial is not None:
                on_trial(checks[key])
    rows = {
        label: PolicyRow(label, p.policy, p.rule, p.why, p.recorded_dtype, p.dtype_now, threshold)
        for label, p in plans.items()
    }
    ordered = [checks[j.key] for j in jobs]  # the sample's order, whatever order the trials finished in
    for check in ordered:
        rows[check.policy].checks.append(check)
    recorded_versions, now_versions = meta.get("versions") or {}, versions()
    changed = [
        f"{k} {recorded_versions[k]} -> {now_versions.get(k)}"
        for k in recorded_versions
        if recorded_versions[k] != now_versions.get(k)
    ]
    if changed:
        notes.append(f"library versions differ from the run's: {', '.join(changed)}")
    commit = git_commit()
    if meta.get("git_commit") and commit and meta["git_commit"] != commit:
        notes.append(f"the run was made at commit {meta['git_commit']}, this is {commit}")
    return VerifyResult(
        str(run_dir),
        str(meta.get("name")),
        seed,
        [f"{c}/{t}" for c, t in chosen],
        cpu_recorded,
        cpu_here,
        [r for r in rows.values() if r.checks],
        notes,
        ordered,
    )


def verify_text(result: VerifyResult) -> str:
    """The per-policy summary, the first mismatch, the notes and the verdict."""
    same = {True: "the same kind", False: "another kind", None: "the kind cannot be compared"}[result.same_cpu]
    n_runs = sum(1 for c in result.checks if c.rerun)
    lines = [
        f"verify of {result.name} ({result.run}): {len(result.heaps)} heap(s) drawn with seed {result.seed} "
        f"({', '.join(result.heaps)}), {len(result.checks)} trial(s), {n_runs} re-run",
        f"CPU: recorded {cpu_text(result.cpu_recorded)}; here {cpu_text(result.cpu_here)}: {same}",
        "",
        "| policy | dtype (recorded / now) | rule | trials | attempts (recorded / now) | outcomes matching | "
        "identical | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in result.rows:
        d = r.to_dict()
        dtype = "-" if r.recorded_dtype is None and r.dtype_now is None else f"{r.recorded_dtype} / {r.dtype_now}"
        share = "n/a" if r.share is None else f"{r.share:.1%}"
        if r.rule == EXACT:
            verdict = "as recorded" if r.ok else "MISMATCH"
        else:
            verdict = f"{'ok' if r.ok else 'BELOW'} (threshold {r.threshold:.0%})"
        lines.append(
            f"| {r.label} | {dtype} | {r.rule}: {r.why} | {d['trials']} | {d['attempts_recorded']} / "
            f"{d['attempts_now']} | {d['outcomes_matching']} of {d['attempts_compared']} ({share}) | "
            f"{d['identical']} | {verdict} |"
        )
    first = result.first_mismatch
    failed = [f"first mismatch: {first.text()}"] if first is not None else []
    for r in result.rows:
        if r.rule == SHARE and not r.ok:
            failed.append(
                f"{r.label}: {r.share:.1%} of its attempts match the record's outcome, below {r.threshold:.0%}"
                + (f"; first difference: {r.first_mismatch.text()}" if r.first_mismatch is not None else "")
            )
    if failed:
        lines += ["", *failed]
    if result.notes:
        lines += [""] + [f"note: {n}" for n in result.notes]
    lines += [
        "",
        "verified: the re-run matches the record" if result.ok else "NOT verified: the re-run differs from the record",
    ]
    return "\n".join(lines)
