"""Loop timing statistics from inside: period, jitter, lateness, compute time, overruns.

`record` is on the hot path: integer arithmetic and stores into preallocated `array('q')`
buffers, no allocation that outlives the call and no I/O. Percentiles are computed off the hot
path (`summary`), over the last `window` steps (ring buffer) and over the whole run
(1 µs-bin histograms up to `HIST_MAX_US`; larger values fall in the last bin, the exact
maximum is kept separately).

Definitions, per step k served at `start_k` (after the spin) and finished at `end_k`:
period_k = start_k - start_{k-1}; jitter_k = period_k - nominal; lateness_k = start_k -
deadline_k; compute_k = end_k - start_k. Reported jitter percentiles are of |jitter|.
"""
from __future__ import annotations

import math
from array import array
from dataclasses import asdict, dataclass

import numpy as np

HIST_MAX_US = 20_000


@dataclass(frozen=True)
class TimingSummary:
    """Percentiles in µs. `window_steps` is how many steps the window percentiles cover."""

    rate_hz: float
    nominal_period_us: float
    steps: int
    overruns: int
    missed_slots: int
    window_steps: int
    period_p50_us: float
    period_mean_us: float
    jitter_p50_us: float
    jitter_p99_us: float
    jitter_max_us: float
    lateness_p99_us: float
    lateness_max_us: float
    compute_p50_us: float
    compute_p99_us: float
    compute_max_us: float
    # whole run (histograms, 1 µs resolution)
    run_jitter_p99_us: float
    run_jitter_max_us: float
    run_compute_p99_us: float
    run_compute_max_us: float

    def as_dict(self) -> dict:
        return asdict(self)


def _hist_percentile(hist: np.ndarray, q: float) -> float:
    total = int(hist.sum())
    if total == 0:
        return 0.0
    idx = int(np.searchsorted(np.cumsum(hist), math.ceil(q / 100.0 * total)))
    return float(min(idx, len(hist) - 1))


class TimingWindow:
    def __init__(self, nominal_period_ns: int, window: int = 8192) -> None:
        if window < 2:
            raise ValueError("window must be >= 2")
        self.nominal_ns = int(nominal_period_ns)
        self.window = int(window)
        self._period = array("q", bytes(8 * window))
        self._lateness = array("q", bytes(8 * window))
        self._compute = array("q", bytes(8 * window))
        self._hist_jitter = array("q", bytes(8 * (HIST_MAX_US + 1)))
        self._hist_compute = array("q", bytes(8 * (HIST_MAX_US + 1)))
        self._i = 0  # next ring index
        self._n_period = 0  # periods recorded (steps - 1)
        self.steps = 0
        self.overruns = 0
        self.missed_slots = 0
        self._last_start: int | None = None
        self._max_jitter_ns = 0
        self._max_compute_ns = 0
        self._period_sum_ns = 0

    def set_nominal(self, nominal_period_ns: int) -> None:
        """A rate change: keep counters, restart the period chain."""
        self.nominal_ns = int(nominal_period_ns)
        self._last_start = None

    def record(self, deadline_ns: int, start_ns: int, end_ns: int, overrun: bool, skipped: int = 0) -> None:
        """Hot path: one served step."""
        compute = end_ns - start_ns
        self.steps += 1
        if overrun:
            self.overruns += 1
            self.missed_slots += skipped
        c_us = compute // 1000
        self._hist_compute[c_us if c_us < HIST_MAX_US else HIST_MAX_US] += 1
        if compute > self._max_compute_ns:
            self._max_compute_ns = compute
        if self._last_start is not None:
            i = self._i
            period = start_ns - self._last_start
            self._period[i] = period
            self._lateness[i] = start_ns - deadline_ns
            self._compute[i] = compute
            self._i = i + 1 if i + 1 < self.window else 0
            self._n_period += 1
            self._period_sum_ns += period
            j = period - self.nominal_ns
            if j < 0:
                j = -j
            if j > self._max_jitter_ns:
                self._max_jitter_ns = j
            j_us = j // 1000
            self._hist_jitter[j_us if j_us < HIST_MAX_US else HIST_MAX_US] += 1
        self._last_start = start_ns

    def record_served(self, start_ns: int, compute_ns: int) -> None:
        """Hot path of a lockstep step, served at its own deadline: exactly
        `record(start_ns, start_ns, start_ns + compute_ns, False)` (lateness 0, no overrun), with
        fewer operations (tests/timing compares the two)."""
        self.steps += 1
        c_us = compute_ns // 1000
        self._hist_compute[c_us if c_us < HIST_MAX_US else HIST_MAX_US] += 1
        if compute_ns > self._max_compute_ns:
            self._max_compute_ns = compute_ns
        last = self._last_start
        self._last_start = start_ns
        if last is not None:
            i = self._i
            period = start_ns - last
            self._period[i] = period
            self._lateness[i] = 0
            self._compute[i] = compute_ns
            self._i = i + 1 if i + 1 < self.window else 0
            self._n_period += 1
            self._period_sum_ns += period
            j = period - self.nominal_ns
            if j < 0:
                j = -j
            if j > self._max_jitter_ns:
                self._max_jitter_ns = j
            j_us = j // 1000
            self._hist_jitter[j_us if j_us < HIST_MAX_US else HIST_MAX_US] += 1

    def summary(self) -> TimingSummary:
        """Off the hot path: percentiles over the window and the whole run."""
        n = min(self._n_period, self.window)
        period = np.frombuffer(self._period, dtype=np.int64)[:n] / 1000.0
        late = np.frombuffer(self._lateness, dtype=np.int64)[:n] / 1000.0
        comp = np.frombuffer(self._compute, dtype=np.int64)[:n] / 1000.0
        nominal_us = self.nominal_ns / 1000.0

        def pct(a, q):
            return float(np.percentile(a, q)) if len(a) else 0.0

        jit = np.abs(period - nominal_us)
        hj = np.frombuffer(self._hist_jitter, dtype=np.int64)
        hc = np.frombuffer(self._hist_compute, dtype=np.int64)
        mean_period = self._period_sum_ns / self._n_period / 1000.0 if self._n_period else 0.0
        return TimingSummary(
            rate_hz=1e6 / mean_period if mean_period > 0 else 0.0,
            nominal_period_us=nominal_us, steps=self.steps, overruns=self.overruns,
            missed_slots=self.missed_slots, window_steps=n,
            period_p50_us=pct(period, 50), period_mean_us=mean_period,
            jitter_p50_us=pct(jit, 50), jitter_p99_us=pct(jit, 99), jitter_max_us=float(jit.max()) if n else 0.0,
            lateness_p99_us=pct(late, 99), lateness_max_us=float(late.max()) if n else 0.0,
            compute_p50_us=pct(comp, 50), compute_p99_us=pct(comp, 99),
            compute_max_us=float(comp.max()) if n else 0.0,
            run_jitter_p99_us=_hist_percentile(hj, 99), run_jitter_max_us=self._max_jitter_ns / 1000.0,
            run_compute_p99_us=_hist_percentile(hc, 99), run_compute_max_us=self._max_compute_ns / 1000.0,
        )
