"""bench/experiments/engine_pairs.py's attribution: which one-change variant accounts for a
disagreement between the engines, and which agreements it breaks."""

from bench.experiments.engine_pairs import CAUSES, VARIANTS, attribute


def _row(pb, sap, tip=0.01, **variants):
    """One grasp's outcomes: every variant as its engine's default unless given."""
    base = {"pybullet": pb, "sapien": sap}
    row = {"tip_above_table_m": tip}
    for v, (engine, *_rest) in VARIANTS.items():
        ok = variants.get(v.replace(" ", "_"), base.get(v, base[engine]))
        row[v] = [ok, "success" if ok else "slipped"]
    return row


def test_a_variant_accounts_for_the_disagreements_whose_other_outcome_it_gives():
    rows = [
        # pybullet lifts, SAPIEN does not; pybullet without rolling friction does not either
        _row(True, False, pybullet_no_rolling_friction=False),
        # the same disagreement, which nothing accounts for
        _row(True, False),
        # the engines agree; pybullet without rolling friction breaks that
        _row(True, True, pybullet_no_rolling_friction=False),
        # fingertips below the table: the engines disagree, and agree once both clip the grasp
        _row(True, False, tip=-0.002, sapien_clipped=True),
        # below the table, agreeing, and the clip makes them disagree
        _row(False, False, tip=-0.001, pybullet_clipped=True),
        # SAPIEN with the 1 mm skin gives pybullet's outcome
        _row(False, True, sapien_1_mm_skin=False),
    ]
    res = attribute(rows)
    assert (res["grasps"], res["disagree"], res["tips_below"], res["disagree_tips_below"]) == (6, 4, 2, 1)
    rolling = res["rolling friction"]
    assert (rolling["accounts_for"], rolling["of"], rolling["breaks"], rolling["of_agreeing"]) == (1, 4, 1, 2)
    table = res["fingertips pressed onto the table"]  # counted over the grasps below the table only
    assert (table["accounts_for"], table["of"], table["breaks"], table["of_agreeing"]) == (1, 1, 1, 1)
    margin = res["collision margin"]
    assert (margin["accounts_for"], margin["of"]) == (1, 4)
    assert res["closing friction"]["accounts_for"] == 0 and res["jitter_flips_pybullet"] == 0
    assert set(CAUSES) <= set(res)
