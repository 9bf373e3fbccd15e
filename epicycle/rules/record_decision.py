"""The batch decision about a record: per-window limits that give the designed PFA per record.

A record of n judged windows raises a level when either test fires:

* the *max test*: its largest window exceeds the limit at the per-window PFA
  1 − (1 − α)^{1/n} (Šidák 1967). It catches a fault seen in part of the record — the fast end
  of a run-up, where a sun crack's lines rise 10 dB above those of the slow windows;
* the *count test* (n ≥ 3): at least r = min(k, n) windows (k of the rule's persistence)
  exceed the limit at the per-window PFA q with P(Binomial(n, q) ≥ r) = α. It catches a fault
  seen in every window of a long record, each window on its own weaker than the max test's
  limit (the persistence of the daemon, with its level set for the record).

With both tests each gets α/2 (Bonferroni), so the record's false-alarm probability is at most
α for independent healthy windows, and exactly α for a record of one or two windows (max test
only). The max test stays conservative when the windows of a record are correlated (Šidák's
inequality); the count test does not — windows of one run share its operating point, and on
the LPM bench a healthy 2-window run at 307 rpm had both windows 2.2 σ high on the ring,
above the 2-of-2 count limit (1.5 σ) — so it starts at three windows, where its limit is
1.7 σ or more.
k-of-n persistence on the per-window limits, the streaming rule, can never be met by a record
of fewer than k windows and gives a record PFA of about C(n, k)·α^k otherwise.
"""

from __future__ import annotations

import math

from scipy import optimize, stats


def max_test_pfa(pfa: float, windows: int, count_test: bool) -> float:
    """Per-window PFA of the max test (Šidák), its share α/2 when the count test also runs."""
    alpha = pfa / 2.0 if count_test else pfa
    return alpha if windows <= 1 else float(-math.expm1(math.log1p(-alpha) / windows))


def count_test_pfa(pfa: float, windows: int, r: int) -> float:
    """Per-window PFA q with P(Binomial(windows, q) ≥ r) = pfa/2."""
    if not 1 <= r <= windows:
        raise ValueError(f"count_test_pfa: need 1 ≤ r ≤ windows, got r={r}, windows={windows}")
    target = pfa / 2.0

    def excess(q: float) -> float:
        return float(stats.binom.sf(r - 1, windows, q)) - target

    return float(optimize.brentq(excess, 1e-300, 1.0 - 1e-12, xtol=1e-300, rtol=1e-12))


#: Fewest windows of a record with a count test (module docstring).
MIN_COUNT_WINDOWS = 3


def count_rank(k: int, windows: int) -> int:
    """R of the count test: the rule's persistence k, at most the record's windows; 0: none
    (records of fewer than :data:`MIN_COUNT_WINDOWS` windows, or k = 1: the max test only).
    """
    r = min(k, windows)
    return r if r >= 2 and windows >= MIN_COUNT_WINDOWS else 0
