"""benchbin reproduce --publish: a finished chain's tables as a folder to commit, read back as runs."""

import json
from pathlib import Path

import numpy as np
import pytest

from benchbin.errors import ResultsError
from benchbin.report.build import ReportOptions, build_report, write_report
from benchbin.reproduce import Chain, shipped_stages
from benchbin.reproduce import publish as pub
from benchbin.reproduce.cache import fingerprints, write_state
from benchbin.reproduce.scales import SCALES
from benchbin.results.frames import load_run
from benchbin.results.store import load_run as load_records
from benchbin.testing.synthetic_run import make_run


def _finished_chain(out: Path) -> Chain:
    """A chain folder whose published stages are done, with synthetic tables."""
    chain = Chain(out=out, scale=SCALES["reduced"], stages=shipped_stages())
    for i, name in enumerate(pub.TABLE_STAGES):
        run = make_run(out / name / "run", {"a": 0.6, "b": 0.4}, name=name, gen_seed=i)
        write_report(build_report([run], ReportOptions()), out / name / "report")
    t1 = out / "table1"
    t1.mkdir()
    (t1 / "classification.json").write_text(json.dumps({"meta": {}, "rows": []}))
    (t1 / "report.md").write_text("# Table 1\n")
    np.savez_compressed(t1 / "predictions.npz", label=np.zeros(3, np.uint8))
    (out / "claims").mkdir()
    (out / "claims" / "CLAIMS.md").write_text("# verdicts\n")
    (out / "claims" / "claims.json").write_text("{}\n")
    for stage in chain.stages:
        if stage.name in pub.PUBLISHED:
            outputs = fingerprints(stage.outputs(chain), chain.out)
            write_state(
                out,
                stage.name,
                status="done",
                key="k",
                elapsed_s=60.0,
                elapsed_before_s=30.0,
                ended="2026-12-25T04:00:00",
                outputs=outputs,
                git_commit="abc1234",
            )
    return chain


def test_a_published_chain_reads_back_as_its_runs(tmp_path):
    chain = _finished_chain(tmp_path / "chain")
    files = pub.publish(chain, tmp_path / "paper", ["benchbin", "reproduce", "--scale", "reduced"])
    rel = {p.relative_to(tmp_path / "paper").as_posix() for p in files}
    assert {
        "README.md",
        "CLAIMS.md",
        "claims.json",
        "table1/predictions.npz",
        "table2/run/attempts.jsonl.gz",
        "table3/report/report.md",
        "table2-random_urdfs/report/summary.json",
    } <= rel
    assert not any(name.endswith(".jsonl") for name in rel)  # the records only compressed
    for name in pub.TABLE_STAGES:
        here, there = load_records(tmp_path / "chain" / name / "run"), load_records(tmp_path / "paper" / name / "run")
        assert here.attempts == there.attempts and here.trials == there.trials
        assert len(load_run(tmp_path / "paper" / name / "run").attempts) == len(here.attempts)
    header = (tmp_path / "paper" / "README.md").read_text()
    assert "scale `reduced`" in header and "abc1234" in header and "benchbin reproduce --scale reduced" in header
    assert "| table2 | 1.5 min |" in header  # both sittings


def test_publishing_an_unfinished_chain_names_the_stage(tmp_path):
    chain = _finished_chain(tmp_path / "chain")
    write_state(chain.out, "table3", status="running", key="k", outputs={})
    with pytest.raises(ResultsError, match="stage table3 is running"):
        pub.publish(chain, tmp_path / "paper")
    assert not (tmp_path / "paper").exists()


def test_a_file_over_the_limit_publishes_nothing(tmp_path, monkeypatch):
    chain = _finished_chain(tmp_path / "chain")
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "old.md").write_text("kept")
    monkeypatch.setattr(pub, "MAX_FILE_BYTES", 200)
    with pytest.raises(ResultsError, match="over git's 5 MiB a file; nothing was published"):
        pub.publish(chain, tmp_path / "paper")
    assert (tmp_path / "paper" / "old.md").read_text() == "kept"
    assert not list(tmp_path.glob(".paper.publishing"))


def test_a_damaged_compressed_record_is_an_error_naming_it(tmp_path):
    chain = _finished_chain(tmp_path / "chain")
    pub.publish(chain, tmp_path / "paper")
    packed = tmp_path / "paper" / "table2" / "run" / "attempts.jsonl.gz"
    packed.write_bytes(b"not gzip")
    with pytest.raises(ResultsError, match="attempts.jsonl.gz: not a readable gzip file"):
        load_records(packed.parent)
