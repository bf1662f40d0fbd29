"""The six claims' verdicts, by the tests ``docs/claims.md`` wrote down before the run.

``claim_verdicts(chain_out)`` reads what the chain's table stages left (``table1/``: its
``classification.json`` and ``predictions.npz``; ``table2/run``, ``table2-qs/run`` (the same heaps
under the quasi-static judge), ``table3/run``: the trials) and
gives one ``Verdict`` per claim, each made of ``Test`` s. A test is an estimate, its 95 % interval and
the bound the claim needs it above: ``holds`` is True when the whole interval is above the bound,
False when it is wholly below, None (unresolved) otherwise, with ``needed``: the trials (or
validation images) that would resolve it at power 0.8 and alpha 0.05, from the observed spread.
A claim is reproduced when every test holds, refuted when one is contradicted, unresolved otherwise.

The intervals are bootstrap percentiles (2,000 resamples, seeded by ``seed``): paired over heaps
(each heap a trial of every policy: the rows are resampled together) for two policies in one
condition; independent over each condition's trials for two conditions (different heaps); over
validation images for Table 1's AP. "Success" is executed grasps that lifted an object over
executed grasps (``no_grasp`` calls left out), pooled over the resampled trials, as the report's.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ResultsError
from ..report.bootstrap import resample_counts, unit_weighted_ap
from ..report.objects import categories_of
from ..report.power import normal_trials_needed, trials_needed
from ..report.stats import percentile_interval, seeded_rng
from ..results.classification import PREDICTIONS

RESAMPLES = 2000
RIGID = "rigid_opaque"
LEARNED = ("Dex-Net 2.0", "Dex-Net 2.1 eps=0.9")


@dataclass
class Test:
    name: str
    estimate: float | None
    ci: tuple[float, float] | None
    bound: float
    unit: str  # what ``needed`` counts: trials (heaps) or validation images
    holds: bool | None = None
    needed: int | None = None
    note: str | None = None

    def decide(self, sd_per_unit: float | None, paired: bool = True) -> "Test":
        """Set ``holds`` from the interval and, unresolved, ``needed`` from the spread per unit."""
        if self.ci is None or self.estimate is None:
            self.note = self.note or "no interval (too few trials or attempts)"
            return self
        lo, hi = self.ci
        self.holds = True if lo > self.bound else False if hi < self.bound else None
        delta = abs(self.estimate - self.bound)
        if self.holds is None and sd_per_unit and delta > 0:
            if paired:
                self.needed = trials_needed(sd_per_unit, delta)
            else:
                self.needed = normal_trials_needed(sd_per_unit, delta)
        return self


@dataclass
class Verdict:
    claim: str
    title: str
    tests: list[Test] = field(default_factory=list)
    note: str | None = None

    @property
    def verdict(self) -> str:
        if any(t.holds is False for t in self.tests):
            return "refuted"
        if self.tests and all(t.holds is True for t in self.tests):
            return "reproduced"
        return "unresolved"

    def to_dict(self) -> dict:
        return {
            "claim": self.claim,
            "title": self.title,
            "verdict": self.verdict,
            "note": self.note,
            "tests": [asdict(t) for t in self.tests],
        }


# --- trials ------------------------------------------------------------------------------------


def _run(path: Path):
    from ..results.frames import load_run

    if not (path / "run.json").is_file():
        raise ResultsError(f"{path}: no run.json: the stage has not run (run `benchbin reproduce` to its end)")
    return load_run(path)


def _per_heap(run, condition: str, policies: tuple[str, ...]) -> dict[int, tuple[float, float]]:
    """heap (trial index) -> (successes, executed) of ``policies`` together, in ``condition``."""
    a = run.attempts
    a = a[(a["condition"] == condition) & a["policy"].isin(policies) & (a["reason"] != "no_grasp")]
    out: dict[int, tuple[float, float]] = {}
    for trial, g in a.groupby("trial"):
        out[int(trial)] = (float(g["success"].sum()), float(len(g)))
    return out


def _ratio(num: np.ndarray, den: np.ndarray, counts: np.ndarray) -> np.ndarray:
    d = counts @ den
    return np.divide(counts @ num, d, out=np.full(len(counts), np.nan), where=d > 0)


def _interval(samples: np.ndarray):
    samples = samples[np.isfinite(samples)]
    return None if len(samples) < RESAMPLES // 2 else percentile_interval(samples)


def paired_success_difference(run, condition: str, a: str, b: str, seed: int = 0):
    """(a - b success, interval, sd of the per-heap difference) over the heaps both ran."""
    ha, hb = _per_heap(run, condition, (a,)), _per_heap(run, condition, (b,))
    heaps = sorted(set(ha) & set(hb))
    if len(heaps) < 2:
        return None, None, None
    na, da = (np.array([ha[h][i] for h in heaps]) for i in (0, 1))
    nb, db = (np.array([hb[h][i] for h in heaps]) for i in (0, 1))
    est = na.sum() / da.sum() - nb.sum() / db.sum()
    counts = resample_counts(seeded_rng(seed, "paired", condition, a, b), len(heaps), RESAMPLES)
    diff = _ratio(na, da, counts) - _ratio(nb, db, counts)
    per_heap = np.divide(na, da, out=np.full(len(na), np.nan), where=da > 0) - np.divide(
        nb, db, out=np.full(len(nb), np.nan), where=db > 0
    )
    sd = float(np.nanstd(per_heap, ddof=1)) if np.isfinite(per_heap).sum() > 1 else None
    return float(est), _interval(diff), sd


def _group_replicates(heaps: dict[int, tuple[float, float]], rng) -> tuple[float, np.ndarray, float | None]:
    keys = sorted(heaps)
    num = np.array([heaps[k][0] for k in keys])
    den = np.array([heaps[k][1] for k in keys])
    counts = resample_counts(rng, len(keys), RESAMPLES)
    rates = np.divide(num, den, out=np.full(len(num), np.nan), where=den > 0)
    sd = float(np.nanstd(rates, ddof=1)) if np.isfinite(rates).sum() > 1 else None
    return float(num.sum() / den.sum()) if den.sum() else math.nan, _ratio(num, den, counts), sd


def independent_success_difference(run_a, cond_a: str, run_b, cond_b: str, policies: tuple[str, ...], seed: int = 0):
    """(success in cond_a - in cond_b, interval, sd per trial of the difference) of ``policies``."""
    ha, hb = _per_heap(run_a, cond_a, policies), _per_heap(run_b, cond_b, policies)
    if len(ha) < 2 or len(hb) < 2:
        return None, None, None
    ea, ra, sa = _group_replicates(ha, seeded_rng(seed, "group", cond_a, *policies))
    eb, rb, sb = _group_replicates(hb, seeded_rng(seed, "group", cond_b, *policies))
    sd = math.hypot(sa, sb) if sa is not None and sb is not None else None
    return ea - eb, _interval(ra - rb), sd


# --- the claims --------------------------------------------------------------------------------


def c1_transfer(table1: Path, seed: int = 0) -> Verdict:
    v = Verdict("C1", "the fine-tuned GQ-CNN beats the scratch one, the SVM and the RF on AP (Table 1)")
    path = table1 / PREDICTIONS
    if not path.is_file():
        raise ResultsError(f"{path}: missing: Table 1's stage has not run, or ran before it saved predictions")
    with np.load(path) as z:
        labels, groups = z["label"].astype(bool), z["group"]
        names = json.loads(str(z["classifiers"]))
        q = {n: z[f"q{i}"] for i, n in enumerate(names)}
    if "GQ-CNN transfer" not in q:
        raise ResultsError(f"{path}: classifiers: no 'GQ-CNN transfer' among {names}")
    _, unit = np.unique(groups, return_inverse=True)
    n_groups = int(unit.max()) + 1
    counts = resample_counts(seeded_rng(seed, "table1"), n_groups, RESAMPLES)
    ap = {n: unit_weighted_ap(s, labels, unit, counts) for n, s in q.items()}
    point = {n: float(unit_weighted_ap(s, labels, unit, np.ones((1, n_groups)))[0]) for n, s in q.items()}
    for other in ("GQ-CNN supervised", "SVM", "RF"):
        if other not in q:
            v.tests.append(Test(f"AP transfer - {other}", None, None, 0.0, "validation images", note="not scored"))
            continue
        diff = ap["GQ-CNN transfer"] - ap[other]
        ci = _interval(diff)
        se = float(np.nanstd(diff, ddof=1))
        t = Test(f"AP transfer - {other}", point["GQ-CNN transfer"] - point[other], ci, 0.0, "validation images")
        v.tests.append(t.decide(se * math.sqrt(n_groups), paired=False))
    return v


def c2_dexnet21(run, seed: int = 0) -> Verdict:
    v = Verdict("C2", "Dex-Net 2.1 eps 0.9 is at least Dex-Net 2.0 and well above force-closure (Table 2)")
    for cond in _conditions(run):
        for other, bound in (("Dex-Net 2.0", -0.05), ("Force Closure", 0.10)):
            est, ci, sd = paired_success_difference(run, cond, "Dex-Net 2.1 eps=0.9", other, seed)
            v.tests.append(Test(f"{cond}: success 2.1 eps 0.9 - {other}", est, ci, bound, "heaps").decide(sd))
    return v


def c3_heap_size(table2, table3, seed: int = 0) -> Verdict:
    v = Verdict("C3", "success falls with heap size (Tables 2 and 3)")
    for run, small, large in ((table2, "heap5", "heap10"), (table3, "heap10", "heap20")):
        est, ci, sd = independent_success_difference(run, small, run, large, LEARNED, seed)
        name = f"{run.meta.get('name')}: success {small} - {large} (2.0 and 2.1 eps 0.9 pooled)"
        v.tests.append(Test(name, est, ci, 0.0, "trials per heap size").decide(sd, paired=False))
    return v


def c4_eps(run, seed: int = 0) -> Verdict:
    v = Verdict("C4", "eps 0.5 is the weakest Dex-Net 2.1 variant (Table 2)")
    for cond in _conditions(run):
        for other in ("Dex-Net 2.1 eps=0.1", "Dex-Net 2.1 eps=0.9"):
            est, ci, sd = paired_success_difference(run, cond, other, "Dex-Net 2.1 eps=0.5", seed)
            v.tests.append(Test(f"{cond}: success {other} - eps 0.5", est, ci, 0.0, "heaps").decide(sd))
    return v


def c5_ranking_tests(dynamic, quasi_static, seed: int = 0) -> list[Test]:
    """Per condition: Kendall tau_b of the policies' success under the quasi-static judge against
    the dynamic one, on the same heaps, with its cluster-bootstrap interval over heaps (the ranking
    agreement of ``benchbin agreement --ranking``, the dynamic run the reference). Holds above 0.
    Unresolved, the heaps needed come from the spread per heap that the interval's width implies
    (width / 3.92 * sqrt(heaps)), as for the other independent tests."""
    from ..errors import InputError
    from ..report.judge_ranking import ranking_of_runs

    try:
        res = ranking_of_runs([dynamic, quasi_static], ["dynamic", "quasi-static"], 0, "success_rate", RESAMPLES, seed)
    except InputError as exc:
        name = "per policy: Kendall tau_b, quasi-static against dynamic"
        return [Test(name, None, None, 0.0, "heaps", note=str(exc))]
    tests = []
    for cond in res["conditions"]:
        (cmp,) = cond["comparisons"]
        tau = cmp["measures"]["kendall_tau_b"]
        ci = None if tau["ci"] is None else (tau["ci"][0], tau["ci"][1])
        t = Test(
            f"{cond['condition']}: per policy: Kendall tau_b, quasi-static against dynamic",
            tau["value"],
            ci,
            0.0,
            "heaps",
            note=tau["reason"],
        )
        # the spread per heap, from the interval's width (a normal approximation), for the heaps needed
        sd = None if ci is None else (ci[1] - ci[0]) / (2 * 1.959964) * math.sqrt(cond["trials"])
        tests.append(t.decide(sd or None, paired=False))
    return tests


def c5_quasi_static(run, seed: int = 0, quasi_static=None) -> Verdict:
    """Per grasp (the quasi-static verdict each dynamic attempt records) and, given the quasi-static
    run of the same heaps (the chain's table2-qs), per policy ranking."""
    v = Verdict("C5", "the quasi-static model predicts the dynamic outcome (Table 2)")
    a = run.attempts
    a = a[(a["reason"] != "no_grasp") & a["model_verdict"].notna()]
    keys = sorted(set(zip(a["condition"], a["trial"])))
    if len(keys) < 2:
        v.tests.append(Test("P(lift | accepted) - P(lift | rejected)", None, None, 0.10, "heaps"))
    else:
        index = {k: i for i, k in enumerate(keys)}
        unit = np.array([index[k] for k in zip(a["condition"], a["trial"])])
        ok, lift = a["model_verdict"].astype(bool).to_numpy(), a["success"].astype(float).to_numpy()

        def sums(mask):
            return (
                np.bincount(unit[mask], lift[mask], len(keys)),
                np.bincount(unit[mask], None, len(keys)).astype(float),
            )

        (na, da), (nr, dr) = sums(ok), sums(~ok)
        counts = resample_counts(seeded_rng(seed, "c5"), len(keys), RESAMPLES)
        diff = _ratio(na, da, counts) - _ratio(nr, dr, counts)
        est = na.sum() / da.sum() - nr.sum() / dr.sum() if da.sum() and dr.sum() else None
        se = float(np.nanstd(diff, ddof=1)) if np.isfinite(diff).any() else None
        t = Test("per grasp: P(lift | model accepts) - P(lift | model rejects)", est, _interval(diff), 0.10, "heaps")
        v.tests.append(t.decide(None if se is None else se * math.sqrt(len(keys)), paired=False))
    if quasi_static is None:
        v.tests.append(
            Test(
                "per policy: Kendall tau_b, quasi-static against dynamic",
                None,
                None,
                0.0,
                "heaps",
                note="no quasi-static Table 2 run on the same heaps (the chain's table2-qs stage)",
            )
        )
    else:
        v.tests += c5_ranking_tests(run, quasi_static, seed)
    return v


def c6_heap_over_properties(run, seed: int = 0) -> Verdict:
    """Delta_heap - Delta_props of Dex-Net 2.1 eps 0.9, the heap10 trials resampled once for both."""
    v = Verdict("C6", "on the Typical objects, heap size costs more than object properties (Table 3)")
    pol = "Dex-Net 2.1 eps=0.9"
    a = run.attempts
    a = a[(a["policy"] == pol) & (a["reason"] != "no_grasp")]
    a10, a20 = a[a["condition"] == "heap10"], a[a["condition"] == "heap20"]
    t10, t20 = sorted(a10["trial"].unique()), sorted(a20["trial"].unique())
    name = "(heap10 - heap20) - (rigid opaque - other categories at heap10), success of 2.1 eps 0.9"
    if len(t10) < 2 or len(t20) < 2:
        v.tests.append(Test(name, None, None, 0.0, "trials per heap size"))
        return v
    rigid = np.array([RIGID in categories_of(run.meta, (i or {}).get("target")) for i in a10["info"]])
    targeted = np.array([bool((i or {}).get("target")) for i in a10["info"]])
    u10 = np.searchsorted(t10, a10["trial"].to_numpy())
    u20 = np.searchsorted(t20, a20["trial"].to_numpy())
    s10, s20 = a10["success"].astype(float).to_numpy(), a20["success"].astype(float).to_numpy()

    def sums(u, s, mask, n):
        return np.bincount(u[mask], s[mask], n), np.bincount(u[mask], None, n).astype(float)

    all10, all20 = sums(u10, s10, np.ones(len(s10), bool), len(t10)), sums(u20, s20, np.ones(len(s20), bool), len(t20))
    rig, oth = sums(u10, s10, rigid & targeted, len(t10)), sums(u10, s10, ~rigid & targeted, len(t10))
    c10 = resample_counts(seeded_rng(seed, "c6", "heap10"), len(t10), RESAMPLES)
    c20 = resample_counts(seeded_rng(seed, "c6", "heap20"), len(t20), RESAMPLES)
    rep = (_ratio(*all10, c10) - _ratio(*all20, c20)) - (_ratio(*rig, c10) - _ratio(*oth, c10))
    ones10, ones20 = np.ones((1, len(t10))), np.ones((1, len(t20)))
    est = float(((_ratio(*all10, ones10) - _ratio(*all20, ones20)) - (_ratio(*rig, ones10) - _ratio(*oth, ones10)))[0])
    se = float(np.nanstd(rep, ddof=1)) if np.isfinite(rep).any() else None
    sd = None if se is None else se * math.sqrt(min(len(t10), len(t20)))
    v.tests.append(
        Test(name, est if math.isfinite(est) else None, _interval(rep), 0.0, "trials per heap size").decide(
            sd, paired=False
        )
    )
    return v


def _conditions(run) -> list[str]:
    return sorted(run.trials["condition"].unique(), key=lambda c: (len(c), c))


def claim_verdicts(chain_out: Path, seed: int = 0) -> list[Verdict]:
    """The six verdicts of a chain whose table stages have run (ResultsError naming what is missing)."""
    out = Path(chain_out)
    table2, table3 = _run(out / "table2" / "run"), _run(out / "table3" / "run")
    table2_qs = _run(out / "table2-qs" / "run")
    return [
        c1_transfer(out / "table1", seed),
        c2_dexnet21(table2, seed),
        c3_heap_size(table2, table3, seed),
        c4_eps(table2, seed),
        c5_quasi_static(table2, seed, table2_qs),
        c6_heap_over_properties(table3, seed),
    ]


def _pct(x: float | None, unit: str) -> str:
    if x is None:
        return "n/a"
    return f"{x:+.3f}" if unit == "validation images" else f"{100 * x:+.1f}"


def claims_markdown(verdicts: list[Verdict]) -> str:
    """CLAIMS.md: each claim's verdict and its tests (points of success, or AP units for C1)."""
    lines = [
        "# The paper's claims: verdicts",
        "",
        "By the tests of docs/claims.md (written before the run). Success differences in points, AP in its units;",
        "intervals 95 %; 'needed': the trials (or validation images) that would resolve an unresolved test.",
        "",
    ]
    for v in verdicts:
        lines += [f"## {v.claim}: {v.title}", "", f"**{v.verdict}**", ""]
        lines += ["| test | estimate | 95 % interval | needs above | holds | needed |", "|---|---|---|---|---|---|"]
        for t in v.tests:
            ci = "n/a" if t.ci is None else f"[{_pct(t.ci[0], t.unit)}, {_pct(t.ci[1], t.unit)}]"
            holds = {True: "yes", False: "no", None: "unresolved"}[t.holds]
            needed = "" if t.needed is None else f"{t.needed} {t.unit}"
            lines.append(
                f"| {t.name} | {_pct(t.estimate, t.unit)} | {ci} | {_pct(t.bound, t.unit)} | {holds} | {needed} |"
            )
            if t.note:
                lines.append(f"| ({t.note}) | | | | | |")
        lines.append("")
    return "\n".join(lines)


def write_claims(chain_out: Path, dest: Path, seed: int = 0) -> list[Verdict]:
    """CLAIMS.md and claims.json of the chain's verdicts, written into ``dest``."""
    from ..cache import atomic_write_text

    verdicts = claim_verdicts(chain_out, seed)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    atomic_write_text(dest / "CLAIMS.md", claims_markdown(verdicts) + "\n")
    payload = {"seed": seed, "resamples": RESAMPLES, "claims": [v.to_dict() for v in verdicts]}
    atomic_write_text(dest / "claims.json", json.dumps(payload, indent=2, default=float) + "\n")
    return verdicts
