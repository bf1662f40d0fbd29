"""Ranking agreement across judges (``benchbin agreement --ranking``): do runs of one protocol under
different judges (simulator backends, ``execution: dynamic`` or ``quasi_static``), or a run and
the paper's published real-robot table, rank the policies the same way?

The runs must be of the same design: the same conditions (name, heap, trials, objects), the same
policies (label, plugin name, params), the same objects and stop rule, every trial recorded, and
the same heap seed in every (condition, trial) slot (the same protocol seed gives the same heaps in
each slot, so a slot is one heap met by every policy under every judge); anything else is refused,
naming the run folder and what differs. Each candidate is compared with the reference (a run, or
``paper:table2`` / ``paper:table3``) per condition, on the policies that have a value under both:
the measures of ``ranking.py`` with 95 % percentile intervals of a cluster bootstrap over the
condition's trial slots (heaps), one draw of slots serving every policy and every run (the design is
paired), seeded by the report seed and the condition's name; and per policy pair each judge's
paired difference with the report's interval for it (``bootstrap.paired_difference_interval``):
whether the judge resolves that ordering (the interval excludes 0).

With a published table there are no heaps to resample: the reference's values stay fixed and only
the candidates' slots are resampled. Its policies and conditions are matched as the report matches
them (``paper.py``): a condition by its heap count, a policy by the first candidate's
``report.paper_policies`` or its plugin name (``force-closure``, ``dexnet-2.0``, ``dexnet-2.1``
with its ``eps``). A policy the table has no row for (or no value: the paper prints no AP for force
closure) is left out of that condition's comparison with a note; so is a condition whose heap count
the table has no column for; two policies that map to one row, or nothing left to compare, are
refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import numpy as np

from ..errors import InputError
from .bootstrap import metric_replicates, paired_difference_interval, resample_counts
from .cells import build_cells
from .metric_registry import METRIC, NAMES, Metric
from .paper import PAPER_TABLES, PAPER_TITLES, paper_row_name, paper_values
from .ranking import MEASURES, Measure, measure
from .robust_verdicts import robust_verdicts
from .stats import LEVEL, percentile_interval, seeded_rng

PAPER_PREFIX = "paper:"
PAPER_REFERENCES = tuple(f"{PAPER_PREFIX}{t}" for t in ("table2", "table3"))  # the real-robot tables
METRIC_ALIASES = {"success": "success_rate"}  # what ``--metric`` also accepts
INTERVAL_METHOD = "percentile cluster bootstrap over the trial slots (heaps) of the condition"
RESAMPLED_RUNS = (
    "each condition's trial slots (heaps), drawn with replacement; one draw serves every policy and "
    "every run, since a slot holds the same heap under every judge"
)
RESAMPLED_PAPER = (
    "the candidate runs' trial slots (heaps) only: the reference is a published table, with no heaps "
    "to resample, so its values are held fixed"
)


def metric_of(name: str) -> Metric:
    """The registry's metric for a ``--metric`` name (``success`` is short for ``success_rate``)."""
    key = METRIC_ALIASES.get(name, name)
    if key not in METRIC:
        known = ", ".join([*METRIC_ALIASES, *NAMES])
        raise InputError(f"--metric: unknown metric {name!r} (known: {known})")
    return METRIC[key]


def paper_table_of(reference: str) -> str:
    """``paper:table2`` -> ``table2``; an InputError for a table the paper has no real-robot results in."""
    table = reference[len(PAPER_PREFIX) :]
    if reference not in PAPER_REFERENCES or table not in PAPER_TABLES:
        raise InputError(f"--reference {reference!r}: no such published table (known: {', '.join(PAPER_REFERENCES)})")
    return table


def judge_of(run) -> str:
    """How a run judged its grasps: its backend and execution (``pybullet, dynamic``)."""
    backend = run.protocol.get("backend") or {}
    return f"{backend.get('name', 'unknown backend')}, {backend.get('execution', 'dynamic')}"


def _by_key(items: list, key) -> dict:
    return {key(x): x for x in items}


def policy_entries(run) -> dict[str, dict]:
    return _by_key(run.protocol["policies"], lambda p: p.get("label") or p["name"])


def conditions_of(run) -> dict[str, dict]:
    return _by_key(run.protocol["conditions"], lambda c: c["name"])


def design_differs(run, base, field: str, got, want) -> InputError:
    """The refusal naming the first field that differs (a nested dict's key by its dotted path)."""
    while isinstance(got, dict) and isinstance(want, dict):
        key = next((k for k in sorted({*got, *want}, key=str) if got.get(k) != want.get(k)), None)
        if key is None:
            break
        field, got, want = f"{field}.{key}", got.get(key), want.get(key)
    return InputError(
        f"{run.path}: {field}: {got!r} differs from {want!r} in {base.path}: a ranking compares one "
        "design (the same heaps and policies) under different judges"
    )


def check_same_design(runs) -> dict[str, list[tuple[int, int]]]:
    """The (trial, heap seed) slots of each condition, after checking that ``runs`` (``frames.Run``,
    the first one the standard) are one design: complete, the same conditions, policies, objects
    and stop rule, every (condition, policy) with the same trials, each slot with the same heap
    seed. Raises InputError naming the run folder, the field and both values."""
    base = runs[0]
    for run in runs:
        if run.problems:
            raise InputError(
                f"{run.path}: incomplete run ({'; '.join(run.problems)}): a ranking compares every "
                "trial slot under every judge"
            )
    base_conds, base_pols = conditions_of(base), policy_entries(base)
    for run in runs[1:]:
        conds, pols = conditions_of(run), policy_entries(run)
        if sorted(conds) != sorted(base_conds):
            raise design_differs(run, base, "conditions", sorted(conds), sorted(base_conds))
        for name, cond in base_conds.items():
            for key in ("heap", "trials", "objects"):
                if conds[name].get(key) != cond.get(key):
                    raise design_differs(run, base, f"conditions.{name}.{key}", conds[name].get(key), cond.get(key))
        for key in ("objects", "stop"):
            if run.protocol.get(key) != base.protocol.get(key):
                raise design_differs(run, base, key, run.protocol.get(key), base.protocol.get(key))
        if sorted(pols) != sorted(base_pols):
            raise design_differs(run, base, "policies (labels)", sorted(pols), sorted(base_pols))
        for label, entry in base_pols.items():
            for key in ("name", "params"):
                if pols[label].get(key) != entry.get(key):
                    raise design_differs(run, base, f"policies.{label}.{key}", pols[label].get(key), entry.get(key))
    slots: dict[str, list[tuple[int, int]]] = {}
    for cond in base_conds:
        first, first_where = None, None
        for run in runs:
            trials = run.trials[run.trials["condition"] == cond]
            for pol in base_pols:
                t = trials[trials["policy"] == pol].sort_values(["trial", "trial_uid"])
                got = [(int(i), int(s)) for i, s in zip(t["trial"], t["seed"])]
                where = f"{run.path}: condition {cond!r}, policy {pol!r}"
                indices = [i for i, _ in got]
                if len(set(indices)) != len(indices):
                    twice = sorted({i for i in indices if indices.count(i) > 1})
                    raise InputError(f"{where}: trial {twice[0]} is recorded more than once")
                if first is None:
                    first, first_where = got, where
                    continue
                want = [i for i, _ in first]
                if indices != want:
                    missing = sorted(set(want) - set(indices))
                    extra = sorted(set(indices) - set(want))
                    what = f"trials {missing} are missing" if missing else f"trials {extra} are extra"
                    raise InputError(f"{where}: {what} against {first_where}: every judge must meet every heap")
                for (i, s), (_, s0) in zip(got, first):
                    if s != s0:
                        raise InputError(
                            f"{where}, trial {i}: heap seed {s} differs from {s0} ({first_where}): not the same "
                            f"heaps (protocol seeds {run.protocol.get('seed')!r} and "
                            f"{runs[0].protocol.get('seed')!r})"
                        )
        slots[cond] = first or []
    return slots


@dataclass
class _Judge:
    name: str
    path: str | None
    judge: str
    index: int | None  # the run's index, None for a published table

    def info(self) -> dict:
        return {"name": self.name, "path": self.path, "judge": self.judge}


def _finite(v) -> bool:
    return v is not None and np.isfinite(v)


def _measure_json(point: Measure, ci, defined: int | None) -> dict:
    return {
        "value": point.value if point.defined else None,
        "reason": point.reason,
        "ci": None if ci is None else [float(ci[0]), float(ci[1])],
        "replicates_defined": defined,
    }


def _difference(values: dict, a: str, b: str, cells, metric: Metric, counts) -> dict:
    """One judge's paired difference a - b with its interval (None for a table or a single trial)."""
    d = float(values[a] - values[b])
    ci = None
    if cells is not None and counts is not None:
        ci = paired_difference_interval(metric, cells[a], cells[b], counts)
    resolved = None if cells is None else bool(ci is not None and (ci[0] > 0 or ci[1] < 0))
    return {"difference": d, "ci": None if ci is None else [float(ci[0]), float(ci[1])], "resolved": resolved}


def ranking_of_runs(
    runs,
    names: list[str],
    reference: int | str = 0,
    metric: str = "success_rate",
    bootstrap: int = 2000,
    seed: int = 0,
) -> dict:
    """The ranking agreement of loaded runs (``frames.Run``, named ``names``) with the reference:
    ``reference`` is the index of the reference run, or ``paper:table2`` / ``paper:table3``; every
    other run is a candidate. Returns the JSON structure ``benchbin agreement --ranking --json``
    prints (``judge_ranking_text.ranking_markdown`` renders it)."""
    m = metric_of(metric)
    if bootstrap < 1:
        raise InputError(f"--bootstrap: must be at least 1 (got {bootstrap})")
    table = paper_table_of(reference) if isinstance(reference, str) else None
    if table is None and not (isinstance(reference, int) and 0 <= reference < len(runs)):
        raise InputError(f"reference: not one of the {len(runs)} runs (got {reference!r})")
    order = list(range(len(runs))) if table else [reference] + [i for i in range(len(runs)) if i != reference]
    cand_idx = order if table else order[1:]
    if not cand_idx:
        raise InputError(
            "a ranking needs a run to compare with the reference: give at least two run folders, or one "
            f"with --reference {PAPER_REFERENCES[0]}"
        )
    slots = check_same_design([runs[i] for i in order])
    base = runs[order[0]]
    policies = base.policy_labels()
    entries = policy_entries(base)
    ref = (
        _Judge(reference, None, f"published real-robot results, {PAPER_TITLES[table]}", None)
        if table
        else _Judge(names[reference], str(runs[reference].path), judge_of(runs[reference]), reference)
    )
    cands = [_Judge(names[i], str(runs[i].path), judge_of(runs[i]), i) for i in cand_idx]
    notes: list[str] = []
    judges = ([] if table else [ref]) + cands
    for a, b in combinations(judges, 2):
        if a.judge == b.judge:
            notes.append(
                f"{a.name} and {b.name} have the same backend and execution ({a.judge}): they compare "
                "one judge with itself (or two of its versions or settings)"
            )
    paper_rows: dict[str, str | None] = {}
    if table:
        mapping = (base.protocol.get("report") or {}).get("paper_policies") or {}
        paper_rows = {p: paper_row_name(entries[p], mapping) for p in policies}
        holders: dict[str, list[str]] = {}
        for p, row in paper_rows.items():
            if row is not None:
                holders.setdefault(row, []).append(p)
        for row, pols in holders.items():
            if len(pols) > 1:
                raise InputError(
                    f"{base.path}: policies {pols} all map to the paper's row {row!r}: one published value "
                    "cannot stand for several policies (map them with report.paper_policies)"
                )
        unmapped = [p for p, row in paper_rows.items() if row is None]
        if unmapped:
            notes.append(
                f"no row of the paper's {table} for {', '.join(unmapped)} (mapped by report.paper_policies or "
                "the plugin name): left out of every comparison"
            )
    cells = {i: build_cells(runs[i], names[i], lambda p: p) for i in cand_idx + ([] if table else [reference])}
    conds_out = []
    for cond_name, cond in conditions_of(base).items():
        n_slots = len(slots[cond_name])
        if n_slots == 0:
            notes.append(f"condition {cond_name}: no trial recorded: left out")
            continue
        if table:
            paper_cells = {p: paper_values(table, paper_rows[p], cond) for p in policies}
            if all(v is None for v in paper_cells.values()):
                count = (cond.get("heap") or {}).get("count")
                notes.append(f"condition {cond_name}: the paper's {table} has no column for heaps of {count}: left out")
                continue
        counts = resample_counts(seeded_rng(seed, "ranking", cond_name), n_slots, bootstrap) if n_slots >= 2 else None
        if counts is None:
            notes.append(f"condition {cond_name}: one trial slot: no interval (one heap says nothing of the spread)")
        values: dict[str, dict[str, float | None]] = {}
        reps: dict[str, dict[str, np.ndarray]] = {}
        reasons: dict[str, dict[str, str]] = {}
        for j in judges:
            cs = {p: cells[j.index][(cond_name, p)] for p in policies}
            values[j.name] = {p: m.value(cs[p]) for p in policies}
            reasons[j.name] = {p: m.undefined_reason(cs[p]) for p in policies if values[j.name][p] is None}
            if counts is not None:
                reps[j.name] = {p: metric_replicates(m, cs[p], counts) for p in policies}
        if table:
            values[ref.name] = {p: None if paper_cells[p] is None else paper_cells[p][m.name] for p in policies}
            reasons[ref.name] = {
                p: ("no row in the paper's table" if paper_rows[p] is None else f"the paper prints no {m.short}")
                for p in policies
                if values[ref.name][p] is None
            }
        ref_cells = None if table else {p: cells[reference][(cond_name, p)] for p in policies}
        ref_pairs: dict[tuple[str, str], dict] = {}
        comparisons = []
        for c in cands:
            included = [p for p in policies if _finite(values[ref.name][p]) and _finite(values[c.name][p])]
            left_out = [
                {
                    "policy": p,
                    "why": "; ".join(
                        f"{j.name}: {reasons[j.name].get(p, 'no value')}"
                        for j in (ref, c)
                        if not _finite(values[j.name][p])
                    ),
                }
                for p in policies
                if p not in included
            ]
            r_point = np.array([values[ref.name][p] for p in included], dtype=float)
            c_point = np.array([values[c.name][p] for p in included], dtype=float)
            measures = {}
            for meas in MEASURES:
                point = measure(meas, r_point, c_point)
                ci, defined = None, None
                if counts is not None and included:
                    c_rep = np.column_stack([reps[c.name][p] for p in included])
                    r_rep = (
                        np.broadcast_to(r_point, c_rep.shape)
                        if table
                        else np.column_stack([reps[ref.name][p] for p in included])
                    )
                    star = meas.rows(r_rep, c_rep)
                    defined = int(np.count_nonzero(np.isfinite(star)))
                    ci = percentile_interval(star) if point.defined else None
                measures[meas.key] = _measure_json(point, ci, defined)
            cand_cells = {p: cells[c.index][(cond_name, p)] for p in policies}
            pairs = []
            for a, b in combinations(included, 2):
                if (a, b) not in ref_pairs:
                    ref_pairs[(a, b)] = _difference(values[ref.name], a, b, ref_cells, m, counts)
                rd = ref_pairs[(a, b)]
                cd = _difference(values[c.name], a, b, cand_cells, m, counts)
                pairs.append(
                    {
                        "pair": [a, b],
                        "reference": rd,
                        "candidate": cd,
                        "same_order": bool(np.sign(rd["difference"]) == np.sign(cd["difference"])),
                    }
                )
            resolved = [p for p in pairs if p["candidate"]["resolved"]]
            both = [p for p in resolved if p["reference"]["resolved"]]
            comparisons.append(
                {
                    "candidate": c.name,
                    "reference": ref.name,
                    "policies": included,
                    "left_out": left_out,
                    "measures": measures,
                    "pairs": pairs,
                    "orderings": {
                        "pairs": len(pairs),
                        "candidate_resolved": len(resolved),
                        "candidate_resolved_same_order": sum(p["same_order"] for p in resolved),
                        "reference_resolved": None if table else sum(bool(p["reference"]["resolved"]) for p in pairs),
                        "both_resolved": None if table else len(both),
                        "both_resolved_same_order": None if table else sum(p["same_order"] for p in both),
                    },
                }
            )
        conds_out.append(
            {
                "condition": cond_name,
                "trials": n_slots,
                "heap_count": (cond.get("heap") or {}).get("count"),
                "values": [
                    {
                        "policy": p,
                        **({"paper_row": paper_rows[p]} if table else {}),
                        "values": {j.name: values[j.name][p] for j in [ref, *cands]},
                    }
                    for p in policies
                ],
                "comparisons": comparisons,
            }
        )
    if table and not any(cmp["policies"] for c in conds_out for cmp in c["comparisons"]):
        raise InputError(
            f"{base.path}: nothing to compare with the paper's {table}: no condition has a heap count of its "
            f"columns with a policy of its rows (conditions: {', '.join(conditions_of(base))}; policies: "
            f"{', '.join(policies)})"
        )
    result = {
        "kind": "ranking_agreement",
        "metric": {"name": m.name, "label": m.label, "short": m.short, "scale": m.scale, "decimals": m.decimals},
        "reference": {"kind": "paper" if table else "run", **ref.info(), **({"table": table} if table else {})},
        "candidates": [c.info() for c in cands],
        "interval": {
            "level": LEVEL,
            "method": INTERVAL_METHOD,
            "replicates": bootstrap,
            "seed": seed,
            "resampled": RESAMPLED_PAPER if table else RESAMPLED_RUNS,
            "pairs": "paired difference of the metric, the report's studentized cluster-bootstrap interval "
            "(bootstrap.paired_difference_interval) on the same draws; resolved = the interval excludes 0",
        },
        "notes": notes,
        "conditions": conds_out,
    }
    result["verdicts"] = robust_verdicts(result)  # does each ordering hold under every judge?
    return result


def ranking_agreement(
    paths: list[str | Path],
    reference: str | Path | None = None,
    metric: str = "success_rate",
    bootstrap: int = 2000,
    seed: int = 0,
) -> dict:
    """``ranking_of_runs`` of run folders. ``reference``: a run folder (one of ``paths``, or another,
    which is then read first), ``paper:table2`` / ``paper:table3``, or None for the first run."""
    from ..results.frames import load_run
    from .run_names import unique_run_names

    paths = [Path(p) for p in paths]
    ref_index: int | str = 0
    if reference is not None and str(reference).startswith(PAPER_PREFIX):
        ref_index = str(reference)
        paper_table_of(ref_index)
    elif reference is not None:
        where = [i for i, p in enumerate(paths) if p.resolve() == Path(reference).resolve()]
        if where:
            ref_index = where[0]
        else:
            paths = [Path(reference), *paths]
    seen: dict[Path, Path] = {}
    for p in paths:
        if p.resolve() in seen:
            raise InputError(f"{p}: the run folder is given twice (as {seen[p.resolve()]} and {p})")
        seen[p.resolve()] = p
    runs = [load_run(p) for p in paths]
    names = unique_run_names([r.name for r in runs], [r.path for r in runs])
    return ranking_of_runs(runs, names, ref_index, metric, bootstrap, seed)
