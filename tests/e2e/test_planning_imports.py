"""Which way the imports run: the harness never imports the plugin package but through the registry,
and planning with a baseline card never loads the fitting code."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path
from builders import REPO_ROOT

ROOT = REPO_ROOT


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_harness_imports_the_plugin_package_only_in_the_registry():
    offenders = sorted(
        str(p.relative_to(ROOT))
        for p in (ROOT / "benchbin").rglob("*.py")
        if p.name != "registry.py" or p.parent.name != "benchbin"
        if any(m == "benchbin_policies" or m.startswith("benchbin_policies.") for m in _imported_modules(p))
    )
    assert offenders == []


def _loaded_after(statement: str) -> set[str]:
    code = f"import sys\n{statement}\nprint('\\n'.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    return set(out.stdout.split())


def test_planning_with_a_baseline_card_does_not_load_the_fitting():
    loaded = _loaded_after("import benchbin.learn.baseline_card, benchbin_policies.gqcnn")
    assert "benchbin.learn.baseline_predict" in loaded
    assert "benchbin.learn.baseline_fit" not in loaded and "benchbin.learn.baselines" not in loaded


def test_image_grasps_dataset_draws_from_the_harness_planning_package():
    loaded = _loaded_after("import benchbin.dataset.image_grasps")
    assert "benchbin.planning.candidates" in loaded and "benchbin.planning.cem" in loaded
    assert not any(m.startswith("benchbin_policies") for m in loaded)
