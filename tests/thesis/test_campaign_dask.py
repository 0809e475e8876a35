"""`lpv-campaign` end to end on a Dask LocalCluster of two worker processes: the table, a failed
run's row, figures, and a second invocation that runs nothing new."""
import dataclasses
import json
import math

import pyarrow.parquet as pq
import pytest

from quadrotor.airframe import BRESCIANI
from thesis.campaign.cli import main
from thesis.campaign.runner import load_design
from thesis.campaign.table import COLUMN_NAMES, METRIC_NAMES, metric_values
from thesis.run import run_scenario
from thesis.scenario import thesis_scenario

DURATION_S = 6.0
# mass 2.5 on half the thrust cannot fly scenario 1 (test_campaign_run): one failed run of four
ARGS = ["--scenarios", "1", "--schemes", "1", "--mass-scale", "1.0,2.5", "--b-scale", "1.0,0.5",
        "--duration", f"{DURATION_S:g}", "--workers", "2", "--no-progress", "--json"]




def run_cli(capsys, out, *extra):
    code = main(["--out", str(out), *ARGS, *extra])
    printed = capsys.readouterr().out.strip().splitlines()
    assert code == 0
    return json.loads(printed[-1])


@pytest.mark.process
def test_a_tiny_campaign_on_two_workers_then_resumed(tmp_path, capsys):
    first = run_cli(capsys, tmp_path)
    assert (first["runs"], first["new"], first["skipped"], first["workers"]) == (4, 4, 0, 2)
    assert (first["ok"], first["failed"], first["by_status"]) == (3, 1, {"ok": 3, "diverged": 1})

    table = pq.read_table(tmp_path / "runs.parquet")
    assert table.column_names == list(COLUMN_NAMES) and table.num_rows == 4
    rows = {(r["mass_scale"], r["b_scale"]): r for r in table.to_pylist()}
    assert set(rows) == {(1.0, 1.0), (1.0, 0.5), (2.5, 1.0), (2.5, 0.5)}

    # the campaign's numbers are those of the same case flown directly
    design = load_design()  # the default design: what the campaign flies
    scenario = dataclasses.replace(thesis_scenario(1), duration_s=DURATION_S)
    for (m, b), row in rows.items():
        if row["failed"]:
            continue
        direct = run_scenario(scenario, 1, design, plant_vehicle=BRESCIANI.replace(
            mass_kg=m * BRESCIANI.mass_kg, thrust_coeff_n_s2=b * BRESCIANI.thrust_coeff_n_s2))
        expected = metric_values(direct.metrics.as_report())
        for name in METRIC_NAMES:
            assert row[name] == pytest.approx(expected[name], rel=1e-12, abs=1e-12), (m, b, name)
        assert row["status"] == "ok" and row["reason"] == "" and row["duration_s"] == DURATION_S
        assert (row["design"], row["box"]) == ("default", "flight")

    bad = rows[(2.5, 0.5)]
    assert bad["failed"] and bad["status"] == "diverged" and bad["reason"]
    assert all(math.isnan(bad[n]) for n in METRIC_NAMES)
    assert first["failures"][0]["run_id"] == bad["run_id"]
    ok_rows = [r for r in rows.values() if not r["failed"]]
    assert first["worst_rms_deg"] == max(r["rms_err_worst_deg"] for r in ok_rows)

    assert sorted(p.split("/")[-1] for p in first["figures"]) == ["sweep_b_scale.png", "sweep_mass_scale.png"]
    assert all((tmp_path / f).stat().st_size > 10_000 for f in ("sweep_b_scale.png", "sweep_mass_scale.png"))
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 4
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 4

    # the same command again: nothing is flown (no cluster even starts), the table is the same
    again = run_cli(capsys, tmp_path)
    assert (again["runs"], again["new"], again["skipped"], again["workers"]) == (4, 0, 4, None)
    assert (tmp_path / "runs.jsonl").read_text().splitlines() == lines
    assert _same_with_nan(pq.read_table(tmp_path / "runs.parquet").to_pylist(), table.to_pylist())

    # a larger grid in the same directory flies only the new cases
    code = main(["--out", str(tmp_path), *ARGS, "--dry-run", "--mass-scale", "1.0,1.3,2.5"])
    assert code == 0 and json.loads(capsys.readouterr().out) == {"runs": 6, "done": 4, "to_run": 2}


def _same_with_nan(a, b):
    def norm(rows):
        return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]

    return norm(a) == norm(b)


def test_bad_campaigns_are_refused_with_exit_2(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--scenarios", "4"]) == 2
    assert "scenario must be one of" in capsys.readouterr().err
    assert main(["--out", str(tmp_path), "--mass-scale", "0"]) == 2
    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path), "--wind", "1,2"])
    assert not (tmp_path / "runs.jsonl").exists()
