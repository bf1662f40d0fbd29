"""The protocol sections of how a trial protocol's comparison is read: the report, and the
sequential stop of a comparison once it is resolved."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from .strict import Strict


class ReportSpec(Strict):
    """How ``benchbin report`` reads a trial protocol's run (all optional)."""

    reference: str | None = Field(
        None, description="policy label the others are compared against (default: the first policy)"
    )
    paper: Literal["table2", "table3", "giga"] | None = Field(
        None,
        description="set the paper's Table 2 or 3 beside ours (conditions matched by heap count), or 'giga': "
        "GIGA's Table I (RSS 2021, single view, 5 objects; GSR/DR of GIGA, VGN, GPD for sim.scene pile or packed)",
    )
    paper_policies: dict[str, str] = Field(
        default_factory=dict,
        description="policy label -> the paper's row "
        "name, where the policy's name does not say it (giga: GIGA, VGN or GPD)",
    )
    seeds: int | None = Field(
        None,
        gt=0,
        description="report GSR/DR as GIGA does, mean and std over this many seeds: each condition's "
        "trials (rounds) split by index into this many groups (trial t of T in group floor(t * seeds / T)); "
        "unset: no clutter-removal section unless paper is 'giga' (then one group)",
    )


class SequentialSpec(Strict):
    """Stop a comparison once it is resolved (benchbin/run/sequential.py): trials run in paired
    rounds of ``round_size`` per condition, each condition's ``trials`` is the most it runs, and a
    policy stops once its anytime-valid test against ``reference`` is decided at ``alpha`` (shared
    by every (condition, policy) pair of the run)."""

    reference: str = Field(description="policy label the others are compared against")
    alpha: float = Field(0.05, gt=0, lt=1, description="family-wise error rate of all the run's decisions")
    round_size: int = Field(5, gt=0, description="paired trials added per round and condition")
    metric: Literal["success_rate", "percent_cleared"] = Field(
        "success_rate",
        description="per-trial value compared: successes / executed attempts, or the fraction of the heap cleared",
    )
    margin: float | None = Field(
        None,
        gt=0,
        lt=1,
        description="equivalence margin: also stop when the difference is shown to lie inside (-margin, margin)",
    )
