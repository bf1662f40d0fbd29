"""A run folder as pandas tables: ``benchbin.load_run(path)`` -> ``Run`` with ``.attempts``,
``.trials`` (DataFrames) and ``.meta`` (run.json), for notebooks and for the report.

Records are read through the result store (a torn last line or the attempts of a trial whose
record never arrived are left out, as everywhere else), checked for the fields the report needs,
and flattened: the plan's fields become ``center_u_px``, ``center_v_px``, ``angle_rad``,
``depth_m``, ``width_m``; an attempt's ``info`` stays a dict column and its optional
``model_verdict`` (the quasi-static model's verdict of the same grasp, see ``MODEL_VERDICT``) gets
a column of its own; every attempt carries its trial's heap ``seed`` (the key that pairs policies).
``Run.problems`` lists what is missing from an incomplete folder.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ResultsError
from ..versions import PROTOCOL_VERSIONS
from .store import RUN_FORMAT, RunData
from .store import load_run as load_records

# The optional attempt field the model-agreement table reads: ``info.model_verdict`` = true when
# the quasi-static (wrench-space) model accepts the grasp that was executed, false when it rejects
# it; absent when the backend did not judge it.
MODEL_VERDICT = "model_verdict"

ATTEMPT_FIELDS = (
    "run_key",
    "trial_uid",
    "condition",
    "trial",
    "policy",
    "attempt",
    "q",
    "plan_time_s",
    "success",
    "reason",
    "objects_before",
    "objects_after",
)
TRIAL_FIELDS = (
    "run_key",
    "trial_uid",
    "condition",
    "trial",
    "policy",
    "seed",
    "n_objects_initial",
    "n_objects_remaining",
    "n_attempts",
    "n_successes",
    "stop_reason",
)
META_FIELDS = (
    ("protocol",),
    ("protocol", "conditions"),
    ("protocol", "policies"),
    ("protocol", "timing"),
    ("protocol", "timing", "robot_cycle_s"),
)
_PLAN_COLUMNS = ("center_u_px", "center_v_px", "angle_rad", "depth_m", "width_m")


@dataclass
class Run:
    """One run folder. ``attempts`` and ``trials`` are DataFrames (one row per record);
    ``records`` the store's raw dicts; ``problems`` what an incomplete folder lacks."""

    path: Path
    meta: dict
    attempts: "object"
    trials: "object"
    records: RunData
    problems: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.meta.get("name") or self.path.name

    @property
    def protocol(self) -> dict:
        return self.meta["protocol"]

    def policy_labels(self) -> list[str]:
        return [p["label"] or p["name"] for p in self.protocol["policies"]]

    def condition_names(self) -> list[str]:
        return [c["name"] for c in self.protocol["conditions"]]


def _check_meta(path: Path, meta: dict) -> None:
    f = path / "run.json"
    fmt = meta.get("format", RUN_FORMAT)
    if fmt != RUN_FORMAT:
        raise ResultsError(f"{f}: format: this benchbin reads run format {RUN_FORMAT} (got {fmt!r})")
    if meta.get("kind") is not None:
        raise ResultsError(f"{f}: kind: not a trial run (got {meta['kind']!r})")
    for keys in META_FIELDS:
        node = meta
        for k in keys:
            if not isinstance(node, dict) or k not in node:
                raise ResultsError(f"{f}: field {'.'.join(keys)} is missing")
            node = node[k]
    version = meta["protocol"].get("benchbin")
    if version not in PROTOCOL_VERSIONS:
        raise ResultsError(
            f"{f}: protocol.benchbin: this benchbin reads protocol versions "
            f"{', '.join(map(str, PROTOCOL_VERSIONS))} (got {version!r})"
        )


def _check_records(path: Path, name: str, records: list[dict], fields: tuple[str, ...]) -> None:
    for n, r in enumerate(records, 1):
        missing = [k for k in fields if k not in r]
        if missing:
            raise ResultsError(
                f"{path / name}: record {n} ({r.get('run_key', 'no run_key')}) has no field {missing[0]!r}"
            )


def _problems(path: Path, data: RunData, conditions: list[str], policies: list[str]) -> list[str]:
    out = []
    for fname in ("trials.jsonl", "attempts.jsonl"):
        if not (path / fname).exists():
            out.append(f"{fname} is missing")
    for t in data.trials:
        if t["condition"] not in conditions:
            raise ResultsError(
                f"{path / 'trials.jsonl'}: trial {t['run_key']}: condition {t['condition']!r} is not "
                f"one of the run's protocol ({', '.join(conditions)})"
            )
        if t["policy"] not in policies:
            raise ResultsError(
                f"{path / 'trials.jsonl'}: trial {t['run_key']}: policy {t['policy']!r} is not one of "
                f"the run's protocol ({', '.join(policies)})"
            )
    if data.meta.get("sequential") is not None:
        return out  # a sequential run stops once resolved: trials it did not need are not missing
    done = {t["run_key"] for t in data.trials}
    expected = [
        f"{c['name']}/{i}/{p}"
        for c in data.meta["protocol"]["conditions"]
        for i in range(c["trials"])
        for p in policies
    ]
    if data.meta.get("heaps"):  # a run of recorded heaps (benchbin/heaps/replay.py): its manifests are its trials
        expected = [f"{m['condition']}/{m['trial']}/{p}" for m in data.meta["heaps"]["manifests"] for p in policies]
    missing = [k for k in expected if k not in done]
    if missing:
        shown = ", ".join(missing[:8]) + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
        out.append(
            f"{len(missing)} of {len(expected)} trials missing ({shown}); finish with "
            f"`benchbin run PROTOCOL --out {path} --resume`"
        )
    return out


def _verdict(a: dict, path: Path):
    v = (a.get("info") or {}).get(MODEL_VERDICT)
    if v is None or isinstance(v, bool):
        return v
    raise ResultsError(
        f"{path / 'attempts.jsonl'}: attempt {a['attempt']} of {a['run_key']}: info.{MODEL_VERDICT} "
        f"must be true or false (got {v!r})"
    )


def load_run(path: str | Path) -> Run:
    """Read a run folder into DataFrames. Raises ``ResultsError`` (naming the file and field) for a
    folder that is no run, a run of another format or protocol schema version, or records without
    the fields the report needs; an incomplete run loads, with ``problems`` saying what is missing."""
    import pandas as pd

    path = Path(path)
    data = load_records(path)
    _check_meta(path, data.meta)
    _check_records(path, "trials.jsonl", data.trials, TRIAL_FIELDS)
    _check_records(path, "attempts.jsonl", data.attempts, ATTEMPT_FIELDS)
    policies = [p["label"] or p["name"] for p in data.meta["protocol"]["policies"]]
    conditions = [c["name"] for c in data.meta["protocol"]["conditions"]]
    problems = _problems(path, data, conditions, policies)
    seed_of = {t["trial_uid"]: t["seed"] for t in data.trials}
    rows = []
    for a in data.attempts:
        plan = a.get("plan") or {}
        center = plan.get("center_px") or [None, None]
        row = {k: a.get(k) for k in ATTEMPT_FIELDS}
        row.update(
            seed=seed_of[a["trial_uid"]],
            n_lifted=a.get("n_lifted"),
            exec_time_s=a.get("exec_time_s"),
            error=a.get("error"),
            center_u_px=center[0],
            center_v_px=center[1],
            angle_rad=plan.get("angle_rad"),
            depth_m=plan.get("depth_m"),
            width_m=plan.get("width_m"),
            model_verdict=_verdict(a, path),
            info=a.get("info") or {},
        )
        rows.append(row)
    acols = list(ATTEMPT_FIELDS) + ["seed", "n_lifted", "exec_time_s", "error", *_PLAN_COLUMNS, MODEL_VERDICT, "info"]
    attempts = pd.DataFrame(rows, columns=acols)
    for col in ("q", "plan_time_s", "exec_time_s", *_PLAN_COLUMNS):
        attempts[col] = attempts[col].astype(float)
    attempts["success"] = attempts["success"].astype(bool)
    tcols = list(TRIAL_FIELDS) + ["objects", "wall_s", "error", "info"]
    trials = pd.DataFrame([{k: t.get(k) for k in tcols} for t in data.trials], columns=tcols)
    return Run(path, data.meta, attempts, trials, data, problems)
