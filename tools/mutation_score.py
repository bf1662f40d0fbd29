"""Mutation scores (mutmut 3.x) for core modules, with the tests of a chosen commit.

    python tools/mutation_score.py                              every module, tests and code of HEAD
    python tools/mutation_score.py --tests-commit 61dcfb0       the same code, the tests of 61dcfb0
    python tools/mutation_score.py --modules crop noise --json out.json --survivors

It never runs in this checkout: it exports the code commit (``git archive``) into a scratch
folder under /tmp (``mut-XXXX``), replaces its ``tests/`` with the tests commit's, and for each
module writes a ``setup.cfg`` with a ``[mutmut]`` section (mutate that module only, select only its
covering test files) and runs ``mutmut run`` in the scratch folder, one module after another,
under ``nice``. mutmut copies ``benchbin/`` and ``tests/`` to ``mutants/`` and puts that folder
first on ``sys.path``; the other top-level folders are linked into it, and the plugin packages
(``benchbin_policies``, ``benchbin_models``, ``benchbin_protocols``, which the editable install maps
to this checkout) are linked there under their import names, so the tests import the scratch
copy's code, not this checkout's; the scratch copy's entry points are written there as its own
distribution metadata. ``PYTHONPATH`` names the same folder for child processes.
mutmut's own forced-fail run (every test must fail when the trampolines are told to fail) checks
that the tests run the mutated copy.

Per module it prints and (``--json``) writes killed, survived, timeout, no tests, other, total and
score = (killed + timeout) / (total - no tests - skipped); ``--survivors`` adds each survivor's diff.
A covering test file that the tests commit lacks is left out and named in the output; a test
that fails on the unmutated code of the scratch copy is an error (mutmut refuses to run).
"""

from __future__ import annotations

import argparse
import configparser
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = Path(sys.executable)
MUTMUT = PYTHON.parent / "mutmut"

# module key: (source file, the test files that import it, as paths under tests/; found with grep for
# its module name)
MODULES: dict[str, tuple[str, list[str]]] = {
    "wrench": (
        "benchbin/grasping/wrench.py",
        [
            "unit/test_grasping.py",
            "unit/test_epsilon_reference.py",
            "unit/test_robust_mean.py",
            "integration/test_supervisor.py",
        ],
    ),
    "robust": (
        "benchbin/grasping/robust.py",
        [
            "unit/test_grasping.py",
            "unit/test_robust_batch.py",
            "unit/test_robust_mean.py",
            "unit/test_robust_perturbations.py",
            "integration/test_resistance.py",
            "integration/test_dynamic_fidelity.py",
            "unit/test_protocol.py",
        ],
    ),
    "stop": (
        "benchbin/sim/stop.py",
        [
            "integration/test_stop_rule.py",
            "unit/test_stop_table.py",
            "unit/test_rig_journal.py",
            "integration/test_vgn_protocol.py",
        ],
    ),
    "noise": ("benchbin/sim/noise.py", ["unit/test_noise_reference.py", "unit/test_sim.py"]),
    "bootstrap": ("benchbin/report/bootstrap.py", ["unit/test_bootstrap_reference.py", "unit/test_report_stats.py"]),
    "crop": (
        "benchbin/vision/crop.py",
        [
            "unit/test_crop.py",
            "unit/test_crop_reference.py",
            "unit/test_gqcnn_policy.py",
            "unit/test_gqcnn_symmetries.py",  # the rotated-view crop check (split from test_gqcnn_policy.py)
            "integration/test_baseline_policies.py",
            "integration/test_datasets.py",
        ],
    ),
}

# tests that cannot pass in the scratch layout: it asserts the models package's path is the
# checkout's models/ folder, and in mutants/ that package is a link of another name
DESELECT = ["tests/unit/test_gqcnn_policy.py::test_registry_points_at_the_repository_models_folder"]
# modules whose covering tests run torch: a worker forked from the process that ran them hangs on a
# lock (a futex at 0 CPU s on crop.py, with one OpenMP thread too: torch's thread pools across the
# fork), so their workers come from mutmut's fork server, which has only collected the tests
FORKSERVER = {"benchbin/vision/crop.py"}
# import name -> folder, as the editable install maps them (pyproject.toml's package-dir)
PLUGIN_PACKAGES = {"benchbin_policies": "policies", "benchbin_models": "models", "benchbin_protocols": "protocols"}
# what mutmut itself copies into mutants/ (the rest is linked)
COPIED = {"benchbin", "tests", "setup.cfg", "pyproject.toml", "mutants"}
# mutmut's exit codes (mutmut.stats.status_by_exit_code), grouped as this report counts them
STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no_tests", 33: "no_tests", 34: "skipped"}
STATUS.update({c: "timeout" for c in (36, -24, 24, 152, 255)})
STATUS.update({c: "crashed" for c in (-11, -9)})  # the test process died (SIGSEGV, SIGKILL): detected


def git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout


def export(commit: str, dest: Path, paths: list[str] | None = None) -> None:
    """Write ``commit``'s tree (or only ``paths`` of it) into ``dest``."""
    archive = subprocess.run(["git", "archive", commit, *(paths or [])], cwd=ROOT, check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)


def make_scratch(code_commit: str, tests_commit: str, parent: Path | None, overlay: list[str] = ()) -> Path:
    """The code commit's tree with the tests commit's tests/, then each ``REV:PATH`` of ``overlay``
    written over it (e.g. test files added since the code commit); ``REV:PATH=DEST`` writes it at
    DEST (a file moved since)."""
    scratch = Path(tempfile.mkdtemp(prefix="mut-", dir=parent))
    export(code_commit, scratch)
    if git("rev-parse", tests_commit) != git("rev-parse", code_commit):
        shutil.rmtree(scratch / "tests")
        export(tests_commit, scratch, ["tests"])
    for item in overlay:
        rev, sep, path = item.partition(":")
        path, _, dest = path.partition("=")
        if not sep or not path:
            raise SystemExit(f"--overlay {item!r}: expected REV:PATH or REV:PATH=DEST")
        export(rev, scratch, [path])
        if dest and dest != path:
            (scratch / dest).parent.mkdir(parents=True, exist_ok=True)
            (scratch / path).replace(scratch / dest)
    return scratch


def link_into_mutants(scratch: Path) -> Path:
    """A fresh ``mutants/`` holding links to the scratch copy's folders mutmut does not copy."""
    mutants = scratch / "mutants"
    if mutants.exists():
        shutil.rmtree(mutants)
    mutants.mkdir()
    for entry in scratch.iterdir():
        if entry.name not in COPIED:
            (mutants / entry.name).symlink_to(entry)
    for name, folder in PLUGIN_PACKAGES.items():
        (mutants / name).symlink_to(scratch / folder)
    write_metadata(scratch, mutants)
    return mutants


def write_metadata(scratch: Path, mutants: Path) -> None:
    """The scratch copy's own distribution metadata (its pyproject's name, version and entry
    points) in ``mutants/``: first on ``sys.path``, it is the one ``importlib.metadata`` reads, so the
    plugins the tests load are the scratch copy's, whatever this checkout last installed."""
    project = tomllib.loads((scratch / "pyproject.toml").read_text())["project"]
    info = mutants / f"{project['name']}-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    groups = project.get("entry-points", {})
    (info / "entry_points.txt").write_text(
        "".join(f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n" for g, eps in groups.items())
    )


def write_config(scratch: Path, module: str, tests: list[str], extra_deselect: list[str] = ()) -> None:
    # a node id names its file by path or (a tests commit from before the folders) by file name
    by_name = {Path(t).name: t for t in tests}
    deselect = []
    for test in [*DESELECT, *extra_deselect]:
        path, _, rest = test.partition("::")
        if Path(path).name in by_name:
            deselect += ["--deselect", f"{by_name[Path(path).name]}::{rest}"]
    cfg = configparser.ConfigParser()
    cfg["mutmut"] = {
        "source_paths": "benchbin",
        "only_mutate": module,
        "pytest_add_cli_args": "\n" + "\n".join(["-p", "no:cacheprovider", "-n", "0", *deselect]),
        "pytest_add_cli_args_test_selection": "\n" + "\n".join(tests),
    }
    if module in FORKSERVER:
        cfg["mutmut"]["process_isolation"] = "forkserver"
    with open(scratch / "setup.cfg", "w") as f:
        cfg.write(f)


def results(mutants: Path, module: str) -> dict[str, int]:
    meta = json.loads((mutants / (module + ".meta")).read_text())
    return meta["exit_code_by_key"]


def summarise(codes: dict[str, int]) -> dict:
    counts = {k: 0 for k in ("killed", "survived", "timeout", "crashed", "no_tests", "skipped", "other")}
    for code in codes.values():
        counts[STATUS.get(code, "other")] += 1
    counts["total"] = len(codes)
    tested = counts["total"] - counts["no_tests"] - counts["skipped"]
    detected = counts["killed"] + counts["timeout"] + counts["crashed"]
    counts["score"] = round(detected / tested, 4) if tested else None
    return counts


def recount(prior: dict, new: dict[str, int]) -> dict:
    """``prior``'s counts with its survivors ``new`` rechecked (adding tests can only kill more)."""
    counts = {k: prior.get(k, 0) for k in ("killed", "survived", "timeout", "crashed", "no_tests", "skipped", "other")}
    counts["survived"] -= len(new)
    for code in new.values():
        counts[STATUS.get(code, "other")] += 1
    counts["total"] = prior["total"]
    tested = counts["total"] - counts["no_tests"] - counts["skipped"]
    detected = counts["killed"] + counts["timeout"] + counts["crashed"]
    counts["score"] = round(detected / tested, 4) if tested else None
    return counts


def run_module(
    scratch: Path,
    key: str,
    max_children: int,
    survivors: bool,
    recheck: dict | None = None,
    tests: list[str] = (),
    deselect: list[str] = (),
) -> dict:
    """mutmut on one module with its covering tests; ``recheck`` (a prior result of this module):
    only its survivors are run again, and the counts are the prior ones with theirs updated;
    ``tests``: these test files instead of the module's covering ones."""
    module, test_files = MODULES[key]
    test_files = list(tests) or test_files
    # a tests commit from before tests/ had its unit/integration/e2e folders holds them by name
    found = {t: next((c for c in (t, Path(t).name) if (scratch / "tests" / c).exists()), None) for t in test_files}
    present = [f"tests/{c}" for c in found.values() if c is not None]
    missing = [t for t, c in found.items() if c is None]
    mutants = link_into_mutants(scratch)
    write_config(scratch, module, present, deselect)
    env = dict(os.environ, PYTHONPATH=str(mutants), PYTHONDONTWRITEBYTECODE="1")
    names = sorted(recheck["survivors"]) if recheck else []
    cmd = ["nice", "-n", "10", str(MUTMUT), "run", "--max-children", str(max_children), *names]
    start = time.monotonic()
    proc = subprocess.run(cmd, cwd=scratch, env=env, capture_output=True, text=True)
    wall = time.monotonic() - start
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout[-6000:] + proc.stderr[-6000:])
        raise SystemExit(f"mutmut failed on {module} (exit {proc.returncode}) in {scratch}")
    codes = results(mutants, module)
    out = {"module": module, "tests": present, "missing_tests": missing, "wall_s": round(wall, 1)}
    if recheck:
        codes = {name: codes[name] for name in names}
        out["rechecked"] = len(names)
        out.update(recount(recheck, codes))
    else:
        out.update(summarise(codes))
        out["codes"] = codes
    if survivors:
        out["survivors"] = {}
        for name, code in sorted(codes.items()):
            if STATUS.get(code) == "survived":
                show = subprocess.run(
                    [str(MUTMUT), "show", name], cwd=scratch, env=env, capture_output=True, text=True, check=True
                )
                out["survivors"][name] = show.stdout
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--modules", nargs="+", choices=list(MODULES), default=list(MODULES))
    ap.add_argument("--code-commit", default="HEAD", help="commit whose code is mutated (default HEAD)")
    ap.add_argument("--tests-commit", default="HEAD", help="commit whose tests/ folder is used (default HEAD)")
    ap.add_argument("--max-children", type=int, default=1, help="mutmut's parallel workers (default 1)")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--survivors", action="store_true", help="add each surviving mutant's diff")
    ap.add_argument("--overlay", action="append", default=[], metavar="REV:PATH[=DEST]", help="write this file over")
    ap.add_argument(
        "--tests",
        nargs="+",
        default=[],
        help="these test files (paths under tests/, e.g. unit/test_crop.py) for every module",
    )
    ap.add_argument(
        "--deselect",
        action="append",
        default=[],
        metavar="NODEID",
        help="leave out this test (e.g. one that fails on the code commit's unmutated code)",
    )
    ap.add_argument("--recheck", type=Path, help="a prior --survivors JSON: run only its survivors again")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder (its path is printed)")
    ap.add_argument("--scratch-parent", type=Path, help="make the scratch folder here (default: the temp dir)")
    args = ap.parse_args(argv)
    if not MUTMUT.exists():
        raise SystemExit(f"no mutmut beside {PYTHON}: pip install mutmut")
    version = subprocess.run([str(PYTHON), "-m", "pip", "show", "mutmut"], capture_output=True, text=True).stdout
    report = {
        "code_commit": git("rev-parse", "--short", args.code_commit).strip(),
        "tests_commit": git("rev-parse", "--short", args.tests_commit).strip(),
        "mutmut": next((line.split()[-1] for line in version.splitlines() if line.startswith("Version:")), None),
        "modules": [],
    }
    prior = {}
    if args.recheck:
        prior = {row["module"]: row for row in json.loads(args.recheck.read_text())["modules"]}
        missing = [MODULES[k][0] for k in args.modules if MODULES[k][0] not in prior]
        if missing or any("survivors" not in prior[MODULES[k][0]] for k in args.modules):
            raise SystemExit(f"{args.recheck}: no survivors listed for {', '.join(missing) or 'a module'}")
    scratch = make_scratch(args.code_commit, args.tests_commit, args.scratch_parent, args.overlay)
    report["overlay"], report["deselect"] = args.overlay, args.deselect
    print(f"scratch copy: {scratch} (code {report['code_commit']}, tests {report['tests_commit']})", flush=True)
    try:
        for key in args.modules:
            row = run_module(
                scratch, key, args.max_children, args.survivors, prior.get(MODULES[key][0]), args.tests, args.deselect
            )
            report["modules"].append(row)
            print(
                f"{row['module']}: {row['killed']} killed, {row['survived']} survived, {row['timeout']} timeout, "
                f"{row['crashed']} crashed, {row['no_tests']} no tests, {row['other']} other, {row['total']} total, "
                f"score {row['score']} "
                f"({row['wall_s']} s; tests {', '.join(row['tests'])}"
                + (f"; not in the tests commit: {', '.join(row['missing_tests'])}" if row["missing_tests"] else "")
                + ")",
                flush=True,
            )
            if args.json:
                args.json.write_text(json.dumps(report, indent=2) + "\n")
    finally:
        if not args.keep:
            shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
