"""Statistics over seeds for the studies' tables and verdicts, from ``scipy.stats``.

:func:`interval` gives a mean and its Student-t 95 % half-width (the benchmark's intervals),
:func:`welch` Welch's unequal-variance t test (the reports' comparisons), and :func:`stat` the
mean and spread of the runs that reached a level (censored runs counted apart).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

CONFIDENCE = 0.95
"""Coverage of :func:`interval`'s two-sided intervals."""


def interval(values: Sequence[float | int]) -> tuple[float, float]:
    """Mean and 95 % half-width ``t(0.975, n-1) s / sqrt(n)`` of ``values`` (0 for one value)."""
    from scipy import stats as scipy_stats  # lazily: ``uavsearch --help`` stays fast

    x = np.asarray(values, dtype=np.float64)
    if x.size < 2:
        return float(x.mean()), 0.0
    t = float(scipy_stats.t.ppf(0.5 + CONFIDENCE / 2, x.size - 1))
    return float(x.mean()), float(t * x.std(ddof=1) / math.sqrt(x.size))


@dataclass(frozen=True)
class Welch:
    """Welch's t statistic of mean(a) - mean(b) and its two-sided p-value (nan: not tested)."""

    t: float
    p: float


def welch(a: Sequence[float] | NDArray[np.float64],
          b: Sequence[float] | NDArray[np.float64]) -> Welch:
    """Welch's unequal-variance t test of ``a`` against ``b`` (``scipy.stats``, from the means).

    From the samples' means and spreads, so a side whose values are all equal is exact (scipy's
    test on the samples warns of precision loss there).

    Fewer than two values on a side: nan. Both sides without spread: t is +-inf when the means
    differ (p 0), else 0 (p 1), where scipy would divide by zero.
    """
    from scipy import stats as scipy_stats  # lazily: ``uavsearch --help`` stays fast

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size < 2 or y.size < 2:
        return Welch(math.nan, math.nan)
    if x.var(ddof=1) == 0 and y.var(ddof=1) == 0:
        diff = float(x.mean() - y.mean())
        return Welch(math.copysign(math.inf, diff), 0.0) if diff else Welch(0.0, 1.0)
    result = scipy_stats.ttest_ind_from_stats(
        x.mean(), x.std(ddof=1), x.size, y.mean(), y.std(ddof=1), y.size, equal_var=False)
    return Welch(float(result.statistic), float(result.pvalue))


def welch_t(a: Sequence[float] | NDArray[np.float64],
            b: Sequence[float] | NDArray[np.float64]) -> float:
    """Welch's t statistic of mean(a) - mean(b) (:func:`welch`), as the verdict rules use it."""
    return welch(a, b).t


@dataclass(frozen=True)
class Stat:
    """Mean, standard deviation and count of the runs that reached a level, and of all runs."""

    mean: float
    std: float
    reached: int
    total: int

    @property
    def censored(self) -> bool:
        """Whether some runs never reached the level."""
        return self.reached < self.total

    def text(self, digits: int = 1) -> str:
        """Render as ``mean ± std`` (``>`` and the count when censored)."""
        if self.reached == 0:
            return f"not reached (0/{self.total})"
        s = f"{self.mean:.{digits}f} ± {self.std:.{digits}f}"
        if self.censored:
            s = f"> {s} ({self.reached}/{self.total} reached)"
        return s


def stat(values: Iterable[float | int | None]) -> Stat:
    """Statistics over the values that are not None."""
    vals = list(values)
    got = np.array([v for v in vals if v is not None], dtype=np.float64)
    if got.size == 0:
        return Stat(math.nan, math.nan, 0, len(vals))
    std = float(got.std(ddof=1)) if got.size > 1 else 0.0
    return Stat(float(got.mean()), std, int(got.size), len(vals))
