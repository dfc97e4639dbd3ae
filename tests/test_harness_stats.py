"""Statistics against textbook values and independent computations."""
import math

import numpy as np
import pytest
from scipy import optimize, stats as sps

from catchme.eval.harness import stats


def test_wilson_and_clopper_pearson_textbook():
    # 8/10 (the thesis's detection count): standard tabulated 95 % intervals
    w = stats.rate_interval(8, 10)
    assert (w.lo, w.hi) == pytest.approx((0.4902, 0.9433), abs=1e-4) and w.rate == 0.8
    cp = stats.rate_interval(8, 10, method="exact")
    assert (cp.lo, cp.hi) == pytest.approx((0.4439, 0.9748), abs=1e-4)
    # 0/5: Clopper-Pearson upper bound 1 - 0.025**(1/5)
    assert stats.rate_interval(0, 5, method="exact").hi == pytest.approx(1 - 0.025 ** 0.2)
    # Wilson by its closed form
    k, n, z = 1, 5, sps.norm.ppf(0.975)
    ph = k / n
    c = (ph + z * z / (2 * n)) / (1 + z * z / n)
    h = z / (1 + z * z / n) * math.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n))
    r = stats.rate_interval(k, n)
    assert (r.lo, r.hi) == pytest.approx((c - h, c + h))


def test_fisher_lady_tasting_tea():
    r = stats.compare_counts(3, 4, 1, 4)
    assert r.fisher_p == pytest.approx(34 / 70)
    assert stats.compare_counts(3, 4, 1, 4, alternative="greater").fisher_p == pytest.approx(17 / 70)


def _boschloo_greater_bruteforce(x1, n1, x2, n2):
    """sup over the common rate of P(Fisher one-sided p <= observed)."""
    def fisher_p(a, b):  # P(X >= a), X hypergeometric with the table's margins
        return sps.hypergeom.sf(a - 1, n1 + n2, a + b, n1)
    obs = fisher_p(x1, x2)
    a, b = np.meshgrid(np.arange(n1 + 1), np.arange(n2 + 1), indexing="ij")
    extreme = np.vectorize(fisher_p)(a, b) <= obs * (1 + 1e-12)
    best = 0.0
    for pi in np.linspace(0, 1, 2001):
        prob = sps.binom.pmf(a, n1, pi) * sps.binom.pmf(b, n2, pi)
        best = max(best, prob[extreme].sum())
    return best


def test_boschloo_matches_bruteforce_and_beats_fisher():
    r = stats.compare_counts(6, 7, 1, 5, alternative="greater")
    assert r.boschloo_p == pytest.approx(_boschloo_greater_bruteforce(6, 7, 1, 5), rel=1e-3)
    assert r.boschloo_p <= r.fisher_p
    # degenerate: both all successes -> no evidence either way
    assert stats.compare_counts(100, 100, 5, 5).boschloo_p == 1.0


def test_mcnemar_exact_binomial():
    a = np.r_[np.ones(10), np.ones(1), np.zeros(6), np.zeros(3)].astype(bool)
    b = np.r_[np.ones(10), np.zeros(1), np.ones(6), np.zeros(3)].astype(bool)
    r = stats.mcnemar_exact(a, b)
    assert (r.only_a, r.only_b) == (1, 6)
    assert r.pvalue == pytest.approx(2 * (1 + 7) / 2**7)  # 2 P(Bin(7, 1/2) <= 1)
    assert stats.mcnemar_exact(a, a).pvalue == 1.0


def test_paired_flight_times_wilcoxon_exact_and_bootstrap():
    b = np.array([60.0, 70, 80, 90, 100, 110])
    a = b + np.array([1.0, 2, 3, 4, 5, 6])
    r = stats.paired_flight_times(a, b)
    assert r.wilcoxon_p == pytest.approx(2 / 2**6)  # all six differences positive, exact
    assert r.ratio.estimate == pytest.approx(a.sum() / b.sum())
    assert 1.0 < r.ratio.lo <= r.ratio.estimate <= r.ratio.hi
    same = stats.paired_flight_times(b, b)
    assert same.wilcoxon_p == 1.0 and (same.ratio.lo, same.ratio.hi) == (1.0, 1.0)


def test_flight_time_ratio_and_thesis_comparison():
    open_space = [120.0] * 9 + [90.0]
    r = stats.flight_time_ratio(open_space, 120.0)
    assert r.estimate == pytest.approx(0.975) and r.lo < 0.975 <= r.hi <= 1.0
    c = stats.compare_flight_times(np.full(100, 120.0), 120.0, open_space, 120.0, seed=1)
    # exact one-sided p: the single short flight falls among the 10 thesis flights
    # (10/110); scipy's two-sided p doubles it; Monte-Carlo tolerance
    assert c.permutation_p == pytest.approx(20 / 110, abs=0.025)
    assert c.difference.lo <= 0.025 <= c.difference.hi


def _independent_logit(v, y):
    nll = lambda b: -np.sum(y * (b[0] + b[1] * v) - np.logaddexp(0, b[0] + b[1] * v))
    res = optimize.minimize(nll, [0.0, 0.0], method="BFGS")
    return res.x


@pytest.mark.slow
def test_crash_speed_logistic_delta_and_profile():
    rng = np.random.default_rng(3)
    v = np.repeat(np.arange(1.0, 3.01, 0.25), 30)
    y = rng.random(v.size) < 1 / (1 + np.exp(-(v - 2.3) / 0.2))
    r = stats.crash_speed(v, y)
    b = _independent_logit(v, y.astype(float))
    assert (r.b0, r.b1) == pytest.approx(b, rel=1e-3)
    assert r.speed == pytest.approx(-b[0] / b[1], rel=1e-3)
    assert r.delta[0] < 2.3 < r.delta[1] and r.profile[0] < r.speed < r.profile[1]
    # profile and delta agree for a well-determined fit
    assert r.profile == pytest.approx(r.delta, abs=0.03)
    # speed at 10 % crash probability lies below the threshold
    assert stats.crash_speed(v, y, p=0.1).speed < r.speed


@pytest.mark.slow
def test_crash_speed_coverage_of_delta_interval():
    rng = np.random.default_rng(11)
    v = np.repeat(np.arange(1.0, 3.01, 0.25), 20)
    hits = 0
    for _ in range(60):
        y = rng.random(v.size) < 1 / (1 + np.exp(-(v - 2.2) / 0.25))
        lo, hi = stats.crash_speed(v, y).delta
        hits += lo < 2.2 < hi
    assert hits >= 50  # nominal 95 % of 60 = 57


def _profile_by_grid(v, y, s, p=0.5):
    """max over a slope grid (0 .. 1e6 per m/s) of the log-likelihood of the curve with P(s) = p."""
    lp = math.log(p / (1 - p))
    b1 = np.r_[0.0, np.geomspace(1e-4, 1e6, 4000)][:, None]
    eta = lp + b1 * (v - s)
    return float(np.max(np.sum(y * eta - np.logaddexp(0, eta), axis=1)))


@pytest.mark.slow
@pytest.mark.parametrize("crashes, speed, profile", [
    # complete separation: the estimate is the gap's middle, the interval the gap
    ([0, 0, 5, 5], 2.25, (2.0, 2.5)),
    # no crash: the 50 % speed lies above the fastest tested one, without bound
    ([0, 0, 0, 0], math.inf, (3.0, math.inf)),
    # all crashed: below the slowest
    ([5, 5, 5, 5], -math.inf, (-math.inf, 1.0)),
    # quasi-complete separation: the mixed cell's speed, a finite interval around it
    ([0, 2, 5, 5], 2.0, None),
])
def test_crash_speed_under_separation(crashes, speed, profile):
    v = np.repeat([1.0, 2.0, 2.5, 3.0], 5)
    y = np.concatenate([[1.0] * k + [0.0] * (5 - k) for k in crashes])
    r = stats.crash_speed(v, y)
    assert r.separated and r.speed == speed and all(math.isnan(x) for x in r.delta + (r.b1,))
    if profile is not None:
        assert r.profile == pytest.approx(profile, abs=2e-3)
    # independent check of the finite ends: just inside, the best curve through
    # (s, 0.5) is within chi2(0.95)/2 of the supremum; just outside it is not
    sup = max(_profile_by_grid(v, y, s) for s in np.linspace(0.5, 3.5, 301))
    crit = sps.chi2.ppf(0.95, 1) / 2
    for end, sign in zip(r.profile, (1, -1)):
        if math.isfinite(end):
            assert sup - _profile_by_grid(v, y, end + sign * 0.02) < crit
            assert sup - _profile_by_grid(v, y, end - sign * 0.02) > crit


def test_crash_speed_weak_fit_stays_one_sided_and_flat_slope_gives_none():
    # the avoid-wall runs: the 10 % point extrapolates below the tested
    # speeds; its profile interval is open below (never a huge negative number
    # presented as a bound: the status says "below")
    v = np.repeat(np.arange(1.0, 3.01, 0.25), 5)
    y = np.concatenate([[1.0] * k + [0.0] * (5 - k) for k in [2, 0, 2, 1, 2, 3, 4, 3, 1]])
    r = stats.crash_speed(v, y, p=0.1)
    assert r.b1 > 0 and r.speed < 1.0 and r.profile[0] < 1.0 < r.profile[1] < 1.2
    from catchme.eval.harness.crashspeed import bound_status
    assert [bound_status(x, 1.0, 3.0) for x in r.profile] == ["below", "within"]
    # a falling rate has no crash-speed threshold
    f = stats.crash_speed(v, v < 2.0)
    assert f.b1 < 0 and math.isnan(f.speed) and all(math.isnan(x) for x in f.profile)
