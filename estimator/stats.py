"""The paper's hypothesis tests: Student's t-test (eq 17-18) and Box's M test (eq 26-34).

Both are written out from the paper's formulas; the tests check the t-test against
``scipy.stats.ttest_ind(equal_var=True)`` and Box's M against an independent textbook
computation. The p-values and thresholds come from scipy's t and chi-square distributions.

Student's t-test (eq 17-18): t0 = |mean_x - mean_y| / sqrt(U_e (1/m + 1/n)) with the pooled
unbiased variance U_e, m + n - 2 degrees of freedom. The paper reports "P(T <= t)" without
saying which tail; we give the two-sided p-value P(|T| >= t0), which is what
``scipy.stats.ttest_ind(equal_var=True)`` returns, and the signed mean difference.

Box's M, the paper's two-group form with q variables (q = 5 sensors)::

    V_xy = 1/n sum_k (s_xk - mean_x)(s_yk - mean_y)                    (eq 26-28)
    nu_1 = n_A - 1,  nu_2 = n_B - 1                                    (eq 30-31)
    V_AB = (nu_1 V_A + nu_2 V_B) / (nu_1 + nu_2)                       (eq 32)
    V'   = ln(|V_AB|^(nu_1+nu_2) / (|V_A|^nu_1 |V_B|^nu_2))            (eq 29)
    k    = 1 - (1/nu_1 + 1/nu_2 - 1/(nu_1+nu_2)) (2q^2 + 3q - 1)/(6(q+1))   (eq 33)
    chi0^2 = k V'                                                      (eq 34)

chi0^2 follows chi-square with q(q+1)/2 degrees of freedom (15 for q = 5); the paper's
threshold 37.70 at alpha = 0.001 is ``chi2.ppf(0.999, 15)``. Equality of the covariances is
accepted when chi0^2 < threshold.

Deviation: eq 27 divides by n (``ddof=0``, as printed); the textbook Box's M uses the unbiased
covariance (divide by n - 1). ``ddof`` selects; the default is the paper's. When a covariance
is singular (n <= q samples, or a sensor that never moves) the determinants vanish and the test
is undefined: the result says ``testable=False`` with NaN statistic and p-value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# The distributions are scipy.special's (the functions scipy.stats' t.sf, chi2.sf and
# chi2.ppf call), imported where used: scipy.stats costs every process that imports this
# module 1.1 s (every glovectl command did, through gloved.modelling.fitting), scipy.special
# 0.4 s, and only the tests themselves need either.


@dataclass(frozen=True)
class TTestResult:
    """Student's t-test (eq 17-18): t0 = |mean_x - mean_y| / sqrt(U_e (1/m + 1/n)), two-sided p."""

    t0: float
    df: int
    p_value: float
    mean_difference: float


def student_t_test(
    x: NDArray[np.float64] | list[float], y: NDArray[np.float64] | list[float]
) -> TTestResult:
    """Two-sample Student's t-test with pooled variance (eq 17-18).

    x (m,), y (n,) -> TTestResult; ``mean_difference`` is mean(x) - mean(y) (signed),
    ``p_value`` two-sided (P(|T| >= t0)), equal to scipy.stats.ttest_ind(equal_var=True).
    """
    xa = np.asarray(x, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    m, n = xa.size, ya.size
    if m < 2 or n < 2:
        raise ValueError(f"each group needs at least 2 values, got m={m}, n={n}")
    ux = float(np.var(xa, ddof=1))  # unbiased variances
    uy = float(np.var(ya, ddof=1))
    ue = ((m - 1) * ux + (n - 1) * uy) / (m + n - 2)  # eq 18
    diff = float(xa.mean() - ya.mean())
    denom = math.sqrt(ue * (1.0 / m + 1.0 / n))
    t0 = abs(diff) / denom if denom > 0 else (0.0 if diff == 0 else math.inf)  # eq 17
    df = m + n - 2
    import scipy.special

    p = float(2.0 * scipy.special.stdtr(df, -t0))  # 2 P(T >= t0)
    return TTestResult(t0=t0, df=df, p_value=min(1.0, p), mean_difference=diff)


@dataclass(frozen=True)
class BoxMResult:
    """Box's M test of two groups (eq 26-34).

    statistic = chi0^2 = k V'; df = q(q+1)/2; threshold = chi2.ppf(1 - alpha, df);
    equal = statistic < threshold (None when not testable).
    """

    statistic: float
    v_prime: float
    k: float
    df: int
    p_value: float
    threshold: float
    alpha: float
    testable: bool

    @property
    def equal(self) -> bool | None:
        return None if not self.testable else bool(self.statistic < self.threshold)


def box_m_threshold(q: int = 5, alpha: float = 0.001) -> float:
    """chi-square threshold for Box's M with q variables: chi2.ppf(1-alpha, q(q+1)/2)."""
    import scipy.special

    return float(scipy.special.chdtri(q * (q + 1) // 2, alpha))  # chi2.ppf(1 - alpha, df)


def covariance(samples: NDArray[np.float64], ddof: int = 0) -> NDArray[np.float64]:
    """Variance-covariance matrix V (eq 27-28) of samples (n, q); ddof=0 divides by n."""
    s = np.asarray(samples, dtype=np.float64)
    d = s - s.mean(axis=0)
    return np.asarray(d.T @ d / (s.shape[0] - ddof))


def box_m_from_cov(
    v_a: NDArray[np.float64], n_a: int, v_b: NDArray[np.float64], n_b: int, alpha: float = 0.001
) -> BoxMResult:
    """Box's M (eq 29-34) from two covariance matrices (q, q) and their sample counts."""
    v_a = np.asarray(v_a, dtype=np.float64)
    v_b = np.asarray(v_b, dtype=np.float64)
    q = v_a.shape[0]
    nu1, nu2 = n_a - 1, n_b - 1
    if nu1 < 1 or nu2 < 1:
        raise ValueError(f"Box's M needs at least 2 samples per group, got {n_a} and {n_b}")
    v_ab = (nu1 * v_a + nu2 * v_b) / (nu1 + nu2)  # eq 32
    df = q * (q + 1) // 2
    threshold = box_m_threshold(q, alpha)
    k = 1.0 - (1.0 / nu1 + 1.0 / nu2 - 1.0 / (nu1 + nu2)) * (2 * q * q + 3 * q - 1) / (
        6.0 * (q + 1)
    )  # eq 33
    signs, logdets = np.linalg.slogdet(np.stack([v_ab, v_a, v_b]))
    if np.any(signs <= 0) or not np.all(np.isfinite(logdets)):
        return BoxMResult(math.nan, math.nan, k, df, math.nan, threshold, alpha, False)
    ld_ab, ld_a, ld_b = (float(v) for v in logdets)
    v_prime = (nu1 + nu2) * ld_ab - nu1 * ld_a - nu2 * ld_b  # eq 29, as logs of determinants
    # a numerically singular group shows as a huge logdet gap; treat like singular
    cond = np.linalg.cond(np.stack([v_a, v_b]))
    if np.any(cond > 1e12):
        return BoxMResult(math.nan, math.nan, k, df, math.nan, threshold, alpha, False)
    stat = k * v_prime  # eq 34
    import scipy.special

    # chi2.sf(stat, df); chdtrc is NaN below 0, where sf is 1 (k < 0 for very small groups)
    p = float(scipy.special.chdtrc(df, stat)) if stat > 0 else 1.0
    return BoxMResult(stat, v_prime, k, df, p, threshold, alpha, True)


def box_m_test(
    samples_a: NDArray[np.float64],
    samples_b: NDArray[np.float64],
    alpha: float = 0.001,
    ddof: int = 0,
) -> BoxMResult:
    """Box's M test of equal covariance for samples_a (n_A, q) and samples_b (n_B, q).

    ``ddof=0`` follows eq 27 as printed (divide by n); ``ddof=1`` is the textbook form.
    """
    a = np.asarray(samples_a, dtype=np.float64)
    b = np.asarray(samples_b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"samples must be (n, q) arrays with the same q, got {a.shape}, {b.shape}")
    return box_m_from_cov(covariance(a, ddof), a.shape[0], covariance(b, ddof), b.shape[0], alpha)
