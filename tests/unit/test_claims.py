"""The six claims' verdicts (benchbin.reproduce.claims) on synthetic tables whose truth is known."""

import json

import numpy as np
import pytest

from benchbin.errors import ResultsError
from benchbin.reproduce import claims
from benchbin.results.frames import load_run
from benchbin.testing.synthetic_run import make_run

FC, D20 = "Force Closure", "Dex-Net 2.0"
E01, E05, E09 = "Dex-Net 2.1 eps=0.1", "Dex-Net 2.1 eps=0.5", "Dex-Net 2.1 eps=0.9"
TABLE2 = (("heap5", 5, 40), ("heap10", 10, 30))


def _table2(path, rates, **kw):
    return load_run(make_run(path, rates, conditions=TABLE2, name="table2", heap_sd=0.5, **kw))


def test_the_paper_s_ordering_reproduces_c2_and_c4(tmp_path):
    run = _table2(tmp_path / "t2", {FC: 0.45, D20: 0.8, E01: 0.8, E05: 0.55, E09: 0.9})
    c2, c4 = claims.c2_dexnet21(run), claims.c4_eps(run)
    assert c2.verdict == "reproduced" and len(c2.tests) == 4
    assert c4.verdict == "reproduced" and len(c4.tests) == 4
    for t in c2.tests + c4.tests:
        assert t.ci[0] <= t.estimate <= t.ci[1] and t.needed is None


def test_force_closure_above_dexnet_refutes_c2(tmp_path):
    run = _table2(tmp_path / "t2", {FC: 0.9, D20: 0.85, E01: 0.8, E05: 0.55, E09: 0.5})
    c2 = claims.c2_dexnet21(run)
    assert c2.verdict == "refuted"
    assert any(t.holds is False and "Force Closure" in t.name for t in c2.tests)


def test_a_close_call_is_unresolved_and_says_how_many_trials_would_decide_it(tmp_path):
    run = load_run(
        make_run(
            tmp_path / "t",
            {E01: 0.6, E05: 0.58, E09: 0.62, FC: 0.5, D20: 0.6},
            conditions=(("heap5", 5, 6),),
            name="table2",
        )
    )
    c4 = claims.c4_eps(run)
    assert c4.verdict == "unresolved"
    open_tests = [t for t in c4.tests if t.holds is None]
    assert open_tests and all(t.needed and t.needed > 6 for t in open_tests)


def test_the_paired_difference_is_the_pooled_success_difference(tmp_path):
    run = _table2(tmp_path / "t2", {FC: 0.4, D20: 0.8, E01: 0.8, E05: 0.5, E09: 0.9})
    est, ci, sd = claims.paired_success_difference(run, "heap5", E09, FC)
    a = run.attempts
    a = a[(a["condition"] == "heap5") & (a["reason"] != "no_grasp")]
    rate = a.groupby("policy")["success"].mean()
    assert est == pytest.approx(rate[E09] - rate[FC]) and ci[0] < est < ci[1] and sd > 0
    # the same seed gives the same interval
    assert claims.paired_success_difference(run, "heap5", E09, FC)[1] == ci


def test_heap_size_difference_between_two_conditions_is_independent(tmp_path):
    small = load_run(make_run(tmp_path / "s", {D20: 0.9, E09: 0.9}, conditions=(("heap5", 5, 30),)))
    large = load_run(make_run(tmp_path / "l", {D20: 0.4, E09: 0.4}, conditions=(("heap10", 10, 30),), gen_seed=1))
    est, ci, sd = claims.independent_success_difference(small, "heap5", large, "heap10", claims.LEARNED)
    assert ci[0] > 0.2 and est > ci[0] and sd > 0
    none = claims.independent_success_difference(small, "heap5", large, "heap20", claims.LEARNED)
    assert none == (None, None, None)


def test_c5_per_grasp_holds_when_the_model_s_verdict_agrees_with_the_outcome(tmp_path):
    run = _table2(tmp_path / "t2", {FC: 0.5, D20: 0.6, E01: 0.6, E05: 0.6, E09: 0.6}, verdict=True)
    c5 = claims.c5_quasi_static(run)
    grasp, ranking = c5.tests
    assert grasp.holds is True and grasp.estimate > 0.4  # the verdict agrees 80 % of the time
    assert ranking.holds is None and "no quasi-static" in ranking.note
    assert c5.verdict == "unresolved"


def test_c5_ranking_holds_refutes_or_names_the_mismatch_with_the_quasi_static_run(tmp_path):
    """C5's ranking part: Kendall tau_b of the policies' success under the quasi-static run of the
    same heaps (the chain's table2-qs) against the dynamic run, per condition, decided by its
    cluster-bootstrap interval over heaps."""
    rates = {FC: 0.1, D20: 0.3, E01: 0.5, E05: 0.7, E09: 0.9}
    dynamic = _table2(tmp_path / "dyn", rates, verdict=True)

    def qs(name, r, **kw):
        return load_run(
            make_run(tmp_path / name, r, conditions=TABLE2, name="table2", heap_sd=0.5, execution="quasi_static", **kw)
        )

    same = claims.c5_quasi_static(dynamic, 0, qs("same", {k: v * 0.5 for k, v in rates.items()}, gen_seed=3))
    ranking = same.tests[1:]
    assert [t.name.split(":")[0] for t in ranking] == ["heap5", "heap10"]
    assert all(t.holds is True and t.estimate > 0.5 and t.ci[0] > 0 for t in ranking)
    assert same.verdict == "reproduced"
    reversed_ = claims.c5_quasi_static(dynamic, 0, qs("rev", {k: 1.0 - v for k, v in rates.items()}, gen_seed=4))
    assert all(t.holds is False and t.ci[1] < 0 for t in reversed_.tests[1:]) and reversed_.verdict == "refuted"
    other = claims.c5_quasi_static(dynamic, 0, qs("other", rates, gen_seed=5, seed=9))
    (t,) = other.tests[1:]
    assert t.holds is None and "heap seed" in t.note and other.verdict == "unresolved"
    # close policies: tau's interval holds 0, and the heaps that would decide it are given
    close = {FC: 0.5, D20: 0.55, E01: 0.6, E05: 0.5, E09: 0.55}
    near = claims.c5_quasi_static(_table2(tmp_path / "dyn2", close, verdict=True), 0, qs("near", close, gen_seed=6))
    unresolved = [t for t in near.tests[1:] if t.holds is None]
    assert unresolved and all(t.needed is not None and t.needed > 0 for t in unresolved if t.estimate)


def test_c6_compares_the_heap_drop_with_the_category_gap(tmp_path):
    path = make_run(tmp_path / "t3", {E09: 0.6, D20: 0.5}, conditions=(("heap10", 10, 8), ("heap20", 20, 8)))
    lines = (path / "attempts.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    for i, r in enumerate(rows):
        r["info"] = {**(r.get("info") or {}), "target": "o/soft" if i % 3 == 0 else "o/rigid"}
    (path / "attempts.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    meta = json.loads((path / "run.json").read_text())
    meta["objects"] = {"o/soft": {"categories": ["deformable"]}}
    (path / "run.json").write_text(json.dumps(meta))
    run = load_run(path)
    (t,) = claims.c6_heap_over_properties(run).tests
    a = run.attempts
    a = a[(a["policy"] == E09) & (a["reason"] != "no_grasp")]
    s10, s20 = a[a["condition"] == "heap10"], a[a["condition"] == "heap20"]
    soft = s10["info"].map(lambda i: i["target"] == "o/soft")
    want = (s10["success"].mean() - s20["success"].mean()) - (
        s10[~soft]["success"].mean() - s10[soft]["success"].mean()
    )
    assert t.estimate == pytest.approx(want) and t.ci[0] < t.ci[1]


def test_c1_transfer_against_the_others_on_paired_validation_images(tmp_path):
    rng = np.random.default_rng(0)
    n = 3000
    label = (rng.random(n) < 0.2).astype(np.uint8)
    group = np.repeat(np.arange(n // 6), 6)
    good = np.clip(0.5 * label + rng.normal(0.3, 0.15, n), 0, 1)
    weak = np.clip(0.15 * label + rng.normal(0.3, 0.15, n), 0, 1)
    names = ["SVM", "RF", "GQ-CNN supervised", "GQ-CNN transfer"]

    def save(*scores):  # Table 1's predictions.npz with these q per classifier
        q = {f"q{i}": v for i, v in enumerate(scores)}
        np.savez_compressed(tmp_path / claims.PREDICTIONS, label=label, group=group, classifiers=json.dumps(names), **q)

    save(weak, weak, weak, good)
    c1 = claims.c1_transfer(tmp_path)
    assert c1.verdict == "reproduced" and [t.holds for t in c1.tests] == [True, True, True]
    save(good, weak, weak, weak)
    assert claims.c1_transfer(tmp_path).verdict == "refuted"


def test_a_chain_without_its_tables_names_what_is_missing(tmp_path):
    with pytest.raises(ResultsError, match="no run.json: the stage has not run"):
        claims.claim_verdicts(tmp_path)
    with pytest.raises(ResultsError, match="predictions.npz: missing"):
        claims.c1_transfer(tmp_path)


def test_claims_markdown_lists_every_claim_with_its_verdict(tmp_path):
    run = _table2(tmp_path / "t2", {FC: 0.45, D20: 0.8, E01: 0.8, E05: 0.55, E09: 0.9})
    text = claims.claims_markdown([claims.c2_dexnet21(run), claims.c4_eps(run)])
    assert "## C2:" in text and "## C4:" in text and text.count("**reproduced**") == 2
