"""The house's walls (docs/architecture.md): the layers, the robot's side that cannot reach the
simulated world's ground truth, and numerics without Drake systems.

The first two walls are import-linter contracts in ``pyproject.toml``, checked here by running
``lint-imports``; each is also shown to fail when a forbidden import is added to a copy of the
package. The third is checked with grimp (the graph library under import-linter), because
import-linter cannot forbid a subpackage of an external package (``pydrake.systems``), and a
run-time check cannot tell either: importing ``pydrake.geometry`` itself loads
``pydrake.systems``.
"""

import ast
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import grimp
import pytest

REPO = Path(__file__).resolve().parent.parent
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

#: The pure numerics: modules (and packages) that must not depend on ``pydrake.systems``, even
#: through another module of the package.
NUMERICS = (
    "rockgrasp_drake.core",
    "rockgrasp_drake.numerics.grasp",
    "rockgrasp_drake.numerics.learning",
    "rockgrasp_drake.numerics.optimization",
    "rockgrasp_drake.robot.perception.cloud",
    "rockgrasp_drake.robot.perception.facets",
    "rockgrasp_drake.robot.planning.compiled",
    "rockgrasp_drake.robot.planning.sat",
)


def _lint(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", str(root / "pyproject.toml"), "--no-cache"],
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_import_contracts_hold():
    result = _lint(REPO)
    assert result.returncode == 0, result.stdout + result.stderr
    assert re.search(r"Contracts: \d+ kept, 0 broken", result.stdout), result.stdout


#: Imports a newcomer might add, each across a wall, placed inside a function (a lazy import
#: is as much a dependency as one at the top), with the contract that must catch it.
FORBIDDEN = [
    (
        "rockgrasp_drake/robot/selection.py",
        "from rockgrasp_drake.station.build import build_station",
        "cannot reach the simulated world's ground truth",
    ),
    (
        "rockgrasp_drake/robot/detector.py",
        "from rockgrasp_drake.jobs.collect import collect",
        "cannot reach the simulated world's ground truth",
    ),
    (
        "rockgrasp_drake/core/errors.py",
        "from rockgrasp_drake.jobs.episode import run_episode",
        "Layers",
    ),
    (
        "rockgrasp_drake/description/scenario.py",
        "from rockgrasp_drake.systems.referee import Referee",
        "Layers",
    ),
]


@pytest.mark.parametrize(("module", "line", "contract"), FORBIDDEN)
def test_a_forbidden_import_breaks_a_wall(tmp_path, module, line, contract):
    copy = tmp_path / "repo"
    shutil.copytree(REPO / "rockgrasp_drake", copy / "rockgrasp_drake")
    shutil.copy(REPO / "pyproject.toml", copy / "pyproject.toml")
    path = copy / module
    path.write_text(path.read_text() + f"\n\ndef _newcomer():\n    {line}  # noqa\n")
    result = _lint(copy)
    assert result.returncode != 0, result.stdout
    broken = result.stdout.split("Broken contracts")[-1]
    assert contract in broken, result.stdout
    importer = module.removesuffix(".py").replace("/", ".")
    assert importer.split(".")[1] in broken, result.stdout


def drake_systems_imports(source: str) -> list[str]:
    """The ``pydrake.systems`` modules that ``source`` imports, anywhere in it."""
    found = []
    for node in ast.walk(ast.parse(source)):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found += [n for n in names if re.match(r"pydrake\.systems(\.|$)", n)]
    return sorted(set(found))


def test_the_scanner_finds_a_lazy_drake_systems_import():
    source = "import numpy\n\ndef f():\n    from pydrake.systems.framework import LeafSystem\n"
    assert drake_systems_imports(source) == [
        "pydrake.systems.framework",
        "pydrake.systems.framework.LeafSystem",
    ]
    assert drake_systems_imports("from pydrake import systems\n") == ["pydrake.systems"]
    assert drake_systems_imports("from pydrake.math import RigidTransform\n") == []


def test_the_numerics_do_not_depend_on_drake_systems():
    graph = grimp.build_graph("rockgrasp_drake", cache_dir=None)
    numerics = {
        m for m in graph.modules if any(m == n or m.startswith(n + ".") for n in NUMERICS)
    }
    assert "rockgrasp_drake.numerics.optimization.budget" in numerics  # the list names real modules
    reached = set(numerics)
    for module in numerics:
        reached |= graph.find_upstream_modules(module)
    offenders = {}
    for module in sorted(reached):
        spec = module.replace(".", "/")
        path = REPO / f"{spec}.py"
        path = path if path.exists() else REPO / spec / "__init__.py"
        hits = drake_systems_imports(path.read_text())
        if hits:
            offenders[module] = hits
    assert not offenders, offenders


def test_the_architecture_page_lists_the_contracts_layers():
    """docs/architecture.md's layer table is the contract's, in the same order."""
    contract = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in contract["contracts"] if c["type"] == "layers")["layers"]
    page = (REPO / "docs" / "architecture.md").read_text()
    block = page.split("```layers\n", 1)[1].split("```", 1)[0]
    listed = [
        re.sub(r"\s+", " ", row.split("|", 1)[0]).strip()
        for row in block.strip().splitlines()
        if row.strip() and not row.lstrip().startswith(("#", "↓"))
    ]
    assert listed == [" : ".join(s.strip() for s in layer.split(":")) for layer in layers]


def test_the_folder_tree_is_the_layer_diagram():
    """Every layer is a package of rockgrasp_drake (the second row's siblings too, but for the
    API's one module), and no other module sits at the top, so a new module has to be placed
    in its layer's folder."""
    contract = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"]
    layers = next(c for c in contract["contracts"] if c["type"] == "layers")["layers"]
    names = [name.strip() for layer in layers for name in layer.split(":")]
    package = REPO / "rockgrasp_drake"
    for name in names:
        if name == "api":
            assert (package / "api.py").is_file()
        else:
            assert (package / name / "__init__.py").is_file(), f"layer {name} is not a package"
    top = {p.name for p in package.glob("*.py")}
    assert top == {"__init__.py", "api.py"}, sorted(top)
    folders = {p.name for p in package.iterdir() if (p / "__init__.py").is_file()}
    assert folders == set(names) - {"api"}, sorted(folders ^ (set(names) - {"api"}))
