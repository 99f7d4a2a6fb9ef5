"""Bootstrap and Wilson intervals (mw_lib.evaluation.uncertainty) against hand-computed cases."""

import numpy as np
import pytest

from mw_lib.evaluation import uncertainty as u


def test_constant_values_have_a_zero_width_interval():
    assert u.bootstrap_mean_ci([0.5] * 10) == (0.5, 0.5, 0.5)


def test_bootstrap_interval_matches_the_normal_approximation():
    # 0/1 scores, p = 0.75 over 24 excerpts: the mean's standard error is sqrt(p (1 - p) / n) =
    # 0.0884, so the 95 % interval is about 0.75 +- 0.173.
    v = np.array([1.0] * 18 + [0.0] * 6)
    mean, lo, hi = u.bootstrap_mean_ci(v)
    assert mean == 0.75
    assert lo == pytest.approx(0.75 - 1.96 * 0.0884, abs=0.03)
    assert hi == pytest.approx(min(1.0, 0.75 + 1.96 * 0.0884), abs=0.03)
    assert u.bootstrap_mean_ci(v) == (mean, lo, hi)  # seeded: the same digits every time


def test_paired_difference_sees_what_the_sets_cannot():
    # Tracker b is tracker a minus 0.05 on every excerpt: the paired interval is exactly 0.05
    # wide 0, while the two sets' own intervals overlap.
    rng = np.random.default_rng(3)
    a = rng.uniform(0.2, 1.0, 24)
    b = a - 0.05
    d, lo, hi = u.paired_difference_ci(a, b)
    assert (d, lo, hi) == pytest.approx((0.05, 0.05, 0.05))
    assert u.bootstrap_mean_ci(b)[2] > u.bootstrap_mean_ci(a)[1]
    dd, dlo, dhi = u.set_difference_ci(a, b)
    assert dd == pytest.approx(0.05) and dlo < 0.0 < dhi


def test_wilson_interval_by_hand():
    # k = 18, n = 24, z = 1.96: centre (0.75 + 0.0800) / 1.1601 = 0.7155, half-width
    # 1.96 sqrt(0.0078125 + 0.0016674) / 1.1601 = 0.1645.
    p, lo, hi = u.wilson_interval(18, 24)
    assert p == 0.75
    assert lo == pytest.approx(0.5510, abs=1e-3) and hi == pytest.approx(0.8800, abs=1e-3)
    assert u.wilson_interval(24, 24)[2] == 1.0


@pytest.mark.parametrize("call, match", [
    (lambda: u.bootstrap_mean_ci([1.0]), "at least 2 values"),
    (lambda: u.bootstrap_mean_ci([1.0, np.nan]), "not finite"),
    (lambda: u.paired_difference_ci([1.0, 2.0], [1.0, 2.0, 3.0]), "one pair per excerpt"),
    (lambda: u.wilson_interval(5, 4), "0 <= k <= n"),
    (lambda: u.bootstrap_mean_ci([1.0, 2.0], level=1.5), "level must be in"),
])
def test_bad_input_is_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()
