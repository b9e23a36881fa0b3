"""The compiled kernels' warm-up loads every kernel that Python code calls, on any machine.

Which kernels one choice reaches depends on the scene, and on a synthetic warm-up scene even on
BLAS's rounding (so on the machine's CPU): the motor housing's disk test was reached by the
warm-up's dome on some machines and not on others. So this does not ask which kernels one pile
happens to use. It reads the package's source for every compiled kernel called from plain
Python (an ``@numba.njit`` function's name used inside a function that is not itself compiled),
and checks, in a fresh interpreter, that the warm-up alone gives each of them a signature.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import rockgrasp_drake

PACKAGE = Path(rockgrasp_drake.__file__).parent


def _is_njit(node: ast.FunctionDef) -> bool:
    for deco in node.decorator_list:
        target = deco.func if isinstance(deco, ast.Call) else deco
        if isinstance(target, ast.Attribute) and target.attr in ("njit", "jit"):
            return True
        if isinstance(target, ast.Name) and target.id in ("njit", "jit"):
            return True
    return False


def kernels_called_from_python() -> set[str]:
    """``module.kernel`` for every compiled kernel that some uncompiled function of the package
    refers to (by its bare name, its module's name, or an imported alias)."""
    kernels: dict[str, str] = {}  # bare name -> module, for every njit function
    trees = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(("rockgrasp_drake", *path.relative_to(PACKAGE).with_suffix("").parts))
        tree = ast.parse(path.read_text())
        trees[module] = tree
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and _is_njit(node):
                kernels.setdefault(node.name, module)
    called: set[str] = set()
    for module, tree in trees.items():
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef) or _is_njit(node):
                continue
            for sub in ast.walk(node):
                name = None
                if isinstance(sub, ast.Call) and isinstance(sub.func, ast.Name):
                    name = sub.func.id
                elif isinstance(sub, ast.Call) and isinstance(sub.func, ast.Attribute):
                    name = sub.func.attr
                if name in kernels and not module.startswith("rockgrasp_drake.benchmarks"):
                    called.add(f"{kernels[name]}.{name}")
    return called


@pytest.mark.slow
def test_the_source_reading_finds_the_housing_kernel() -> None:
    """The reading itself: the kernel that the dome missed on some machines is in the set, and a
    kernel only ever called from compiled code (the SAT pair test) is not."""
    called = kernels_called_from_python()
    assert "rockgrasp_drake.robot.planning.housing._disk_candidates" in called
    assert "rockgrasp_drake.robot.planning.sat._pair_bands" not in called
    assert len(called) >= 10


_WARM_UP = """
import importlib, sys
import numba
import numpy as np
from rockgrasp_drake.robot.detector import GraspDetector
from rockgrasp_drake.numerics.grasp import sample_grasps
from rockgrasp_drake.numerics.learning.collision_surface import GridSpec, collision_surfaces
from rockgrasp_drake.numerics.learning.dataset import Dataset
from rockgrasp_drake.robot.selection import load_compiled_kernels

rng = np.random.default_rng(1)
points = rng.uniform([-0.1, -0.1, 0.0], [0.1, 0.1, 0.05], (400, 3))
normals = np.tile([0.0, 0.0, 1.0], (400, 1))
grasps = sample_grasps(points, normals, 30, rng)
spec = GridSpec()
examples = Dataset(spec, collision_surfaces(points, grasps, spec), rng.uniform(size=30), grasps,
                   np.zeros(30, dtype=int))
load_compiled_kernels(GraspDetector(examples, k=3))
missing = []
for name in sys.argv[1:]:
    module, attr = name.rsplit(".", 1)
    kernel = getattr(importlib.import_module(module), attr)
    assert isinstance(kernel, numba.core.registry.CPUDispatcher), name
    if not kernel.signatures:
        missing.append(name)
print("missing", *missing)
"""


@pytest.mark.slow
def test_the_warm_up_loads_every_kernel_python_calls() -> None:
    called = sorted(kernels_called_from_python())
    done = subprocess.run(
        [sys.executable, "-c", _WARM_UP, *called], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    missing = done.stdout.split()[1:]
    assert not missing, f"kernels the warm-up does not load: {missing}"
