"""Crash against approach speed: what the runs show, a threshold where one
describes them, and a test of the thesis's own runs against the simulated curve.

Four questions, one function each:

* :func:`crash_pattern` -- what the runs show, in words: no crash at all,
  a crash in every run, outcomes separated by speed (a gap with no crash
  below and a crash in every run above), or a crash rate that falls
  significantly somewhere as speed rises (not monotone).
* :func:`crash_speed` -- the speed at crash probability ``p`` from a
  logistic model with a non-negative slope, with a profile-likelihood
  interval that stays valid under separation and a delta-method interval
  where the fit is finite.
* :func:`bound_status` -- where a value lies relative to the tested speeds;
  a bound outside them is reported as "below" / "above", never as a number.
* :func:`thesis_runs_test` -- exact tests of the thesis's per-run outcomes
  under the simulated crash probability at each thesis speed.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

WITHIN, BELOW, ABOVE, UNDEFINED = "within", "below", "above", "undefined"

# Slopes (per m/s) the profile searches over: up to e^20, so a step between
# two cells 0.01 m/s apart is approximated to well below the chi-square crit.
_LOG_B1 = (-12.0, 20.0)


def speed_cells(speeds, crashed):
    """Runs grouped by speed: sorted unique speeds, crash counts, run counts."""
    v, y = np.asarray(speeds, float), np.asarray(crashed, bool)
    if v.shape != y.shape or v.size == 0:
        raise ValueError("speeds and crashed must be non-empty and of equal length")
    u, inv = np.unique(v, return_inverse=True)
    return u, np.bincount(inv, weights=y, minlength=u.size).astype(int), np.bincount(inv, minlength=u.size)


def bound_status(x: float, lo: float, hi: float) -> str:
    """``"below"`` / ``"above"`` the tested speeds ``[lo, hi]``, ``"within"``,
    or ``"undefined"`` (NaN)."""
    if x is None or math.isnan(x):
        return UNDEFINED
    tol = 1e-9 * max(1.0, abs(hi))
    return BELOW if x < lo - tol else ABOVE if x > hi + tol else WITHIN


def _binom_ll(k, n, r):
    """Binomial log-likelihood with 0 log 0 = 0."""
    k, n, r = np.asarray(k, float), np.asarray(n, float), np.asarray(r, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(k > 0, k * np.log(r), 0.0)
        b = np.where(n - k > 0, (n - k) * np.log1p(-r), 0.0)
    return float(np.sum(a + b))


def isotonic_rates(k, n):
    """Non-decreasing crash rates closest to ``k / n`` (weights ``n``): the
    monotone maximum-likelihood fit (pool-adjacent-violators)."""
    return optimize.isotonic_regression(np.asarray(k, float) / n, weights=np.asarray(n, float)).x


def _iso_lr(k, n):
    """Likelihood-ratio statistic of the saturated against the isotonic fit."""
    return max(0.0, 2.0 * (_binom_ll(k, n, k / n) - _binom_ll(k, n, isotonic_rates(k, n))))


@dataclass(frozen=True)
class Monotonicity:
    """Test of "the crash rate does not fall as speed rises".

    Attributes
    ----------
    statistic : float
        ``2 (loglik saturated - loglik isotonic)``: zero when the cell rates
        never fall.
    pvalue : float
        Permutation p (1.0 when ``statistic`` is zero).
    drop : tuple or None
        The clearest fall, ``(slow speed, crashes, n, fast speed, crashes, n,
        one-sided Fisher p)``: the pair of cells with a lower rate at the
        faster speed and the smallest Fisher p; None if no rate falls.
    """

    statistic: float
    pvalue: float
    drop: tuple | None


def monotonicity_test(v, k, n, n_permutations: int = 2000, seed: int = 0) -> Monotonicity:
    """Is the crash rate non-decreasing in speed?

    The statistic is the likelihood ratio of the saturated model (one rate
    per cell) against the isotonic one (rates non-decreasing in speed). Under
    the null of a monotone rate its distribution is largest, asymptotically,
    when all cells share one rate (Robertson, Wright & Dykstra 1988, ch. 2);
    then runs are exchangeable across cells, so the p-value comes from
    permuting the outcomes over the runs (``n_permutations``, fixed seed,
    ``(1 + #{T* >= T}) / (1 + B)``).

    Parameters
    ----------
    v, k, n : array_like
        Cell speeds (increasing), crashes and runs per cell.
    """
    v, k, n = np.asarray(v, float), np.asarray(k, int), np.asarray(n, int)
    t = _iso_lr(k, n)
    falls = [(i, j) for i in range(len(v)) for j in range(i + 1, len(v)) if k[j] / n[j] < k[i] / n[i]]
    drop = None
    if falls:
        ps = [stats.fisher_exact([[k[i], n[i] - k[i]], [k[j], n[j] - k[j]]], alternative="greater").pvalue
              for i, j in falls]
        i, j = falls[int(np.argmin(ps))]
        drop = (float(v[i]), int(k[i]), int(n[i]), float(v[j]), int(k[j]), int(n[j]), float(min(ps)))
    if t <= 1e-12:
        return Monotonicity(0.0, 1.0, drop)
    y = np.repeat(np.r_[np.zeros(len(v)), np.ones(len(v))], np.c_[n - k, k].T.ravel())  # any run order
    edges = np.r_[0, np.cumsum(n)[:-1]]
    perm = np.random.default_rng(seed).permuted(np.tile(y, (n_permutations, 1)), axis=1)
    ks = np.add.reduceat(perm, edges, axis=1)
    hits = sum(_iso_lr(kk, n) >= t - 1e-9 for kk in ks)
    return Monotonicity(float(t), (1 + hits) / (1 + n_permutations), drop)


@dataclass(frozen=True)
class CrashPattern:
    """What a protocol's runs show about crash against speed.

    Attributes
    ----------
    kind : str
        ``"no crash"``, ``"all crashed"``, ``"separated"`` (no crash up to one
        speed, a crash in every run from the next), ``"quasi-separated"`` (the
        same with one mixed cell between), ``"not monotone"`` (the rate falls
        significantly somewhere), ``"no rise"`` (rates overlap and the
        logistic slope is not positive) or ``"graded"`` (a rising rate with
        overlapping outcomes: the logistic threshold describes it).
    words : str
        The finding in one sentence fragment, speeds as tested.
    safe_up_to : float or None
        Highest speed up to which no run crashed (None if the slowest cell had
        a crash).
    crash_from : float or None
        Lowest speed from which every run crashed (None if the fastest cell
        had a safe run).
    monotonicity : Monotonicity
    lo, hi : float
        Slowest and fastest tested speed.
    """

    kind: str
    words: str
    safe_up_to: float | None
    crash_from: float | None
    monotonicity: Monotonicity
    lo: float
    hi: float

    @property
    def threshold_describes(self) -> bool:
        """Whether a speed at a crash probability summarises the runs."""
        return self.kind not in ("not monotone", "no rise")


def _kn(k, n):
    return f"{k}/{n}"


def crash_pattern(speeds, crashed, alpha: float = 0.05, n_permutations: int = 2000,
                  seed: int = 0) -> CrashPattern:
    """Say in words what crash/no-crash runs at several speeds show.

    Separation is checked first (it implies a monotone rate); otherwise the
    rate is called "not monotone" when :func:`monotonicity_test` rejects at
    ``alpha``, and "no rise" when the unconstrained logistic slope is <= 0.
    """
    v, k, n = speed_cells(speeds, crashed)
    lo, hi, total, runs = float(v[0]), float(v[-1]), int(k.sum()), int(n.sum())
    with_crash, with_safe = np.flatnonzero(k > 0), np.flatnonzero(k < n)
    safe_up_to = (hi if not with_crash.size else float(v[with_crash[0] - 1]) if with_crash[0] > 0 else None)
    crash_from = (lo if not with_safe.size else float(v[with_safe[-1] + 1]) if with_safe[-1] < v.size - 1
                  else None)
    mono = monotonicity_test(v, k, n, n_permutations, seed)

    def out(kind, words):
        return CrashPattern(kind, words, safe_up_to, crash_from, mono, lo, hi)

    if total == 0:
        return out("no crash", f"no crash up to {hi:.2f} m/s ({runs} runs from {lo:.2f} m/s)")
    if total == runs:
        return out("all crashed", f"crashed at every speed from {lo:.2f} m/s ({runs} runs up to {hi:.2f} m/s)")
    # between the all-safe cells and the all-crash cells: the mixed zone
    a, b = int(with_crash[0]), int(with_safe[-1])
    if a == b:
        mixed = f"{_kn(k[a], n[a])} crashed at {v[a]:.2f} m/s"
    else:
        mixed = (f"mixed outcomes from {v[a]:.2f} to {v[b]:.2f} m/s ("
                 + ", ".join(f"{_kn(kk, nn)}" for kk, nn in zip(k[a:b + 1], n[a:b + 1])) + " crashed)")
    words = ", ".join(([f"no crash up to {safe_up_to:.2f} m/s"] if safe_up_to is not None else [])
                      + ([mixed] if a <= b else [])
                      + ([f"a crash in every run from {crash_from:.2f} m/s"] if crash_from is not None else []))
    if a > b:  # every cell all-safe or all-crash, the safe ones below
        return out("separated", words)
    if a == b:
        return out("quasi-separated", words)
    if mono.pvalue < alpha:
        s1, k1, n1, s2, k2, n2, _ = mono.drop
        return out("not monotone", f"crash rate not monotone in speed: {_kn(k1, n1)} crashed at {s1:.2f} m/s "
                                   f"but {_kn(k2, n2)} at {s2:.2f} m/s (isotonic likelihood-ratio "
                                   f"permutation p = {mono.pvalue:.3g})")
    b1 = _logit_fit(np.asarray(speeds, float), np.asarray(crashed, float))[0][1]
    if not b1 > 0:
        return out("no rise", f"crash rate does not rise with speed (logistic slope {b1:.2f} per m/s): {words}")
    return out("graded", words)


def _logit_fit(v, y):
    """Unconstrained logistic MLE ``(b0, b1)``, its covariance and log-likelihood."""
    from statsmodels.discrete.discrete_model import Logit  # not statsmodels.api: a third of the import
    from statsmodels.tools.tools import add_constant

    with warnings.catch_warnings():  # near-separated fits warn; the caller checks the slope
        warnings.simplefilter("ignore")
        fit = Logit(y, add_constant(v, has_constant="add")).fit(disp=0, maxiter=200)
    return np.asarray(fit.params), np.asarray(fit.cov_params()), float(fit.llf)


@dataclass(frozen=True)
class CrashSpeed:
    """Speed at crash probability ``p`` under ``P(crash) = 1 / (1 + exp(-(b0 +
    b1 v)))`` with ``b1 >= 0`` (steps, ``b1 -> inf``, included).

    Attributes
    ----------
    p : float
        The crash probability the speed refers to (0.5: the threshold).
    speed : float
        Maximum-likelihood speed (m/s) at probability ``p``: the fit's when
        it is finite; the middle of the gap under complete separation; the
        mixed cell's speed under quasi-complete separation; ``+inf`` with no
        crash, ``-inf`` with all crashed; NaN when the slope is not positive.
    delta : tuple of float
        Delta-method ``1 - alpha`` interval; NaN unless the fit is finite
        with a positive slope.
    profile : tuple of float
        Profile-likelihood interval: the speeds ``s`` whose best curve with
        ``P(s) = p`` and ``b1 >= 0`` is within ``chi2_1(1 - alpha) / 2`` of the
        supremum of the log-likelihood. Valid under separation (the
        supremum is then a step); may be infinite on either side; NaN when
        the slope is not positive.
    b0, b1 : float
        Unconstrained logistic coefficients; NaN when ``separated``.
    separated : bool
        No finite fit: no crash, all crashed, or (quasi-)complete separation.
    """

    p: float
    speed: float
    delta: tuple[float, float]
    profile: tuple[float, float]
    b0: float
    b1: float
    separated: bool


def _loglik(eta, y):
    return float(np.sum(y * eta - np.logaddexp(0.0, eta)))


def _profile_ll(s, lp, v, y):
    """max over ``b1 in [0, inf]`` of the log-likelihood of ``logit = lp + b1 (v - s)``
    (concave in ``b1``, so a bounded scalar search plus both ends)."""
    d = v - s
    best = _loglik(np.full_like(v, lp), y)
    res = optimize.minimize_scalar(lambda t: -_loglik(lp + math.exp(t) * d, y), bounds=_LOG_B1,
                                   method="bounded", options={"xatol": 1e-4})
    best = max(best, -res.fun)
    at = np.abs(d) < 1e-12  # the step limit: P = p exactly at s, 0 below, 1 above
    if not (np.any((d > 0) & (y == 0) & ~at) or np.any((d < 0) & (y == 1) & ~at)):
        best = max(best, _loglik(np.full(int(at.sum()), lp), y[at]))
    return best


def _endpoint(gap, s0, sign, edge, width):
    """Where ``gap`` (negative inside the interval, at ``s0``) turns positive
    going from ``s0`` in direction ``sign``: first tried at the tested edge,
    then ever further out; +-inf when it never does."""
    inside = s0
    trials = ([edge] if sign * (edge - s0) > 0 else []) + [
        max(s0, edge) + width * 1.6**i if sign > 0 else min(s0, edge) - width * 1.6**i for i in range(60)]
    for far in trials:
        if gap(far) > 0:
            if gap(inside) >= 0:  # a step fit's s0 can sit on the boundary itself
                return float(inside)
            return float(optimize.brentq(gap, *sorted((inside, far)), xtol=1e-6))
        inside = far
    return sign * math.inf


def crash_speed(speeds, crashed, p: float = 0.5, alpha: float = 0.05) -> CrashSpeed:
    """Speed at crash probability ``p`` from crash/no-crash runs at several speeds.

    Parameters
    ----------
    speeds : array_like
        Approach speed (m/s) of each run.
    crashed : array_like of bool
        Whether the run crashed.
    p : float
        Crash probability of the reported speed.
    alpha : float
        One minus the confidence level.

    Notes
    -----
    The supremum of the log-likelihood over non-negative slopes is the
    finite fit's when crashes and safe runs overlap in speed and the fitted
    slope is positive; under (quasi-)complete separation it is a step
    (log-likelihood 0, or that of the one mixed cell at its own rate). A
    non-positive fitted slope gives no threshold (all fields NaN but the
    coefficients). Values outside the tested speeds are returned as
    computed; :func:`bound_status` says so.
    """
    v, y = np.asarray(speeds, float), np.asarray(crashed, float)
    cv, ck, cn = speed_cells(v, y.astype(bool))
    lp, nan2 = math.log(p / (1 - p)), (math.nan, math.nan)
    lo, hi = float(cv[0]), float(cv[-1])
    width = max(hi - lo, 0.25)
    safe, crash = v[y == 0], v[y == 1]
    b0 = b1 = math.nan
    delta = nan2
    if not crash.size:
        sup, s0, est = 0.0, hi + width, math.inf
    elif not safe.size:
        sup, s0, est = 0.0, lo - width, -math.inf
    elif safe.max() < crash.min():
        sup, est = 0.0, 0.5 * (safe.max() + crash.min())
        s0 = est
    elif safe.max() == crash.min():
        m = int(np.flatnonzero(cv == crash.min())[0])
        sup, est = _binom_ll(ck[m], cn[m], ck[m] / cn[m]), float(cv[m])
        # the supremum is approached from the side where P(m) can reach the cell's rate
        r = ck[m] / cn[m]
        s0 = est + (1e-4 if r < p else -1e-4 if r > p else 0.0)
    else:
        (b0, b1), cov, sup = _logit_fit(v, y)
        if not b1 > 0:
            return CrashSpeed(p, math.nan, nan2, nan2, float(b0), float(b1), False)
        est = s0 = (lp - b0) / b1
        grad = np.array([-1.0 / b1, -(lp - b0) / b1**2])
        se = math.sqrt(float(grad @ cov @ grad))
        z = stats.norm.ppf(1 - alpha / 2)
        delta = (float(est - z * se), float(est + z * se))
    crit = stats.chi2.ppf(1 - alpha, 1)

    def gap(s):
        return 2.0 * (sup - _profile_ll(s, lp, v, y)) - crit

    profile = (_endpoint(gap, s0, -1.0, lo, width), _endpoint(gap, s0, 1.0, hi, width))
    return CrashSpeed(p, float(est), delta, profile, float(b0), float(b1), bool(math.isnan(b1)))


def crash_curve(k, n):
    """Simulated crash probability per tested speed for :func:`thesis_runs_test`.

    The isotonic (non-decreasing, maximum-likelihood) fit of the cell rates
    pools cells into blocks of equal rate; each block's rate is smoothed to
    ``(K + 0.5) / (N + 1)`` over its ``K`` crashes in ``N`` runs, so no
    probability is 0 or 1 (no log 0) while a block of many crash-free runs
    keeps a small probability; a last isotonic pass keeps the smoothed rates
    non-decreasing.
    """
    k, n = np.asarray(k, float), np.asarray(n, float)
    iso = isotonic_rates(k, n)
    block = np.r_[0, np.cumsum(~np.isclose(np.diff(iso), 0.0, atol=1e-12))]
    kb, nb = np.bincount(block, weights=k), np.bincount(block, weights=n)
    return optimize.isotonic_regression(((kb + 0.5) / (nb + 1))[block], weights=n).x


@dataclass(frozen=True)
class RunsTest:
    """The thesis's own runs tested against the simulated crash curve.

    Attributes
    ----------
    speeds, crashed : tuple
        The thesis runs inside the tested speeds (the ones tested).
    left_out : tuple of float
        Thesis speeds outside the tested speeds: left out, not extrapolated.
    prob : tuple of float
        Simulated crash probability at each tested thesis speed.
    crashes : int
        Thesis crashes among the tested runs.
    expected : float
        Crashes the simulated curve expects there.
    loglik_p : float
        Exact p of the outcome vector: P(loglik <= observed), all ``2^n``
        outcome vectors enumerated.
    count_p : float
        Exact two-sided Poisson-binomial p of the crash count (outcomes no
        more likely than the observed count).
    pvalue : float
        Bonferroni over the two: ``min(1, 2 min(loglik_p, count_p))``.
    min_pvalue : float
        Smallest ``pvalue`` any outcome vector could give under ``prob``; if
        it is not below alpha the test cannot reject.
    """

    speeds: tuple
    crashed: tuple
    left_out: tuple
    prob: tuple
    crashes: int
    expected: float
    loglik_p: float
    count_p: float
    pvalue: float
    min_pvalue: float


_MAX_RUNS = 20  # 2^20 outcome vectors: the enumeration's ceiling


def thesis_runs_test(cell_speeds, cell_crashes, cell_runs, runs) -> RunsTest:
    """Exact tests of the thesis's per-run outcomes under the simulated curve.

    The simulated crash probability at a thesis speed is :func:`crash_curve`
    linearly interpolated between tested speeds; thesis runs outside the
    tested speeds are left out (``left_out``), not extrapolated. Two exact
    tests, combined by Bonferroni: the whole outcome vector (probability of
    outcome vectors at most as likely as the observed one) and the crash
    count (Poisson-binomial).

    Parameters
    ----------
    cell_speeds, cell_crashes, cell_runs : array_like
        Simulated cells: speed (increasing), crashes, runs.
    runs : sequence of (float, bool)
        The thesis's runs, ``(speed, crashed)``.
    """
    cv = np.asarray(cell_speeds, float)
    tol = 1e-9
    inside = [(float(s), bool(c)) for s, c in runs if cv[0] - tol <= s <= cv[-1] + tol]
    left = tuple(float(s) for s, _ in runs if not cv[0] - tol <= s <= cv[-1] + tol)
    if len(inside) > _MAX_RUNS:
        raise ValueError(f"{len(inside)} thesis runs: the exact test enumerates 2^n outcomes, n <= {_MAX_RUNS}")
    if not inside:
        return RunsTest((), (), left, (), 0, 0.0, math.nan, math.nan, math.nan, math.nan)
    s = np.array([r[0] for r in inside])
    y = np.array([r[1] for r in inside], bool)
    q = np.interp(s, cv, crash_curve(cell_crashes, cell_runs))
    bits = (np.arange(2 ** len(q))[:, None] >> np.arange(len(q))) & 1
    ll = bits @ np.log(q) + (1 - bits) @ np.log1p(-q)
    prob = np.exp(ll)
    obs = float(y @ np.log(q) + (~y) @ np.log1p(-q))
    rtol = 1e-9 * max(1.0, abs(obs))
    loglik_p = float(min(1.0, prob[ll <= obs + rtol].sum()))
    min_loglik_p = float(prob[ll <= ll.min() + rtol].sum())
    pmf = stats.poisson_binom(q).pmf(np.arange(len(q) + 1))
    k = int(y.sum())
    count_p = float(min(1.0, pmf[pmf <= pmf[k] * (1 + 1e-7)].sum()))
    min_count_p = float(pmf[pmf <= pmf.min() * (1 + 1e-7)].sum())
    return RunsTest(tuple(s.tolist()), tuple(y.tolist()), left, tuple(q.tolist()), k, float(q.sum()),
                    loglik_p, count_p, min(1.0, 2 * min(loglik_p, count_p)),
                    min(1.0, 2 * min(min_loglik_p, min_count_p)))


@dataclass(frozen=True)
class BandTest:
    """The simulated 10 %-50 % crash-speed band against the thesis's range.

    Attributes
    ----------
    lo, hi : float
        Band ends: the lower profile bound of the 10 % speed and the upper one
        of the 50 % speed (raw values, possibly infinite or outside the tested
        speeds).
    status : tuple of str
        :func:`bound_status` of each end.
    outcome : bool or None
        False: the band meets the thesis range with both ends inside the
        tested speeds. True: the band lies wholly below or above the range
        (decided by an end that is inside, or clipped on the far side).
        None: not testable (an end the decision rests on is clipped or
        undefined, so the test could not have failed that way).
    why : str
    """

    lo: float
    hi: float
    status: tuple[str, str]
    outcome: bool | None
    why: str


def band_test(v10: CrashSpeed, v50: CrashSpeed, tested: tuple[float, float],
              thesis_range: tuple[float, float]) -> BandTest:
    """Does the simulated band from the 10 % to the 50 % crash speed (profile
    intervals) meet the thesis's range of onset speeds?

    Each end is known only as far as the tested speeds reach: an end below
    the slowest tested speed could be anywhere below it, one above the
    fastest anywhere above. The band fails when it is certainly below or
    above the range; it passes only when it meets the range with both ends
    inside the tested speeds; otherwise it is not testable.
    """
    t_lo, t_hi = thesis_range
    lo, hi = tested
    b_lo, b_hi = min(v10.profile[0], v50.profile[0]), max(v10.profile[1], v50.profile[1])
    st = (bound_status(b_lo, lo, hi), bound_status(b_hi, lo, hi))
    if UNDEFINED in st:
        return BandTest(b_lo, b_hi, st, None, "no crash-speed threshold: the logistic slope is not positive")

    def span(x, s):  # the values an end can take, given its status
        return (x, x) if s == WITHIN else (-math.inf, lo) if s == BELOW else (hi, math.inf)

    (lo_min, _), (_, hi_max) = span(b_lo, st[0]), span(b_hi, st[1])
    if hi_max < t_lo:
        return BandTest(b_lo, b_hi, st, True, "the band lies below the thesis range")
    if lo_min > t_hi:
        return BandTest(b_lo, b_hi, st, True, "the band lies above the thesis range")
    if st == (WITHIN, WITHIN):
        return BandTest(b_lo, b_hi, st, False, "the band meets the thesis range")
    side = " and ".join(w for w, s in (("below the slowest", st[0]), ("above the fastest", st[1])) if s != WITHIN)
    return BandTest(b_lo, b_hi, st, None, f"the band reaches {side} tested speed: meeting the thesis range "
                                          "there tests nothing")
