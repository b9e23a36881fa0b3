"""Paired comparisons of methods on the same piles, against known answers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.experiments.clearing import paired_rows
from rockgrasp_drake.experiments.paired import bootstrap_mean_interval, paired_difference


def test_all_piles_better_gives_the_exact_signed_rank_p_value():
    # Five positive differences: of the 2^5 equally likely sign patterns under the null, only
    # "all +" and "all −" are as extreme, so the exact two-sided p is 2/32.
    d = paired_difference([0.5, 0.6, 0.7, 0.8, 0.9], [0.4, 0.4, 0.4, 0.4, 0.4])
    assert d.p_value == pytest.approx(2 / 32)
    assert d.mean == pytest.approx(0.3)
    assert (d.a_better, d.b_better, d.n) == (5, 0, 5)
    assert 0.1 <= d.ci_low < d.mean < d.ci_high <= 0.5


def test_signed_rank_p_value_matches_enumeration_of_sign_flips():
    a = np.array([0.31, 0.52, 0.40, 0.25, 0.60, 0.47])
    b = np.array([0.30, 0.35, 0.44, 0.12, 0.33, 0.50])
    d = a - b
    ranks = np.argsort(np.argsort(np.abs(d))) + 1.0  # no ties in |d|
    w_plus = ranks[d > 0].sum()
    total = ranks.sum()
    stat = min(w_plus, total - w_plus)
    sums = (
        sum(r for r, keep in zip(ranks, signs, strict=True) if keep)
        for signs in itertools.product([False, True], repeat=len(d))
    )
    extreme = sum(min(s, total - s) <= stat + 1e-12 for s in sums)
    assert paired_difference(a, b).p_value == pytest.approx(extreme / 2 ** len(d))


def test_identical_methods_have_no_difference():
    d = paired_difference([0.2, 0.4, 0.6], [0.2, 0.4, 0.6])
    assert (d.mean, d.ci_low, d.ci_high, d.p_value) == (0.0, 0.0, 0.0, 1.0)
    assert (d.a_better, d.b_better) == (0, 0)


def test_bootstrap_interval_matches_the_exact_resampling_distribution():
    # Three values: all 27 resamples are equally likely; their means' 2.5 / 97.5 % quantiles.
    x = [0.1, 0.4, 1.0]
    exact = [np.mean(s) for s in itertools.product(x, repeat=3)]
    low, high = bootstrap_mean_interval(x, resamples=200_000)
    lo_exact, hi_exact = np.quantile(exact, [0.025, 0.975], method="inverted_cdf")
    assert low == pytest.approx(lo_exact, abs=0.02)
    assert high == pytest.approx(hi_exact, abs=0.02)
    assert bootstrap_mean_interval(x) == bootstrap_mean_interval(x)  # seeded


@pytest.mark.parametrize(
    ("a", "b"), [([0.1, 0.2], [0.1]), ([], []), ([[0.1]], [[0.2]]), ([math.nan], [0.1])]
)
def test_bad_paired_input_is_refused(a, b):
    with pytest.raises(InputError, match="paired"):
        paired_difference(a, b)


def test_fig6_pairs_later_methods_against_earlier_on_each_budget():
    by_level = {
        ("grid", "8 evaluations"): [0.2, 0.3, math.nan],
        ("ges", "8 evaluations"): [0.4, 0.5, 0.6],
        ("grid", "40 evaluations"): [0.5, 0.5, 0.5],
        ("ges", "40 evaluations"): [0.5, 0.5, 0.5],
    }
    rows = paired_rows(by_level, ("grid", "ges"))
    assert [(r["budget"], r["a"], r["b"]) for r in rows] == [
        ("8 evaluations", "ges", "grid"),
        ("40 evaluations", "ges", "grid"),
    ]
    # The pile without a rate (no action) is left out of its pair.
    assert rows[0]["piles"] == 2 and rows[0]["mean_difference"] == pytest.approx(0.2)
    assert rows[1]["mean_difference"] == 0.0 and rows[1]["wilcoxon_p"] == 1.0
