"""The progress bar's time left counts only the items worked on in this run: a resumed job's
kept items took no time, so they must not make the rest look nearly free."""

import io

from rockgrasp_drake.core import progress
from rockgrasp_drake.core.pools import LocalPool, ResultStore, gather, run_stored


def _square(x: int) -> int:
    return x * x


def test_the_time_left_is_the_rate_of_this_runs_items_times_those_left(monkeypatch) -> None:
    clock = iter([100.0, 100.0, 100.0, 110.0, 130.0])  # start, 2 kept, 2 worked 10 s each
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
    out = io.StringIO()
    bar = progress.Progress(10, "job", stream=out)
    bar.update(1, kept=True)
    bar.update(1, kept=True)
    assert "left" not in out.getvalue()  # nothing worked on yet: no estimate
    bar.update(1)  # 10 s for the first item of this run: 7 left, 70 s
    assert out.getvalue().splitlines()[-1].endswith("~70 s left")
    bar.update(1)  # 30 s for two: 6 left, 90 s
    assert out.getvalue().splitlines()[-1].endswith("~90 s left")


def test_a_resumed_jobs_kept_items_are_marked_kept_and_its_results_are_the_same(
    tmp_path,
) -> None:
    items = [(f"n{i}", (i,)) for i in range(4)]
    store = ResultStore(tmp_path / "items", {"job": "squares"})
    out = io.StringIO()
    with progress.Progress(2, "first", stream=out) as bar:
        first = gather(
            run_stored(LocalPool(1), _square, items[:2], store),
            bar,
            "n",
            lambda k, r: f"{k}={r}",
        )
    out = io.StringIO()
    with progress.Progress(4, "again", stream=out) as bar:
        again = gather(
            run_stored(LocalPool(1), _square, items, store), bar, "n", lambda k, r: f"{k}={r}"
        )
    assert first == {"n0": 0, "n1": 1}
    assert again == {"n0": 0, "n1": 1, "n2": 4, "n3": 9}
    lines = out.getvalue().splitlines()
    assert sum(line.endswith("(kept)") for line in lines) == 2 and bar.kept == 2
