"""What the commands write and say beyond the numbers: progress lines, scenario files for
``covariance`` and ``drift``, the covariance table of ``run --no-mc``, the per-run series
export with its units, the sea-state recording's size."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from insbench import cli, scenario
from insbench.studies import study

from conftest import tiny_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_covariance_of_a_scenario_file(tmp_path, capsys):
    """``insbench covariance SCENARIO`` is the scenario's own covariance (the one ``run``
    reports), a line per step on stderr (off a terminal too) with its elapsed time, none with
    --quiet; covariance.parquet has a unit in every column and its 95 % radial bound lies
    between the circular (1.731) and the line (1.960) multiple of the RMS radial.  An option
    the scenario gives is refused in one line."""
    sc, path = tiny_scenario(tmp_path, nav_h=2.0, rate=10.0)
    assert cli.main(["covariance", str(path), "--json", "--out", str(tmp_path / "c")]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc["trms_m"] == pytest.approx(study.covariance_trms(sc)[0], rel=1e-12)
    assert doc["sha256"] == sc.sha256()
    err = cap.err.strip().splitlines()
    assert len(err) == 2 and err[0].endswith("...") and "done in" in err[1] and " s" in err[1], err
    table = pd.read_parquet(tmp_path / "c" / "covariance.parquet")
    assert all(c == "t_h" or c.rsplit("_", 1)[-1] in ("m", "mps", "rad") for c in table.columns)
    r = table["radial_95_m"][1:] / table["rms_radial_m"][1:]
    assert r.between(np.sqrt(-2 * np.log(0.05) / 2) - 1e-9, 1.959964 + 1e-9).all()
    assert table["t_h"].iloc[0] == 0.0 and table["t_h"].iloc[-1] == pytest.approx(2.0)
    assert cli.main(["covariance", str(path), "--quiet", "--json"]) == 0
    assert capsys.readouterr().err == ""
    assert cli.main(["covariance", str(path), "--motion", "stationary"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--motion" in err[0] and "gives it" in err[0], err


def test_drift_of_a_scenario_in_sea_state_is_conserved(capsys):
    """Perfect sensors on the sea-state example's own truth (10 kn, roll, pitch, heave),
    shortened to 1 h of alignment and 2 h of navigation: the integrator drifts by less than
    1 mm (the accuracy the truth is stated to; conservation)."""
    sc = scenario.load(ROOT / "scenarios/examples/sea_state_10kn.yaml")
    sc = sc.model_copy(update={"navigation": sc.navigation.model_copy(update={"duration_h": 2.0})})
    from insbench.studies.drift import scenario_drift
    res = scenario_drift(sc)
    assert res["hours"] == 3.0 and res["samples"] == 3 * 3600 * 100
    assert res["max_horizontal_error_m"] < 1e-3
    assert cli.main(["drift", str(ROOT / "scenarios/examples/sea_state_10kn.yaml"), "--hours", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--hours" in err[0], err


def test_no_mc_run_writes_the_covariance_and_export_writes_every_run(tmp_path, capsys):
    """``run --no-mc`` writes summary.json and covariance.parquet.  ``export`` writes
    series.parquet: a row per run and epoch, units in the column names and the metadata, and
    its RMS over runs at each epoch is envelopes.parquet's (two summaries of the batch files)."""
    sc, path = tiny_scenario(tmp_path, runs=3, nav_h=2.0, rate=10.0, batch=2)
    out = tmp_path / "o"
    assert cli.main(["run", str(path), "--no-mc", "--out", str(out), "--quiet", "--json"]) == 0
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (out / "summary.json").is_file() and (out / "covariance.parquet").is_file()
    assert set(s["outputs"]) == {"covariance", "scenario", "summary"}
    assert cli.main(["run", str(path), "--out", str(out), "--quiet", "--workers", "1",
                     "--no-recording"]) == 0
    capsys.readouterr()
    assert cli.main(["export", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    x = pd.read_parquet(doc["series"])
    env = pd.read_parquet(out / "envelopes.parquet")
    epochs = (env["series"] == "north").sum()
    assert (doc["runs"], doc["epochs"]) == (3, epochs) and len(x) == 3 * epochs
    assert {"run", "t_h", "north_m", "east_m", "radial_m", "v_N_mps", "phi_D_rad"} <= set(x.columns)
    import pyarrow.parquet as pq
    units = json.loads(pq.read_schema(doc["series"]).metadata[b"units"])
    assert units["v_E_mps"] == "mps" and units["phi_N_rad"] == "rad" and units["t_h"] == "h"
    for name, col in (("north", "north_m"), ("v_E", "v_E_mps"), ("phi_N", "phi_N_rad")):
        rms = np.sqrt(x.groupby("t_h")[col].apply(lambda v: np.mean(np.square(v))).to_numpy())
        np.testing.assert_allclose(rms, env.loc[env["series"] == name, "rms"].to_numpy(), rtol=1e-12)
    np.testing.assert_allclose(np.unique(x["t_h"]), env.loc[env["series"] == "north", "t_h"], rtol=1e-12)


def test_the_sea_state_recording_of_four_runs_is_small(tmp_path):
    """The sea-state example (24 h, covariance at a 1 s step) with 4 runs: its recording
    logs the covariance at the output decimation, and is under 10 MB."""
    sc = scenario.load(ROOT / "scenarios/examples/sea_state_10kn.yaml").with_analysis(runs=4)
    s = study.run_scenario(sc, tmp_path / "o", workers=1, progress=False)
    size = Path(s["outputs"]["recording"]).stat().st_size
    assert size <= 10 * 2**20, size


def test_table4_prints_the_table_it_wrote(tmp_path, capsys, monkeypatch):
    """``insbench table4 --runs 0`` (Table 4 cut to its row 1, both error sets: the real
    covariance analysis) prints the table of the table4.md it wrote, without its figures,
    and says where it wrote them."""
    from insbench.studies import table4
    row1 = table4.table4_scenarios()[:1]
    monkeypatch.setattr(table4, "table4_scenarios", lambda: row1)
    reports = tmp_path / "reports"
    code = cli.main(["table4", "--runs", "0", "--results", str(tmp_path / "t4"),
                     "--reports", str(reports), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    written = (reports / "table4.md").read_text()
    assert out.startswith(written.split("\n## Figures")[0].rstrip() + "\n"), out
    assert "| 1 | section4 |" in out and "## Figures" not in out
    assert out.rstrip().endswith(f"written {reports}/table4.md, table4.csv and the figures "
                                 f"(table4_row*.png, fig2-5)")  # no runs: no recordings said


def test_run_says_every_file_it_wrote(tmp_path, capsys):
    """``insbench run``'s last lines name what it wrote: the results folder and its tables,
    the recording with the command that opens it, and (an aided study) its figures; each
    named file exists."""
    for path, figures in ((tiny_scenario(tmp_path, runs=2, nav_h=1.0, rate=10.0, batch=2)[1], False),
                          (ROOT / "scenarios/aided/check_gnss_outage.yaml", True)):
        out = tmp_path / ("aided" if figures else "tiny")
        assert cli.main(["run", str(path), "--out", str(out), "--quiet", "--workers", "1",
                         "--runs", "2"]) == 0
        lines = capsys.readouterr().out.strip().splitlines()
        tables = next(line for line in lines if line.startswith(f"  results in {out}/: "))
        names = tables.split(": ", 1)[1].split(", ")
        assert {"runs.parquet", "envelopes.parquet", "summary.json"} <= set(names)
        assert all((out / n).is_file() for n in names)
        rrd = out / "recording.rrd"
        assert f"  recording {rrd} (insbench view {rrd})" in lines and rrd.is_file()
        shown = [line for line in lines if line.startswith("  figures ")]
        if figures:
            pngs = shown[0].split(" ", 3)[3].split(", ")
            assert {Path(p).name for p in pngs} == {"aided.png", "consistency.png"}
            assert all(Path(p).is_file() for p in pngs)
        else:
            assert not shown


def test_compare_says_where_it_wrote(tmp_path, capsys):
    """``insbench compare``'s last line names its table files and each filter's results
    folder, and they exist."""
    path = tiny_scenario(tmp_path, runs=2, nav_h=1.0, rate=10.0, batch=2)[1]
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(path), "--filters", "eskf", "--out", str(out), "--quiet",
                     "--workers", "1"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"written {out}/compare.md and compare.json; each filter's results in {out / 'eskf'}/"
    assert (out / "compare.md").is_file() and (out / "compare.json").is_file()
    assert (out / "eskf" / "summary.json").is_file()
