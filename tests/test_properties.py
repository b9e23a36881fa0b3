"""Property-based tests (Hypothesis) of everything that reads user input: generated values of
every type and edge end with one :class:`InputError` line (exit 2 at the command line) or a valid
result, never another exception, a hang or a damaged file.

- the scenario loader: one value of the rock-pile scenario replaced by a generated one; what it
  accepts must also build a station;
- the option parsers: every integer, time and path option of every command given generated text;
- the example-set reader: generated arrays of any dtype and shape under the names it reads;
- the object-file reader: OBJ and STL files of random vertices and faces, NaN and huge values,
  faces that name no vertex, at several scales.
"""

import contextlib
import io
import string
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rockgrasp_drake import DIAGRAMS_DIR
from rockgrasp_drake.cli import make_parser
from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.scenario import (
    Scenario,
    _Tagged,
    _TagKeepingDumper,
    _TagKeepingLoader,
    load_scenario,
)
from rockgrasp_drake.numerics.learning.dataset import load_dataset

SLOW = settings(
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

#: Values of every YAML type and their edges.
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1.0, 0.5, 2.0, 1e9]),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, -1, 1, 2**31, 2**63]),
    st.booleans(),
    st.none(),
    st.text(alphabet=string.printable, max_size=20),
    st.lists(st.floats(allow_nan=True), max_size=5),
    st.dictionaries(st.sampled_from(["x", "deg", "bogus"]), st.floats(), max_size=2),
)


def _leaves(node: object, path: tuple = ()) -> list[tuple]:
    """Paths to every scalar and list of the scenario document."""
    if isinstance(node, _Tagged):
        return _leaves(node.value, (*path, "__tagged__"))
    if isinstance(node, dict):
        out = []
        for key, value in node.items():
            out += _leaves(value, (*path, key))
        return out
    if isinstance(node, list):
        out = [path]
        for i, value in enumerate(node):
            out += _leaves(value, (*path, i))
        return out
    return [path]


def _replace(node: object, path: tuple, value: object) -> object:
    if not path:
        return value
    head, rest = path[0], path[1:]
    if head == "__tagged__":
        return _Tagged(node.tag, _replace(node.value, rest, value))
    copy = dict(node) if isinstance(node, dict) else list(node)
    copy[head] = _replace(node[head], rest, value)
    return copy


DOCUMENT = yaml.load((DIAGRAMS_DIR / "rock_pile.yaml").read_text(), Loader=_TagKeepingLoader)
LEAVES = _leaves(DOCUMENT)


@pytest.mark.slow
@SLOW
@given(where=st.sampled_from(LEAVES), value=VALUES)
def test_a_scenario_with_any_one_value_changed_loads_or_is_refused_in_one_line(
    tmp_path_factory, where: tuple, value: object
) -> None:
    folder = tmp_path_factory.mktemp("scenario")
    path = folder / "s.yaml"
    text = yaml.dump(_replace(DOCUMENT, where, value), Dumper=_TagKeepingDumper)
    path.write_text(text)
    try:
        scenario = load_scenario(path)
    except InputError as err:
        assert "\n" not in str(err) and str(err).startswith(f"scenario {path}")
        return
    assert isinstance(scenario, Scenario)
    _builds_or_refuses(scenario)
    assert path.read_text() == text  # the input is never touched


def _builds_or_refuses(scenario: Scenario) -> None:
    """What the loader accepts builds a station (or is refused there, in one line)."""
    from rockgrasp_drake.station.build import build_station
    from rockgrasp_drake.station.pile import make_pile_objects

    scenario.pile.count = min(scenario.pile.count, 3)  # the pile's size is not what is tested
    try:
        station = build_station(scenario, make_pile_objects(scenario.pile, scenario.seed))
    except InputError as err:
        assert "\n" not in str(err)
        return
    assert station.plant.num_bodies() > 3


#: Options that take a value: (the command's words, the arguments it requires, its options).
OPTIONS = [
    (["scene"], [], ["--seed", "--count", "--rrd", "--scenario", "--objects"]),
    (["clear"], [], ["--seed", "--count", "--budget", "--budget-evals", "--starts"]),
    (["clear"], [], ["--max-actions", "--examples"]),
    (["collect"], ["--out", "x.npz"], ["--piles", "--grasps", "--seed", "--workers", "--executor"]),
    (["experiment", "fig6"], ["--out", "o"], ["--piles", "--max-actions", "--starts", "--workers"]),
    (["experiment", "fig5"], ["--out", "o"], ["--rotations", "--starts", "--piles"]),
    (["experiment", "table1"], ["--out", "o"], ["--k", "--grasps"]),
    (["experiment", "budget-sweep"], ["--out", "o"], ["--budgets", "--budget-mode"]),
    (["bench", "planner"], [], ["--grasps", "--seed"]),
]
TEXTS = st.one_of(
    st.text(max_size=30),
    st.integers(min_value=-(2**80), max_value=2**80).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(str),
    st.sampled_from(["", " ", "-", "--", "1s", "0s", "500ms", "1e400", "0x10", "1_000", "٣"]),
)


@settings(deadline=None, max_examples=300)
@given(
    command=st.sampled_from(OPTIONS).flatmap(
        lambda c: st.tuples(st.just(c[0]), st.just(c[1]), st.sampled_from(c[2]))
    ),
    text=TEXTS,
)
@pytest.mark.slow
def test_every_option_parses_or_is_refused_in_one_line(command, text: str) -> None:
    words, required, option = command
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            args = make_parser().parse_args([*words, f"{option}={text}", *required])
        except SystemExit as stop:
            assert stop.code == 2
            lines = err.getvalue().strip().splitlines()
            assert len(lines) == 1 and option.lstrip("-") in lines[0], lines
            return
    value = getattr(args, option.lstrip("-").replace("-", "_"))
    if isinstance(value, int):
        assert -1 < value < 2**31
    elif isinstance(value, float):
        assert 0 < value <= 3600
    elif isinstance(value, list):
        assert all(0 < v <= 100_000 for v in value)


_NAMES = ["features", "labels", "approach", "rotation", "opening", "contact", "pile_id"]
_DTYPES = st.one_of(
    hnp.floating_dtypes(),
    hnp.integer_dtypes(),
    hnp.complex_number_dtypes(),
    hnp.boolean_dtypes(),
    st.just(np.dtype("<U3")),
)


@st.composite
def _arrays(draw) -> dict:
    n = draw(st.integers(0, 6))
    arrays = {}
    for name in draw(st.lists(st.sampled_from(_NAMES), unique=True, min_size=4)):
        shape = draw(
            st.sampled_from(
                [(n,), (n, 3), (n, 18), (n + 1,), (), (n, 2, 2), (n, 18 if name == "x" else 3)]
            )
        )
        arrays[name] = draw(hnp.arrays(_DTYPES, shape))
    if draw(st.booleans()):
        arrays["schema_version"] = np.array(draw(st.sampled_from([1, 2, -1])))
    if draw(st.booleans()):
        arrays["grid_spec"] = np.array(
            draw(st.sampled_from(['{"cell": 0.04}', "{}", "not json", '{"cell": -1}']))
        )
    return arrays


@SLOW
@given(arrays=_arrays())
def test_an_example_set_of_any_arrays_loads_or_is_refused_in_one_line(
    tmp_path_factory, arrays: dict
) -> None:
    path = tmp_path_factory.mktemp("examples") / "x.npz"
    np.savez(path, **arrays)
    before = path.read_bytes()
    try:
        dataset = load_dataset(path)
    except InputError as err:
        assert "\n" not in str(err) and str(err).startswith(str(path))
        return
    finally:
        assert path.read_bytes() == before
    assert np.all(np.isfinite(dataset.features)) and np.all(np.isfinite(dataset.labels))
    assert dataset.features.dtype.kind == "f" and dataset.pile_id.dtype.kind in "iu"


def test_the_generated_scenarios_start_from_a_valid_one(tmp_path: Path) -> None:
    """The property tests mutate a document that itself loads (else they test nothing)."""
    path = tmp_path / "unchanged.yaml"
    path.write_text(yaml.dump(DOCUMENT, Dumper=_TagKeepingDumper))
    assert load_scenario(path).pile.count == 11
    assert len(LEAVES) > 30


_COORDS = st.one_of(
    st.floats(min_value=-0.2, max_value=0.2),
    st.sampled_from([0.0, 1e-12, -1e-12, 1e9, float("nan"), float("inf")]),
)


@st.composite
def _mesh_text(draw) -> tuple[str, str]:
    """An OBJ or ASCII STL file: random vertices and faces, some of them nonsense."""
    n = draw(st.integers(0, 12))
    vertices = [draw(st.tuples(_COORDS, _COORDS, _COORDS)) for _ in range(n)]
    faces = draw(st.lists(st.tuples(*[st.integers(-2, n + 2)] * 3), max_size=20))
    if draw(st.booleans()):
        lines = [f"v {x} {y} {z}" for x, y, z in vertices]
        lines += [f"f {a} {b} {c}" for a, b, c in faces]
        lines += draw(
            st.lists(st.sampled_from(["vt 0 0", "g part", "f 1", "# c", "?"]), max_size=3)
        )
        return "obj", "\n".join(lines) + "\n"
    body = []
    for a, b, c in faces:
        corners = [vertices[i] if 0 <= i < n else (0.0, 0.0, 0.0) for i in (a, b, c)]
        body += ["facet normal 0 0 1", "outer loop"]
        body += [f"vertex {x} {y} {z}" for x, y, z in corners]
        body += ["endloop", "endfacet"]
    return "stl", "solid s\n" + "\n".join(body) + "\nendsolid s\n"


@settings(SLOW, max_examples=40)
@given(mesh=_mesh_text(), scale=st.sampled_from([1.0, 0.01, 0.001, 100.0]))
def test_an_object_file_of_any_content_loads_or_is_refused_in_one_line(
    tmp_path_factory, monkeypatch, mesh: tuple[str, str], scale: float
) -> None:
    from rockgrasp_drake.station.mesh_import import load_object_files

    monkeypatch.setenv("ROCKGRASP_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))

    suffix, text = mesh
    folder = tmp_path_factory.mktemp("objects")
    path = folder / f"thing.{suffix}"
    path.write_text(text)
    try:
        specs = load_object_files(folder, scale=scale)
    except InputError as err:
        assert "\n" not in str(err)
        return
    finally:
        assert path.read_text() == text
    (spec,) = specs
    assert np.all(np.isfinite(spec.vertices)) and spec.mass > 0
