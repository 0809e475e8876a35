"""Running a campaign on Dask: skip what is done, fly the rest, append each row as it finishes.

The runs are CPU-bound Python, so the default cluster is a `distributed.LocalCluster` of worker
processes (one per core, one thread each, loopback only, no dashboard); `scheduler=ADDRESS`
uses an existing cluster instead (`dask scheduler` / `dask worker`, docs/campaign.md). Each run
is one task (`thesis.campaign.runner.execute_run`, keyed by its run id) that returns its row;
the client appends every row to the store the moment its task completes, so a stopped campaign
keeps everything that finished, and a restarted one submits only the runs without a row
(`retry_failed`: also those whose row is a failure). A task that raises on the worker (a lost
worker, a cancelled task) still becomes a row, with status "error": a campaign never crashes on
one run. The campaign as a whole is bounded too, by n x (run budget + 60 s) for n runs (their
sequential worst case): past that, the unfinished runs are cancelled and become "timeout" rows.
An existing cluster must offer a worker within 60 s. At the end the campaign's rows (in run order) are written as Parquet and CSV, with the
summary figures and `summary.json`.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from thesis.campaign.runner import RunOptions, execute_run
from thesis.campaign.spec import Backend, RunSpec
from thesis.campaign.table import ResultStore, Status, make_row, write_tables

TABLE_STEM = "runs"
WORKERS_TIMEOUT_S = 60.0  # for a cluster's first worker
TASK_OVERHEAD_S = 60.0  # per run, beyond its budget: scheduling, the design load
SUMMARY_FILE = "summary.json"


def default_workers(specs: list[RunSpec]) -> int:
    """One worker per core; half as many for SITL runs (a stack is three busy processes)."""
    cores = os.cpu_count() or 1
    sitl = any(s.backend is Backend.SITL for s in specs)
    return max(1, cores // 2) if sitl else cores


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator:
    """A `distributed.Client` on `scheduler`, or on a new LocalCluster of `workers` processes."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


def _worst(rows: list[dict], column: str) -> tuple[float | None, dict | None]:
    """(largest value of `column`, its run) among `rows`; the value is None when it is not finite."""
    if not rows:
        return None, None
    r = max(rows, key=lambda row: row[column] if not math.isnan(row[column]) else -math.inf)
    v = r[column]
    return (v if math.isfinite(v) else None), {"run_id": r["run_id"], "label": r["label"]}


def summarize(rows: list[dict], *, new: int, skipped: int, wall_time_s: float, workers: int | None) -> dict:
    """The campaign's summary (JSON-ready): counts, failures by status, the worst settling and RMS.

    worst_settling_s is None when some run never settled (`unsettled` counts them; the worst run
    is then one of those); the worst values are over the runs that did not fail.
    """
    ok = [r for r in rows if not r["failed"]]
    settle, settle_run = _worst(ok, "settling_worst_s")
    rms, rms_run = _worst(ok, "rms_err_worst_deg")
    rms_z, rms_z_run = _worst(ok, "rms_err_z_m")
    walls = [r["wall_time_s"] for r in rows if math.isfinite(r["wall_time_s"])]
    return {
        "runs": len(rows), "new": new, "skipped": skipped, "ok": len(ok), "failed": len(rows) - len(ok),
        "by_status": dict(Counter(r["status"] for r in rows)),
        "failures": [{"run_id": r["run_id"], "label": r["label"], "status": r["status"], "reason": r["reason"]}
                     for r in rows if r["failed"]][:20],
        "unsettled": sum(1 for r in ok if not math.isfinite(r["settling_worst_s"])),
        "worst_settling_s": settle, "worst_settling_run": settle_run,
        "worst_rms_deg": rms, "worst_rms_run": rms_run,
        "worst_rms_z_m": rms_z, "worst_rms_z_run": rms_z_run,
        "wall_time_s": wall_time_s, "run_time_s_total": sum(walls), "workers": workers,
    }


@dataclass(frozen=True)
class CampaignOutcome:
    rows: list[dict]
    summary: dict
    table_paths: tuple[Path, Path]
    figures: list[Path]


def pending(specs: list[RunSpec], store: ResultStore, retry_failed: bool = False) -> list[RunSpec]:
    """The runs of `specs` without a row in `store` (or with a failed one, with `retry_failed`)."""
    done = store.load()
    return [s for s in specs if s.run_id not in done or (retry_failed and done[s.run_id]["failed"])]


def run_campaign(specs: list[RunSpec], out_dir: Path, *, options: RunOptions = RunOptions(),
                 scheduler: str | None = None, workers: int | None = None, retry_failed: bool = False,
                 progress: bool = True, figures: bool = True) -> CampaignOutcome:
    """Run every spec not yet in `out_dir`'s store on Dask, then write the table, figures and summary."""
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    by_id = {s.run_id: s for s in specs}
    specs = list(by_id.values())
    store = ResultStore(out_dir)
    todo = pending(specs, store, retry_failed)
    n_workers = None
    if todo:
        n_workers = _run_on_dask(todo, store, options, scheduler, workers or default_workers(todo), progress)
    stored = store.load()
    rows = [stored[s.run_id] for s in specs if s.run_id in stored]
    table_paths = write_tables(rows, out_dir, TABLE_STEM)
    figs = []
    if figures:
        from thesis.campaign.figures import summary_figures

        figs = summary_figures(rows, out_dir)
    summary = summarize(rows, new=len(todo), skipped=len(specs) - len(todo), wall_time_s=time.perf_counter() - t0,
                        workers=n_workers)
    summary.update(out=str(out_dir), table=str(table_paths[0]), csv=str(table_paths[1]), figures=[str(p) for p in figs])
    (out_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return CampaignOutcome(rows, summary, table_paths, figs)


def _run_on_dask(todo: list[RunSpec], store: ResultStore, options: RunOptions, scheduler: str | None,
                 workers: int, progress: bool) -> int:
    """Submit `todo`, append each row as its task completes; returns the number of workers."""
    from distributed import as_completed
    from tqdm import tqdm

    with dask_client(scheduler, workers) as client:
        client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)  # an existing cluster may have none yet
        n_workers = len(client.scheduler_info().get("workers", {}))
        keys = [f"lpv-campaign-run-{s.run_id}" for s in todo]
        futures = client.map(execute_run, todo, options=options, key=keys, retries=0)
        spec_of = dict(zip(keys, todo))
        left = dict(zip(keys, futures))
        # every run is bounded by its own budget; this bounds the campaign even if a worker hangs
        deadline_s = len(todo) * (options.timeout_s + TASK_OVERHEAD_S)
        failed = 0
        with tqdm(total=len(todo), unit="run", file=sys.stderr, disable=not progress, desc="lpv-campaign",
                  dynamic_ncols=True) as bar:

            def record(row: dict) -> None:
                nonlocal failed
                store.append(row)
                failed += bool(row["failed"])
                bar.set_postfix(failed=failed, refresh=False)
                bar.update(1)

            try:
                for fut in as_completed(futures, timeout=deadline_s):
                    spec = spec_of[fut.key]
                    try:
                        row = fut.result()
                    except Exception as exc:  # noqa: BLE001 - lost worker, cancelled task: a row, not a crash
                        row = make_row(spec, Status.ERROR, reason=f"task failed on the cluster: "
                                                                  f"{type(exc).__name__}: {exc}"[:500])
                    record(row)
                    left.pop(fut.key, None)
                    fut.release()
            except TimeoutError:
                client.cancel(list(left.values()))
                for key in left:
                    record(make_row(spec_of[key], Status.TIMEOUT,
                                    reason=f"not finished within the campaign's bound of {deadline_s:g} s"))
            except BaseException:
                client.cancel(futures)
                raise
    return n_workers
