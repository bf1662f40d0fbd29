"""Anytime-valid comparison of two policies on paired trials: a betting e-process.

Each paired trial gives one difference ``d`` in [-1, 1] (the policy's per-trial success rate minus
the reference's on the same heap). To test "no difference in the mean", a gambler starts with
wealth 1 and, before each trial, bets a fraction of it on the sign of ``d``: after trial i the
wealth is multiplied by ``1 + lam * d_i``. The bet fractions ``lam`` are a uniform mixture over a
fixed grid in (0, 1) on both sides (Waudby-Smith & Ramdas, "Estimating means of bounded random
variables by betting", JRSS-B 2023: the discrete mixture method). Under the null hypothesis of
mean 0 each bettor's wealth, and so their average, is a nonnegative martingale starting at 1; by
Ville's inequality its chance of ever reaching ``1 / alpha`` is at most ``alpha``, however often it
is looked at and whenever the comparison stops. That wealth is the e-value.

The same construction against other nulls gives an anytime-valid confidence sequence (every mean
``m`` whose e-value stays below ``1 / alpha``) and, with an equivalence margin, one-sided tests
that the mean is above ``-margin`` and below ``+margin`` (both rejected: the policies are
equivalent within the margin).

Pure functions of the difference sequence; nothing here knows how trials are run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.special import logsumexp

from ..report.power import trials_needed

BET_FRACTIONS = (np.arange(1, 21) - 0.5) / 20  # 0.025, 0.075, ..., 0.975: the mixture's bet sizes
CI_GRID = np.round(np.linspace(-0.995, 0.995, 399), 6)  # means scanned for the confidence sequence

TWO_SIDED, GREATER, LESS = "two-sided", "greater", "less"


def log_e_process(d, m: float = 0.0, side: str = TWO_SIDED) -> np.ndarray:
    """Log e-value after each prefix of ``d`` (values in [-1, 1]) against the null "mean = m"
    (``two-sided``), "mean <= m" (``greater``: wealth grows when the mean is above m) or
    "mean >= m" (``less``). Element i is the log wealth after i + 1 trials."""
    d = _check(d)
    if not -1.0 < m < 1.0:
        raise ValueError(f"null mean must be inside (-1, 1), got {m}")
    x = d - m
    parts = []
    if side in (TWO_SIDED, GREATER):  # 1 + lam (d - m) >= 1 - c > 0 for d >= -1
        parts.append(np.cumsum(np.log1p(np.outer(BET_FRACTIONS / (1.0 + m), x)), axis=1))
    if side in (TWO_SIDED, LESS):  # 1 - lam (d - m) >= 1 - c > 0 for d <= 1
        parts.append(np.cumsum(np.log1p(-np.outer(BET_FRACTIONS / (1.0 - m), x)), axis=1))
    if not parts:
        raise ValueError(f"side must be {TWO_SIDED!r}, {GREATER!r} or {LESS!r}, got {side!r}")
    logs = np.vstack(parts)
    return logsumexp(logs, axis=0) - math.log(len(logs))


def first_crossing(log_e: np.ndarray, alpha: float) -> int | None:
    """The number of trials after which the e-value first reached 1 / alpha (None: never)."""
    hit = np.flatnonzero(log_e >= math.log(1.0 / alpha))
    return int(hit[0]) + 1 if len(hit) else None


def confidence_sequence(d, alpha: float) -> tuple[float, float] | None:
    """The means (on a 0.005 grid) not rejected at level ``alpha`` after all of ``d``: an interval
    that covers the true mean with probability >= 1 - alpha at any stopping time. None for no data."""
    d = _check(d)
    if len(d) == 0:
        return None
    m = CI_GRID[:, None, None]
    x = d[None, None, :] - m  # (M, 1, n)
    c = BET_FRACTIONS[None, :, None]
    up = np.log1p(c / (1.0 + m) * x).sum(axis=2)  # (M, J)
    down = np.log1p(-c / (1.0 - m) * x).sum(axis=2)
    log_e = logsumexp(np.hstack([up, down]), axis=1) - math.log(2 * len(BET_FRACTIONS))
    kept = CI_GRID[log_e < math.log(1.0 / alpha)]
    if len(kept) == 0:
        return None
    return float(kept.min()), float(kept.max())


def fixed_design_trials(d, alpha: float, power: float = 0.8) -> int | None:
    """Paired trials a fixed design would need to detect the observed mean difference of ``d`` with
    its observed spread: the report's exact paired sign-flip permutation test, two-sided at
    ``alpha``, with ``power`` (simulated: ``report/power.trials_needed``); never fewer than the
    pairs whose smallest attainable p reaches ``alpha`` (sd 0 gives that bound, not 2). None when
    there is no observed effect (mean 0 or fewer than 2 trials)."""
    d = _check(d)
    if len(d) < 2:
        return None
    delta, sd = float(np.mean(d)), float(np.std(d, ddof=1))
    if abs(delta) <= 1e-12:  # no difference (up to rounding)
        return None
    return trials_needed(sd, abs(delta), alpha, power)


@dataclass
class PairAssessment:
    """Where one (policy, reference) comparison stands after ``trials`` paired trials.

    ``decision``: ``policy_better`` / ``reference_better`` (no-difference rejected; the side whose
    bets won), ``equivalent`` (the mean difference is inside (-margin, margin)) or ``undecided``.
    ``crossed_at``: the trial count at which the deciding e-value first reached the threshold."""

    trials: int
    decision: str
    e_value: float
    max_e_value: float
    threshold: float
    crossed_at: int | None
    mean_difference: float | None
    sd_difference: float | None
    ci: list[float] | None
    fixed_design_trials: int | None
    equivalence_e_values: list[float] | None = None

    @property
    def resolved(self) -> bool:
        return self.decision != "undecided"

    def to_dict(self) -> dict:
        return asdict(self)


def assess_pair(d, alpha: float, margin: float | None = None, power: float = 0.8) -> PairAssessment:
    """The decision on a paired difference sequence at level ``alpha``: the first of "different"
    (the two-sided e-value at 0 reached 1 / alpha) and, when ``margin`` is given, "equivalent" (both
    one-sided e-values, against mean <= -margin and mean >= +margin, have reached 1 / alpha)."""
    d = _check(d)
    n = len(d)
    threshold = 1.0 / alpha
    if n == 0:
        return PairAssessment(
            0, "undecided", 1.0, 1.0, threshold, None, None, None, None, None, [1.0, 1.0] if margin else None
        )
    log_e = log_e_process(d)
    hit = first_crossing(log_e, alpha)
    decision = "undecided"
    if hit is not None:
        up = log_e_process(d[:hit], side=GREATER)[-1]
        down = log_e_process(d[:hit], side=LESS)[-1]
        decision = "policy_better" if up >= down else "reference_better"
    eq = None
    if margin:
        lower = log_e_process(d, -margin, GREATER)
        upper = log_e_process(d, margin, LESS)
        eq = [_exp(lower[-1]), _exp(upper[-1])]
        a, b = first_crossing(lower, alpha), first_crossing(upper, alpha)
        if a is not None and b is not None and (hit is None or max(a, b) < hit):
            hit, decision = max(a, b), "equivalent"
    ci = confidence_sequence(d, alpha)
    return PairAssessment(
        trials=n,
        decision=decision,
        e_value=_exp(log_e[-1]),
        max_e_value=_exp(log_e.max()),
        threshold=threshold,
        crossed_at=hit,
        mean_difference=float(np.mean(d)),
        sd_difference=float(np.std(d, ddof=1)) if n > 1 else None,
        ci=list(ci) if ci else None,
        fixed_design_trials=fixed_design_trials(d, alpha, power),
        equivalence_e_values=eq,
    )


def _exp(log_value: float) -> float:
    """An e-value from its log, capped at 1e300 so that run.json stays valid JSON."""
    return float(np.exp(min(float(log_value), 690.0)))


def _check(d) -> np.ndarray:
    d = np.asarray(d, dtype=float).ravel()
    if not np.all(np.isfinite(d)) or np.any(np.abs(d) > 1.0):
        raise ValueError("paired differences must be finite and inside [-1, 1]")
    return d
