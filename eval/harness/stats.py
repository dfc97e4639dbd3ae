"""Statistics of a reproduction, from scipy.stats and statsmodels.

Rates get Wilson or exact (Clopper-Pearson) intervals; simulated counts are
tested against the thesis's counts with Fisher's and Boschloo's exact tests;
two policies on the same seeds are compared pairwise (exact McNemar for
success, Wilcoxon signed-rank and a paired bootstrap for flight times). Crash
against approach speed (:mod:`.crashspeed`, :func:`crash_speed` re-exported
here): the runs in words, a logistic threshold with profile-likelihood
intervals valid under separation, and exact tests of the thesis's own runs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats
from statsmodels.stats.contingency_tables import mcnemar
from statsmodels.stats.proportion import proportion_confint

_METHODS = {"wilson": "wilson", "exact": "beta", "clopper-pearson": "beta"}


@dataclass(frozen=True)
class Rate:
    """A success rate ``k / n`` with a ``1 - alpha`` interval."""

    k: int
    n: int
    lo: float
    hi: float
    method: str

    @property
    def rate(self) -> float:
        return self.k / self.n if self.n else math.nan


def rate_interval(k: int, n: int, alpha: float = 0.05, method: str = "wilson") -> Rate:
    """Interval for a binomial rate.

    Parameters
    ----------
    k, n : int
        Successes and trials.
    alpha : float
        One minus the confidence level.
    method : {"wilson", "exact"}
        Wilson score or exact Clopper-Pearson (``"clopper-pearson"`` too).
    """
    if n == 0:
        return Rate(k, n, math.nan, math.nan, method)
    lo, hi = proportion_confint(k, n, alpha=alpha, method=_METHODS[method])
    return Rate(int(k), int(n), float(lo), float(hi), method)


@dataclass(frozen=True)
class CountComparison:
    """Exact tests of H0 "same success probability" for two independent counts."""

    fisher_p: float
    boschloo_p: float
    odds_ratio: float


def compare_counts(k_sim: int, n_sim: int, k_ref: int, n_ref: int,
                   alternative: str = "two-sided") -> CountComparison:
    """Fisher and Boschloo exact tests of simulated vs reference (thesis) counts.

    ``alternative="greater"`` means the simulated rate is higher. Boschloo's
    two-sided p is twice the smaller one-sided p (scipy's convention).
    """
    table = np.array([[k_sim, k_ref], [n_sim - k_sim, n_ref - k_ref]])  # columns are samples
    fisher = stats.fisher_exact(table, alternative=alternative)
    if table.sum(axis=1).min() == 0:  # all successes or all failures in both: no evidence
        return CountComparison(1.0, 1.0, float(fisher.statistic))
    bosch = stats.boschloo_exact(table, alternative=alternative)
    return CountComparison(float(fisher.pvalue), float(min(1.0, bosch.pvalue)), float(fisher.statistic))


@dataclass(frozen=True)
class McNemar:
    """Exact McNemar test on paired binary outcomes.

    Attributes
    ----------
    only_a, only_b : int
        Pairs where only policy A (only B) succeeded: the discordant pairs.
    pvalue : float
        Exact two-sided binomial p on the discordant pairs.
    """

    only_a: int
    only_b: int
    pvalue: float


def mcnemar_exact(success_a, success_b) -> McNemar:
    """Exact McNemar test for two policies run on the same seeds (paired)."""
    a, b = np.asarray(success_a, bool), np.asarray(success_b, bool)
    if a.shape != b.shape:
        raise ValueError("paired outcomes must have the same length")
    table = [[np.sum(a & b), np.sum(a & ~b)], [np.sum(~a & b), np.sum(~a & ~b)]]
    only_a, only_b = int(table[0][1]), int(table[1][0])
    p = 1.0 if only_a + only_b == 0 else float(mcnemar(table, exact=True).pvalue)
    return McNemar(only_a, only_b, p)


@dataclass(frozen=True)
class Interval:
    """A point estimate with a ``1 - alpha`` interval."""

    estimate: float
    lo: float
    hi: float


def _bootstrap(data, statistic, seed, n_resamples, alpha, paired) -> Interval:
    """``statistic(*data, axis=-1)``: all resamples at once (scipy's own
    resamples, so the interval of a statistic reduced one resample at a time)."""
    est = float(statistic(*data))
    if all(np.ptp(d) == 0 for d in data) or len(data[0]) < 2:
        return Interval(est, est, est)  # no variability to resample
    res = stats.bootstrap(data, statistic, paired=paired, vectorized=True, n_resamples=n_resamples,
                          confidence_level=1 - alpha, method="percentile",
                          rng=np.random.default_rng(seed))
    return Interval(est, float(res.confidence_interval.low), float(res.confidence_interval.high))


def flight_time_ratio(times, possible, alpha: float = 0.05, n_resamples: int = 2000,
                      seed: int = 0) -> Interval:
    """The thesis's long-test metric, total flight time over total possible
    time, with a percentile bootstrap interval over flights."""
    t, p = np.asarray(times, float), np.broadcast_to(np.asarray(possible, float), np.shape(times))
    return _bootstrap((t, np.array(p)), lambda t, p, axis=-1: np.sum(t, axis=axis) / np.sum(p, axis=axis), seed, n_resamples, alpha,
                      paired=True)


@dataclass(frozen=True)
class FlightTimeComparison:
    """Simulated vs thesis flight times (independent samples).

    Attributes
    ----------
    difference : Interval
        Simulated minus thesis flight-time ratio, bootstrap interval.
    permutation_p : float
        Two-sided permutation test of the difference in mean per-flight
        fraction of possible time (exact under ties, unlike Mann-Whitney's
        normal approximation, which matters: most flights last the full time).
    """

    difference: Interval
    permutation_p: float


def compare_flight_times(sim_times, sim_possible, ref_times, ref_possible, alpha: float = 0.05,
                         n_resamples: int = 2000, seed: int = 0) -> FlightTimeComparison:
    """Compare simulated flight times with the thesis's flights."""
    fs = np.asarray(sim_times, float) / np.asarray(sim_possible, float)
    fr = np.asarray(ref_times, float) / np.asarray(ref_possible, float)
    diff = _bootstrap((fs, fr), lambda a, b, axis=-1: np.mean(a, axis=axis) - np.mean(b, axis=axis), seed, n_resamples, alpha,
                      paired=False)
    if np.ptp(np.r_[fs, fr]) == 0:
        return FlightTimeComparison(diff, 1.0)
    perm = stats.permutation_test((fs, fr), lambda a, b, axis: np.mean(a, axis) - np.mean(b, axis),
                                  vectorized=True, n_resamples=n_resamples, rng=np.random.default_rng(seed))
    return FlightTimeComparison(diff, float(perm.pvalue))


@dataclass(frozen=True)
class PairedFlightTimes:
    """Policy A vs policy B flight times on the same seeds.

    Attributes
    ----------
    ratio : Interval
        Total flight time of A over that of B, paired bootstrap interval.
    wilcoxon_p : float
        Two-sided Wilcoxon signed-rank test of the per-seed differences
        (zero differences dropped; 1.0 when all are zero).
    n_pairs : int
    """

    ratio: Interval
    wilcoxon_p: float
    n_pairs: int


def paired_flight_times(times_a, times_b, alpha: float = 0.05, n_resamples: int = 2000,
                        seed: int = 0) -> PairedFlightTimes:
    """Paired comparison of two policies' flight times (same seeds, same order)."""
    a, b = np.asarray(times_a, float), np.asarray(times_b, float)
    if a.shape != b.shape:
        raise ValueError("paired flight times must have the same length")
    ratio = _bootstrap((a, b), lambda a, b, axis=-1: np.sum(a, axis=axis) / np.sum(b, axis=axis), seed, n_resamples, alpha, paired=True)
    return PairedFlightTimes(ratio, signed_rank_p(a, b), len(a))


def signed_rank_p(a, b) -> float:
    """Two-sided Wilcoxon signed-rank p of paired samples ``a - b`` (zero
    differences dropped; 1.0 when every difference is zero)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if not np.any(a - b):
        return 1.0
    return float(stats.wilcoxon(a, b, zero_method="wilcox").pvalue)


def stratified_bootstrap(strata, statistic, n_resamples: int = 2000, alpha: float = 0.05,
                         rng=0) -> Interval:
    """Percentile bootstrap of a statistic of paired observations, pairs
    resampled with replacement within each stratum (e.g. a speed cell, so every
    resample keeps the design's runs per cell).

    Parameters
    ----------
    strata : sequence of int arrays
        Indices of the observations in each stratum (together, each index once).
    statistic : callable
        ``statistic(idx) -> float`` on an index array into the caller's data.
    n_resamples : int
    alpha : float
        One minus the confidence level.
    rng : int or numpy.random.Generator
        Seed, or a generator to draw from (then successive calls continue
        one stream).

    Returns
    -------
    Interval
        ``statistic`` on all observations, and the percentile interval.
    """
    strata = [np.asarray(g, int) for g in strata if len(g)]
    if not strata:
        raise ValueError("stratified_bootstrap needs at least one non-empty stratum")
    rng = np.random.default_rng(rng)  # a Generator is returned unaltered
    vals = [statistic(np.concatenate([g[rng.integers(0, len(g), len(g))] for g in strata]))
            for _ in range(n_resamples)]
    est = float(statistic(np.sort(np.concatenate(strata))))
    return Interval(est, float(np.percentile(vals, 100 * alpha / 2)),
                    float(np.percentile(vals, 100 - 100 * alpha / 2)))


# Crash against speed lives in its own module; re-exported here, where
# callers have always found it.
from .crashspeed import CrashSpeed, crash_speed  # noqa: E402,F401


def consistent(p_value: float, alpha: float = 0.05) -> bool:
    """Verdict: no evidence against equality at level ``alpha``."""
    return bool(p_value >= alpha)
