"""CI smoke test: train -> sweep -> plot -> report end to end through the real command line, tiny budgets."""

from __future__ import annotations

import subprocess
import sys

from acvsdps.logs import read_runs


def acv(*args, cwd):
    proc = subprocess.run([sys.executable, "-m", "acvsdps", *args], cwd=cwd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_train_sweep_plot_report(tmp_path):
    acv("train", "--algo", "ddpg", "--minibatches", "4", "--seeds", "0-1", "--budget", "600", "--out", "runs", "--quiet", cwd=tmp_path)
    # the sweep finds the DDPG x4 runs already complete and adds the rest of its grid
    proc = acv("sweep", "--algos", "ddpg,cmaes", "--minibatches", "1,4", "--sizes", "5x5", "--seeds", "0-1",
               "--budget-ddpg", "600", "--generations", "2", "--out", "runs", "--workers", "2", cwd=tmp_path)  # fmt: skip
    assert "skipped" in proc.stderr and "done" in proc.stderr
    df = read_runs(tmp_path / "runs")
    assert df.groupby(["algo", "minibatches", "seed"]).ngroups == 6
    acv("plot", "runs", "--out", "figures", "--resamples", "20", cwd=tmp_path)
    pngs = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    assert {"fig1_policies.png", "fig2_ddpg_vs_cmaes.png", "fig3_minibatches.png", "fig4_sizes.png"} <= set(pngs)
    assert all((tmp_path / "figures" / p).stat().st_size > 10_000 for p in pngs)
    assert len(list((tmp_path / "figures").glob("*.pdf"))) == len(pngs)
    acv("report", "runs", "--out", "report", "--resamples", "20", cwd=tmp_path)
    md = (tmp_path / "report" / "report.md").read_text()
    html = (tmp_path / "report" / "report.html").read_text()
    assert "Claims of the paper" in md
    assert "DDPG x4 5x5: only 2 run(s) (fewer than 5)" in md  # the thin-data warning
    assert "CMA-ES 20x10: missing" in md
    assert html.count("data:image/png;base64,") >= 4 and 'src="figures/' not in html
