"""The campaign table: columns declared once, rows complete, the append-only store, Parquet/CSV, summary."""
import json
import math
import re
from pathlib import Path

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from thesis.campaign.engine import pending, summarize
from thesis.campaign.spec import RunSpec
from thesis.campaign.table import (
    COLUMN_NAMES,
    COLUMNS,
    METRIC_NAMES,
    ResultStore,
    Status,
    make_row,
    metric_values,
    write_tables,
)
from thesis.metrics import run_metrics
from thesis.scenario import thesis_scenario

ROOT = Path(__file__).resolve().parents[2]


def synthetic_report(never_settles_z=False):
    t = np.arange(0.0, 10.0, 0.004)
    ref = np.column_stack([np.radians(45) * np.sin(0.6 * t)] * 3 + [2.0 * np.sin(0.6 * t)])
    resp = ref + np.column_stack([np.radians(3.0) * np.exp(-t)] * 3 + [0.3 * np.exp(-t)])
    if never_settles_z:
        resp[-1, 3] += 1.0
    cmd = np.full((t.size, 4), 230.0)
    return run_metrics(t, ref, resp, cmd, 500.0, 213.0).as_report(), run_metrics(t, ref, resp, cmd, 500.0, 213.0)


def test_metric_columns_are_the_report_in_display_units():
    report, metrics = synthetic_report(never_settles_z=True)
    v = metric_values(report)
    assert set(v) == set(METRIC_NAMES)
    assert v["rms_err_phi_deg"] == pytest.approx(math.degrees(metrics.channels["phi"].rms_err))
    assert v["max_abs_err_z_m"] == pytest.approx(metrics.channels["z"].max_abs_err)
    assert v["settling_theta_s"] == pytest.approx(metrics.channels["theta"].settling_s)
    assert v["settling_z_s"] == math.inf and v["settling_worst_s"] == math.inf  # never settled
    assert v["rms_err_worst_deg"] == max(v[f"rms_err_{c}_deg"] for c in ("phi", "theta", "psi"))
    assert v["control_effort_rad_s"] == pytest.approx(17.0)


def test_a_row_has_every_column_and_a_failed_row_no_metrics():
    report, _ = synthetic_report()
    spec = RunSpec(3, 2, mass_scale=1.3, wind_ned_m_s=(2.0, 1.0, 0.0))
    ok = make_row(spec, Status.OK, report=report, wall_time_s=1.5)
    bad = make_row(spec, Status.DIVERGED, reason="hit the ground at t = 3.000 s")
    for row in (ok, bad):
        assert list(row) == list(COLUMN_NAMES)
    assert ok["failed"] is False and ok["status"] == "ok" and ok["reason"] == ""
    assert math.isfinite(ok["settling_worst_s"])
    assert ok["plant_mass_kg"] == pytest.approx(1.3) and ok["wind_e_m_s"] == 1.0
    assert ok["duration_s"] == thesis_scenario(3).duration_s
    assert bad["failed"] is True and bad["status"] == "diverged" and "ground" in bad["reason"]
    assert all(math.isnan(bad[m]) for m in METRIC_NAMES)


def test_the_store_appends_rows_and_survives_a_torn_last_line(tmp_path):
    store = ResultStore(tmp_path / "camp")
    a, b = RunSpec(1, 1), RunSpec(1, 2)
    store.append(make_row(a, Status.TIMEOUT, reason="budget"))
    store.append(make_row(b, Status.OK, report=synthetic_report()[0]))
    store.append(make_row(a, Status.OK, report=synthetic_report()[0]))  # a retried run: the last row wins
    with store.path.open("a") as f:
        f.write('{"run_id": "abc", "status": "o')  # a crash in the middle of a write
    rows = store.load()
    assert set(rows) == {a.run_id, b.run_id} and rows[a.run_id]["status"] == "ok"
    assert store.skipped_lines == 1
    assert rows[b.run_id]["settling_worst_s"] == synthetic_report()[0]["settling_s"]["worst"]


def test_pending_skips_done_runs_and_retries_failures_only_when_asked(tmp_path):
    store = ResultStore(tmp_path)
    done, failed, new = RunSpec(1, 1), RunSpec(1, 2), RunSpec(1, 3)
    store.append(make_row(done, Status.OK, report=synthetic_report()[0]))
    store.append(make_row(failed, Status.ERROR, reason="boom"))
    assert pending([done, failed, new], store) == [new]
    assert pending([done, failed, new], store, retry_failed=True) == [failed, new]


def test_parquet_and_csv_hold_the_rows_with_the_declared_types(tmp_path):
    report, _ = synthetic_report(never_settles_z=True)
    rows = [make_row(RunSpec(1, k, alpha=2.0 if k == 2 else None), Status.OK, report=report, wall_time_s=0.5)
            for k in (1, 2)] + [make_row(RunSpec(1, 3), Status.ERROR, reason="ValueError: x")]
    parquet, csv = write_tables(rows, tmp_path)
    table = pq.read_table(parquet)
    assert table.column_names == list(COLUMN_NAMES) and table.num_rows == 3
    back = table.to_pylist()
    assert back[0]["settling_z_s"] == math.inf and back[0]["alpha"] is None and back[1]["alpha"] == 2.0
    assert back[2]["failed"] is True and math.isnan(back[2]["rms_err_worst_deg"])
    types = {c.name: c.kind for c in COLUMNS}
    assert str(table.schema.field("scheme").type) == "int64" and types["scheme"] == "int"
    from_csv = pacsv.read_csv(csv)
    assert from_csv.column_names == list(COLUMN_NAMES)
    assert from_csv.column("rms_err_phi_deg").to_pylist()[0] == pytest.approx(back[0]["rms_err_phi_deg"])


def test_the_summary_names_the_worst_runs_and_counts_failures():
    settled, _ = synthetic_report()
    unsettled, _ = synthetic_report(never_settles_z=True)
    rows = [make_row(RunSpec(1, 1), Status.OK, report=settled, wall_time_s=1.0),
            make_row(RunSpec(1, 2), Status.OK, report=unsettled, wall_time_s=2.0),
            make_row(RunSpec(1, 3), Status.DIVERGED, reason="upside down")]
    s = summarize(rows, new=2, skipped=1, wall_time_s=9.0, workers=2)
    assert (s["runs"], s["ok"], s["failed"], s["unsettled"]) == (3, 2, 1, 1)
    assert s["by_status"] == {"ok": 2, "diverged": 1} and s["failures"][0]["reason"] == "upside down"
    assert s["worst_settling_s"] is None and s["worst_settling_run"]["run_id"] == RunSpec(1, 2).run_id
    assert s["worst_rms_deg"] == max(r["rms_err_worst_deg"] for r in rows[:2])
    assert s["run_time_s_total"] == 3.0
    json.dumps(s, allow_nan=False)  # --json prints it as strict JSON
    only_settled = summarize(rows[:1], new=1, skipped=0, wall_time_s=1.0, workers=1)
    assert only_settled["worst_settling_s"] == rows[0]["settling_worst_s"]


def test_docs_describe_every_column():
    text = (ROOT / "docs" / "campaign.md").read_text(encoding="utf-8")
    text = text.split("\n### Columns\n", 1)[1].split("\n#", 1)[0]  # the column table, not the status table
    documented = set(re.findall(r"^\| `([a-z0-9_]+)`", text, flags=re.M))
    assert documented == set(COLUMN_NAMES)
