"""``benchbin power PROTOCOL --delta D [--pilot RUN_DIR]``: paired trials each condition needs to
detect a difference D in success rate between each policy and the reference (``power.py``).

With a pilot run, the sd of the paired difference and the attempts per trial come from the
pilot's trials of that condition and pair of policies; without one, from the stated assumption
(every attempt an independent Bernoulli(``rate``), attempts per trial = heap size / rate capped by
``stop.max_attempts``). A protocol condition or policy the pilot lacks is an error: run the pilot
with the protocol (fewer trials), or leave ``--pilot`` out.

The trials are those of the report's own test: the exact paired sign-flip test at alpha / family,
family being the report's Holm family for this protocol (every condition x policy against the
reference x metric of the registry), never below the pairs whose smallest attainable p reaches that
level. A condition whose protocol trials cannot reach p <= alpha (or alpha / family) is flagged,
whatever the difference.
"""

from __future__ import annotations

from ..errors import InputError
from .cells import build_cells
from .compare import pair_indices
from .metric_registry import REGISTRY
from .power import assumed_attempts, assumed_sd, family_level, min_attainable_p, min_pairs, paired_sd, trials_needed


def _reference(protocol, requested: str | None) -> str:
    labels = [p.key for p in protocol.policy_entries()]
    name = requested or (protocol.report.reference if protocol.report else None) or labels[0]
    if name not in labels:
        raise InputError(f"--reference {name!r}: not a policy of the protocol ({', '.join(labels)})")
    return name


def power_plan(
    protocol,
    delta: float,
    pilot=None,
    reference: str | None = None,
    alpha: float = 0.05,
    power: float = 0.8,
    rate: float = 0.5,
) -> dict:
    if not 0 < delta < 1:
        raise InputError(f"--delta: a difference in success rate between 0 and 1 (got {delta!r})")
    for name, v in (("--alpha", alpha), ("--power", power)):
        if not 0 < v < 1:
            raise InputError(f"{name}: must lie between 0 and 1 (got {v!r})")
    if not 0 < rate < 1:
        raise InputError(f"--rate: an assumed success rate between 0 and 1 (got {rate!r})")
    ref = _reference(protocol, reference)
    others = [p.key for p in protocol.policy_entries() if p.key != ref]
    family = max(1, len(protocol.conditions) * len(others) * len(REGISTRY))
    rows = []
    if pilot is None:
        assumption = (
            f"no pilot run: every attempt an independent success with probability {rate} for both policies "
            "(no heap effect, no gain from pairing), attempts per trial = heap size / rate, at most "
            f"{protocol.stop.max_attempts}"
        )
        for cond in protocol.conditions:
            size = cond.heap.count if cond.heap.count is not None else cond.heap.poisson
            m = assumed_attempts(size, rate, protocol.stop.max_attempts)
            sd = assumed_sd(rate, m)
            rows.append(
                {
                    "condition": cond.name,
                    "policy": "any",
                    "reference": ref,
                    "source": "assumption",
                    "attempts_per_trial": m,
                    "sd_per_pair": sd,
                    "trials_needed": trials_needed(sd, delta, alpha, power, family),
                    "protocol_trials": cond.trials,
                }
            )
        return {
            **_family(alpha, family, rows),
            "delta": delta,
            "alpha": alpha,
            "power": power,
            "reference": ref,
            "assumption": assumption,
            "pilot": None,
            "rows": rows,
        }
    cells = build_cells(pilot, pilot.name, lambda p: p)
    for cond in protocol.conditions:
        r = cells.get((cond.name, ref))
        if r is None:
            raise InputError(f"--pilot {pilot.path}: no trial of the reference {ref!r} on condition {cond.name!r}")
        for pol in others:
            a = cells.get((cond.name, pol))
            if a is None:
                raise InputError(f"--pilot {pilot.path}: no trial of policy {pol!r} on condition {cond.name!r}")
            ia, ir = pair_indices(a, r)
            sd = paired_sd(a.subset(ia), r.subset(ir))
            if sd is None:
                raise InputError(
                    f"--pilot {pilot.path}: condition {cond.name!r}, {pol!r} vs {ref!r}: the variance "
                    f"needs at least 2 paired trials with executed attempts (got {len(ia)} pairs)"
                )
            m = float((a.executed[ia].mean() + r.executed[ir].mean()) / 2)
            rows.append(
                {
                    "condition": cond.name,
                    "policy": pol,
                    "reference": ref,
                    "source": "pilot",
                    "attempts_per_trial": m,
                    "sd_per_pair": sd,
                    "pilot_pairs": int(len(ia)),
                    "pilot_difference": float(
                        a.successes[ia].sum() / max(1.0, a.executed[ia].sum())
                        - r.successes[ir].sum() / max(1.0, r.executed[ir].sum())
                    ),
                    "trials_needed": trials_needed(sd, delta, alpha, power, family),
                    "protocol_trials": cond.trials,
                }
            )
    return {
        **_family(alpha, family, rows),
        "delta": delta,
        "alpha": alpha,
        "power": power,
        "reference": ref,
        "assumption": None,
        "pilot": str(pilot.path),
        "rows": rows,
    }


def _family(alpha: float, family: int, rows: list[dict]) -> dict:
    """The Holm family and level of the plan; each row's smallest attainable p with the protocol's
    trials and its flags (in place)."""
    level = family_level(alpha, family)
    for r in rows:
        n, p = r["protocol_trials"], min_attainable_p(r["protocol_trials"])
        r["protocol_min_p"] = p
        r["flags"] = []
        if p > alpha:
            r["flags"].append(f"cannot reach p <= {alpha} with {n} pairs: the smallest p is {p:.3g}")
        elif p > level:
            r["flags"].append(
                f"cannot reach Holm-adjusted p <= {alpha} over {family} tests with {n} pairs: the smallest p is "
                f"{p:.3g}, above alpha / {family} = {level:.3g}"
            )
    return {"family": family, "level": level, "min_pairs": min_pairs(level)}


def power_text(plan: dict) -> str:
    lines = [
        f"trials per condition to detect a difference of {100 * plan['delta']:.1f} points in success rate "
        f"against {plan['reference']!r} at {100 * plan['power']:.0f} % power, paired by heap, by the report's "
        f"exact paired permutation test at alpha {plan['alpha']} / {plan['family']} (Holm over the report's "
        f"{plan['family']} tests; never fewer than {plan['min_pairs']} pairs, the fewest whose smallest p reaches "
        f"{plan['level']:.3g}):"
    ]
    lines.append(f"  from the pilot run {plan['pilot']}" if plan["pilot"] else f"  assumption: {plan['assumption']}")
    for r in plan["rows"]:
        enough = "enough" if r["protocol_trials"] >= r["trials_needed"] else "too few"
        lines.append(
            f"  {r['condition']}: {r['policy']} vs {r['reference']}: {r['trials_needed']} trials "
            f"(sd per pair {r['sd_per_pair']:.3f}, {r['attempts_per_trial']:.1f} attempts per trial; the "
            f"protocol has {r['protocol_trials']}: {enough})"
        )
        lines += [f"    {r['condition']}: {flag}" for flag in r["flags"]]
    return "\n".join(lines)
