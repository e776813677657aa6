"""The layering holds: no import cycle between toho_core's subpackages, no arrow from a lower layer
to a higher one (layers: the core-layers contract of .importlinter), and the import-linter contracts
are kept. tools/import_graph.py draws the same graph as docs/import_graph.png."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _tool():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "tools" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ig():
    return _tool()


def test_no_cycle_no_upward_arrow_every_package_placed(ig):
    layers = ig.core_layers()
    dg = ig.package_graph()
    assert {"toho_core.pipeline", "toho_core.models", "toho_core.scene", "app"} <= set(dg.nodes)
    assert dg.has_edge("app", "toho_core.pipeline") and dg.has_edge("toho_core.pipeline", "toho_core.models")
    assert ig.check(dg, layers) == []


def test_the_check_finds_cycles_upward_arrows_and_unplaced_packages(ig):
    layers = [["toho_core.commands"], ["toho_core.pipeline"], ["toho_core.models", "toho_core.data"]]
    dg = nx.DiGraph([("app", "toho_core.commands"), ("toho_core.commands", "toho_core.pipeline"),
                     ("toho_core.pipeline", "toho_core.models")])
    assert ig.check(dg, layers) == []
    dg.add_edge("toho_core.models", "toho_core.data")
    dg.add_edge("toho_core.data", "toho_core.models")      # a cycle inside one layer
    dg.add_edge("toho_core.models", "toho_core.pipeline")  # upward (and a cycle)
    dg.add_edge("toho_core.pipeline", "toho_core.newpkg")  # in no layer
    problems = ig.check(dg, layers)
    assert any(p.startswith("cycle among") and "toho_core.data" in p for p in problems), problems
    assert "upward arrow: toho_core.models (stages) -> toho_core.pipeline (workflows)" in problems
    assert any("toho_core.newpkg is in no layer" in p for p in problems), problems
    dg.add_edge("toho_core.commands", "app")
    assert "upward arrow: toho_core.commands (entry points) -> app (app)" in ig.check(dg, layers)
    # the picture's red arrows: the upward ones, and the one against the flow of the data/models cycle
    dg.add_edge("toho_core.models", "toho_core.geometry")
    dg.add_edge("toho_core.data", "toho_core.geometry")
    wrong = ig.wrong_way(dg, layers + [["toho_core.geometry", "toho_core.newpkg"]])
    assert ("toho_core.models", "toho_core.pipeline") in wrong and ("toho_core.commands", "app") in wrong
    assert len(wrong & {("toho_core.models", "toho_core.data"), ("toho_core.data", "toho_core.models")}) == 1
    assert ("toho_core.pipeline", "toho_core.models") not in wrong


def test_every_core_package_is_a_node(ig):
    """A new subpackage or top-level module shows up in the graph (and so must be given a layer)."""
    names = {p.stem for p in (ROOT / "toho_core").glob("*.py") if p.stem != "__init__"}
    names |= {p.parent.name for p in (ROOT / "toho_core").glob("*/__init__.py")}
    assert {f"toho_core.{n}" for n in names} <= set(ig.package_graph().nodes)


def test_import_linter_contracts_are_kept(tmp_path):
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    assert exe, "lint-imports (import-linter, the test extra) is not installed"
    r = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "broken" in r.stdout and " 0 broken" in r.stdout
