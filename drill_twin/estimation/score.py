"""How good an estimate of the bit speed is, against the truth (the twin's own bit).

Per estimate (its values, the stamps it is published at and the times it describes):

* RMS error of the bit speed [% of Omega0] against the truth at the time described;
* stick detection precision and recall, sample by sample (stuck: |omega| <= omega_stick, the
  twin's `analysis.regimes` definition, for the estimate and the truth alike);
* stick-onset detection delay [s]: for each true onset (a stick lasting at least two samples),
  the first publication at or after it that flags stick about a time at or after the onset, less
  the onset time; onsets not detected before the next one count as missed;
* severity error: mean |SSI_estimate - SSI_truth| over the samples where both sliding windows
  are full [-] (`analysis.metrics.sliding_severity`, per clean stretch).

SI units; times [s].
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from drill_twin.analysis.regimes import regime_flags
from drill_twin.estimation.estimator import severity_of

__all__ = ['Score', 'score', 'stick_onsets']


@dataclass(frozen=True)
class Score:
    """The figures of one estimate (NaN where undefined)."""

    rms_pct: float          # bit-speed RMS error [% of Omega0]
    precision: float        # stick detection precision [-]
    recall: float           # stick detection recall [-]
    onset_median: float     # median stick-onset detection delay [s]
    onset_p95: float        # 95th percentile of it [s]
    onsets: int             # true stick onsets scored
    missed: int             # of which never detected
    severity_error: float   # mean |SSI estimate - SSI truth| [-]
    samples: int            # samples scored

    def as_dict(self) -> dict:
        """Plain values."""
        return asdict(self)


def stick_onsets(t: np.ndarray, stuck: np.ndarray, min_duration: float) -> np.ndarray:
    """Return the times [s] where a stick of at least `min_duration` [s] begins."""
    s = np.asarray(stuck, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([False], s, [False])).astype(np.int8)))
    starts, stops = edges[::2], edges[1::2]
    keep = [a for a, b in zip(starts, stops) if t[b - 1] - t[a] >= min_duration and a > 0]
    return t[np.asarray(keep, dtype=np.int64)]


def _clean(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the finite samples of (t, x) whose stamps increase (a truth from a rig log)."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    ok = np.isfinite(t) & np.isfinite(x)
    t, x = t[ok], x[ok]
    keep = np.concatenate(([True], t[1:] > np.maximum.accumulate(t)[:-1])) if t.size else ok[ok]
    return t[keep], x[keep]


def score(t_pub: np.ndarray, t_about: np.ndarray, omega: np.ndarray, truth_t: np.ndarray,
          truth_omega: np.ndarray, *, omega_nominal: float, omega_stick: float, settle: float,
          window: float) -> Score:
    """Score the estimate `omega` [rad/s], published at `t_pub`, about `t_about` (module doc)."""
    t_pub, t_about = np.asarray(t_pub, float), np.asarray(t_about, float)
    w = np.asarray(omega, float)
    truth_t, truth_omega = _clean(truth_t, truth_omega)
    ok = np.isfinite(w) & np.isfinite(t_about) & (t_pub > settle) & (t_about >= truth_t[0])
    true_w = np.interp(np.where(ok, t_about, truth_t[0]), truth_t, truth_omega)
    n = int(ok.sum())
    if n == 0:
        nan = math.nan
        return Score(nan, nan, nan, nan, nan, 0, 0, nan, 0)
    rms = 100.0 * math.sqrt(float(np.mean((w[ok] - true_w[ok]) ** 2))) / omega_nominal
    est_stick = regime_flags(np.where(ok, w, np.inf), 1.0, 0.0, omega_stick=omega_stick,
                             bounce_W=0.0)[0] & ok
    # the truth at its own resolution: stuck at the described time if stuck at the nearest
    # truth sample
    j = np.clip(np.searchsorted(truth_t, t_about[ok]), 0, truth_t.size - 1)
    true_stuck_all = np.abs(truth_omega) <= omega_stick
    true_stick = np.zeros(w.size, dtype=bool)
    true_stick[ok] = true_stuck_all[j]
    tp = int(np.sum(est_stick & true_stick))
    fp = int(np.sum(est_stick & ~true_stick))
    fn = int(np.sum(~est_stick & true_stick & ok))
    precision = tp / (tp + fp) if tp + fp else math.nan
    recall = tp / (tp + fn) if tp + fn else math.nan
    step = float(np.median(np.diff(t_pub))) if t_pub.size > 1 else 0.0
    onsets = stick_onsets(truth_t, true_stuck_all, 2.0 * step)
    onsets = onsets[(onsets > settle) & (onsets < t_pub[ok][-1] - 1.0)]
    delays, missed = [], 0
    flagged = np.flatnonzero(est_stick)
    for i, t_on in enumerate(onsets):
        t_next = onsets[i + 1] if i + 1 < onsets.size else np.inf
        cand = flagged[(t_about[flagged] >= t_on - step) & (t_pub[flagged] >= t_on)]
        cand = cand[t_about[cand] < t_next]
        if cand.size:
            delays.append(float(t_pub[cand[0]] - t_on))
        else:
            missed += 1
    d = np.asarray(delays)
    med = float(np.median(d)) if d.size else math.nan
    p95 = float(np.percentile(d, 95)) if d.size else math.nan
    sev_true = severity_of(truth_t, truth_omega, window)
    sev_true_at = np.interp(np.where(ok, t_about, truth_t[0]), truth_t, sev_true)
    sev_est = severity_of(t_pub, w, window)   # over each finite (hence clean) stretch
    both = ok & np.isfinite(sev_est) & np.isfinite(sev_true_at)
    sev_err = float(np.mean(np.abs(sev_est[both] - sev_true_at[both]))) if both.any() \
        else math.nan
    return Score(rms, precision, recall, med, p95, int(onsets.size), missed, sev_err, n)
