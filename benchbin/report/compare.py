"""Paired comparisons of a policy against a reference on the same heaps.

Trials pair by heap seed (every policy of a protocol meets the same heap for each (condition,
trial); runs of one protocol seed share them too); unpaired trials are left out. For a ratio
metric, a pair in which either trial has no value (``metric_registry.paired_trial_values``: its
denominator is 0, e.g. a trial that executed nothing has no success rate) is left out of that
metric's comparison, from both arms: the sequential design (``run/rounds.trial_value``) uses the
same definition. Per metric:

- the difference (policy - reference) of the metric over the paired trials;
- its 95 % interval by the paired cluster bootstrap (pairs resampled, both arms with the same draw);
- a two-sided paired permutation p-value: under "no difference" the two trials of a pair are
  exchangeable, so each pair's arms are swapped or not; every one of the 2^P swaps is enumerated
  when that is at most the permutation budget (the exact test), otherwise that many random swaps.

Holm's correction over the whole family of a report is applied by the caller (``stats.holm``).
"""

from __future__ import annotations

import numpy as np

from .bootstrap import paired_difference_interval, point_values, resample_counts, unit_weighted_ap
from .cells import Cell
from .metric_registry import RATIO, REGISTRY, paired_trial_values
from .power import detectable_difference, paired_sd, trials_needed
from .stats import permutation_p_value


def pair_indices(a: Cell, r: Cell) -> tuple[np.ndarray, np.ndarray]:
    """Indices into ``a`` and ``r`` of the trials that met the same heap, in ``a``'s order."""
    where = {int(s): i for i, s in enumerate(r.seeds)}
    ia = [i for i, s in enumerate(a.seeds) if int(s) in where]
    return np.array(ia, dtype=int), np.array([where[int(a.seeds[i])] for i in ia], dtype=int)


def swap_matrix(rng: np.random.Generator, n_pairs: int, budget: int) -> tuple[np.ndarray, bool]:
    """(S, exact): rows of 0/1 (1 = swap that pair's arms); all 2^n rows when 2^n <= budget."""
    if n_pairs < 31 and 2**n_pairs <= budget:
        rows = np.arange(2**n_pairs)[:, None]
        return ((rows >> np.arange(n_pairs)) & 1).astype(np.float64), True
    return rng.integers(0, 2, size=(budget, n_pairs)).astype(np.float64), False


def _ratio_null(a: Cell, r: Cell, metric: str, s: np.ndarray) -> np.ndarray:
    na, da = a.parts(metric)
    nr, dr = r.parts(metric)
    num_x, den_x = na.sum() + s @ (nr - na), da.sum() + s @ (dr - da)
    num_y, den_y = nr.sum() + s @ (na - nr), dr.sum() + s @ (da - dr)
    ok = (den_x > 0) & (den_y > 0)
    out = np.full(len(s), np.nan)
    out[ok] = num_x[ok] / den_x[ok] - num_y[ok] / den_y[ok]
    return out


def _ap_null(a: Cell, r: Cell, s: np.ndarray) -> np.ndarray:
    """AP(X) - AP(Y) per swap row: arm X holds a's trial of a pair unless swapped, Y the other."""
    q, y = np.r_[a.q, r.q], np.r_[a.y, r.y]
    unit = np.r_[a.a_trial, len(a.seeds) + r.a_trial]  # units: a's trials, then r's
    x = np.hstack([1.0 - s, s])
    return unit_weighted_ap(q, y, unit, x) - unit_weighted_ap(q, y, unit, 1.0 - x)


def _min_p(null: np.ndarray, exact: bool) -> float | None:
    """The smallest p the test can give on these pairs: that of the most extreme swap."""
    t = np.abs(np.asarray(null, dtype=float))
    t = t[np.isfinite(t)]
    return None if len(t) == 0 else permutation_p_value(float(t.max()), t, exact)


def family_power(comparisons: list[dict], alpha: float = 0.05, power: float = 0.8) -> list[dict]:
    """The power fields of a report's comparisons under Holm over the whole family (every
    comparison with a p-value): ``holm_family``, ``detectable_difference`` and ``trials_needed`` at
    level alpha / family for the exact test (``power.py``), in place; returns the list."""
    family = max(1, sum(c["p_value"] is not None for c in comparisons))
    for c in comparisons:
        c["holm_family"] = family
        sd = c.get("sd_per_pair")
        if sd is None or c.get("difference") is None:
            continue
        c["detectable_difference"] = detectable_difference(sd, c["n_pairs"], alpha, power, family)
        diff = abs(c["difference"])
        c["trials_needed"] = None if diff == 0 else trials_needed(sd, diff, alpha, power, family)
    return comparisons


def compare_cells(
    a: Cell, r: Cell, b_boot: int, b_perm: int, rng: np.random.Generator, alpha: float = 0.05, power: float = 0.8
) -> list[dict]:
    """One comparison per metric of ``a`` against the reference ``r`` (same condition).
    ``p_holm``, ``detectable_difference`` and ``trials_needed`` are left None for the caller's
    family (``stats.holm``, ``family_power``); ``alpha`` and ``power`` are kept for callers."""
    ia, ir = pair_indices(a, r)
    base = {"condition": a.condition, "policy": a.label, "reference": r.label, "n_pairs": int(len(ia))}
    empty = {
        "difference": None,
        "ci": None,
        "p_value": None,
        "p_holm": None,
        "exact": None,
        "sd_per_pair": None,
        "detectable_difference": None,
        "trials_needed": None,
        "min_p": None,
    }
    if len(ia) == 0:
        note = "no paired trials: the two never met the same heap (different protocol seeds or conditions)"
        return [{**base, "metric": m.name, **empty, "note": note} for m in REGISTRY]
    pa0, pr0 = a.subset(ia), r.subset(ir)
    counts0 = resample_counts(rng, len(ia), b_boot)
    swaps0, exact0 = swap_matrix(rng, len(ia), b_perm)
    out = []
    for m in REGISTRY:
        pa, pr, counts, swaps, exact = pa0, pr0, counts0, swaps0, exact0
        row = {**base, "metric": m.name, **empty, "note": None, "pairs_left_out": 0}
        if m.kind == RATIO:
            keep = np.flatnonzero(np.isfinite(paired_trial_values(m, pa0)) & np.isfinite(paired_trial_values(m, pr0)))
            if len(keep) < len(ia):  # fresh draws for fewer pairs; the shared ones otherwise
                pa, pr = pa0.subset(keep), pr0.subset(keep)
                counts = resample_counts(rng, len(keep), b_boot)
                swaps, exact = swap_matrix(rng, len(keep), b_perm)
                row.update(n_pairs=int(len(keep)), pairs_left_out=int(len(ia) - len(keep)))
        if row["n_pairs"] == 0:
            row["note"] = f"{m.name}: no pair in which both trials have a value (all {len(ia)} left out)"
            out.append(row)
            continue
        va, vr = point_values(pa), point_values(pr)
        if va[m.name] is None or vr[m.name] is None:
            who, arm = (a.label, pa) if va[m.name] is None else (r.label, pr)
            row["note"] = f"{m.name} undefined for {who} on the paired trials: {m.undefined_reason(arm)}"
            out.append(row)
            continue
        diff = va[m.name] - vr[m.name]
        null = _ratio_null(pa, pr, m.name, swaps) if m.kind == RATIO else _ap_null(pa, pr, swaps)
        row.update(
            difference=diff,
            ci=paired_difference_interval(m, pa, pr, counts) if len(pa.seeds) >= 2 else None,
            p_value=permutation_p_value(diff, null, exact),
            exact=exact,
            min_p=_min_p(null, exact),
        )
        if m.power:  # detectable_difference and trials_needed need the family: family_power
            row["sd_per_pair"] = paired_sd(pa, pr)
        out.append(row)
    return out
