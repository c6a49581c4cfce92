"""Reports: the Table 4 table and the paper's figures, as Markdown, CSV and PNG (matplotlib).

``table4_report`` rebuilds everything from the Monte-Carlo results on disk (the batch
files under ``results/table4/row<r>_<set>/``) and the covariance analysis (recomputed:
it is deterministic), so ``insbench report`` and ``insbench table4`` give the same numbers.

Figures (``reports/``):

* ``fig2_eq51.png``, ``fig3_eq48.png``, ``fig4_eq58.png``: TRMS against T from the covariance
  and from the closed-form index (corrected, and as printed where it differs), with the
  paper's Figs 2-4 spec (0.001 deg/h, 0.001 deg/sqrt(h), 50 ug), stationary at 36 deg N;
* ``fig5_spec_24h.png``: position error (1 sigma north, east, radial) and TRMS over 24 h
  with the section-4 spec, after the 1 h alignment;
* ``table4_row<r>.png``: per row (section-4 errors) the radial error: covariance bound,
  Monte-Carlo envelope and a few runs.
"""

from pathlib import Path

import numpy as np

from . import covariance as cov, errormodel as em, index as ix, metrics, montecarlo, units as u
from .imu_model import ImuSpec
from .motions import table4_motions
from .trajectory import Trajectory

FIG_SPEC = dict(gyro_bias_dph=0.001, arw_dpsh=0.001, accel_bias_ug=50.0)  # the paper's Figs 2-4


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=90)
    _plt().close(fig)
    tmp.replace(path)


def index_figures(reports, lat_deg=36.0, hours=24.0, step=60.0):
    """Figs 2-4: covariance TRMS against T and the closed-form indices. Returns the 24 h values."""
    plt = _plt()
    lat, T = lat_deg * u.DEG, hours * u.HOUR
    traj = Trajectory(table4_motions(lat)["stationary"])
    dw, q, df = FIG_SPEC["gyro_bias_dph"] * u.DPH, FIG_SPEC["arw_dpsh"] * u.DPSH, FIG_SPEC["accel_bias_ug"] * u.UG
    bias = ImuSpec.from_field_units(gyro_bias_dph=FIG_SPEC["gyro_bias_dph"],
                                    accel_bias_ug=FIG_SPEC["accel_bias_ug"])
    walk = ImuSpec.from_field_units(arw_dpsh=FIG_SPEC["arw_dpsh"])
    layout = em.StateLayout.from_spec(bias)
    aligned = cov.initial_covariance(layout, bias, cov.independent_alignment_sigma(bias, lat))
    cases = [
        ("fig2_eq51.png", "Fig 2: sensor biases only", bias, None,
         lambda t: ix.eq51(dw, df, lat, t), lambda t: ix.eq51(dw, df, lat, t, printed=True)),
        ("fig3_eq48.png", "Fig 3: biases and (independent) alignment errors", bias, aligned,
         lambda t: ix.eq48(dw, df, lat, t), None),
        ("fig4_eq58.png", "Fig 4: gyro random walk only", walk, None,
         lambda t: ix.eq58(q, lat, t), None),
    ]
    values = {}
    for name, title, spec, P0, corrected, printed in cases:
        res = cov.analyse(traj, spec, T, step, P0=P0)
        curve = metrics.covariance_trms_curve(res.P_ne[:, 0, 0], res.P_ne[:, 1, 1])
        th = res.t / 3600.0
        tt = np.maximum(res.t, step)
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(th, curve / u.NMI, label="covariance analysis")
        ax.plot(th, corrected(tt) / u.NMI, "--", label="performance index (corrected)")
        if printed is not None:
            ax.plot(th, printed(tt) / u.NMI, ":", label="performance index as printed")
        ax.set(xlabel="T [h]", ylabel="TRMS [nmi]", title=f"{title} (0.001 deg/h, 0.001 deg/sqrt(h), 50 ug)")
        ax.grid(alpha=0.3)
        ax.legend()
        _save(fig, Path(reports) / name)
        values[name] = dict(covariance=curve[-1] / u.NMI, index=float(corrected(T)) / u.NMI,
                            printed=None if printed is None else float(printed(T)) / u.NMI)
    return values


def fig5(reports, sc, cres):
    plt = _plt()
    th = (cres.t - cres.t[0]) / 3600.0
    s = cres.sigma
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(th, s["north"] / u.NMI, label="1 sigma north")
    ax.plot(th, s["east"] / u.NMI, label="1 sigma east")
    ax.plot(th, np.sqrt(cres.horizontal_ms) / u.NMI, label="RMS radial")
    ax.plot(th, metrics.covariance_trms_curve(cres.P_ne[:, 0, 0], cres.P_ne[:, 1, 1]) / u.NMI, "k",
            lw=2, label="TRMS")
    ax.axhline(1.0, color="r", ls=":", label="1 nmi")
    ax.set(xlabel="time after alignment [h]", ylabel="[nmi]",
           title="Fig 5: section-4 spec (30 ug, 0.0011 deg/h, 0.0011 deg/sqrt(h)), 36 deg N")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, Path(reports) / "fig5_spec_24h.png")


def row_figure(reports, row, sc, cres, mc, shown=5):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    th = (cres.t - cres.t[0]) / 3600.0
    sig = np.sqrt(cres.horizontal_ms)
    ax.fill_between(th, 0, 3 * sig / u.NMI, color="C0", alpha=0.15, label="covariance: 3 x RMS radial")
    ax.plot(th, sig / u.NMI, "C0", label="covariance: RMS radial")
    if mc is not None:
        t = mc.t / 3600.0
        ax.plot(t, mc.envelope("radial", "rms") / u.NMI, "C1--", label=f"Monte-Carlo RMS ({mc.n} runs)")
        if 95.0 in sc.analysis.percentiles:
            ax.plot(t, mc.envelope("radial", "p95") / u.NMI, "C1:", label="Monte-Carlo 95th percentile")
        r = mc.shown["radial"]
        for k in range(min(shown, len(r))):
            ax.plot(t, r[k] / u.NMI, color="grey", lw=0.6, alpha=0.7, label="runs" if k == 0 else None)
    ax.set(xlabel="time after alignment [h]", ylabel="radial error [nmi]",
           title=f"Table 4 row {row}: {sc.name.replace('table4_', '')}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, Path(reports) / f"table4_row{row}.png")


def table4_report(results="results/table4", reports="reports", figures=True):
    """Rows of Table 4 from the results on disk plus the covariance; writes md, csv, PNGs.

    ``results=None``: covariance only."""
    from . import study
    rep = Path(reports)
    rep.mkdir(parents=True, exist_ok=True)
    rows = []
    for row, base in study.table4_scenarios():
        for which in ("section4", "all"):
            sc, mc = base.with_errors_set(which), None
            out = None if results is None else Path(results) / f"row{row}_{which}"
            if out is not None and (out / "scenario.yaml").exists():
                # each run id counted once, whatever the splits on disk; runs = those found
                sc, mc = montecarlo.load_result(out, complete=False)
            cov_m, cres, _ = study.covariance_trms(sc)
            paper = study.PAPER_TABLE4[row][which == "all"]
            rows.append({"row": row, "errors": which, "paper_nmi": paper,
                         "covariance_nmi": cov_m / u.NMI,
                         "monte_carlo_nmi": None if mc is None else mc.trms_m / u.NMI,
                         "monte_carlo_stderr_nmi": None if mc is None else mc.trms_stderr_m / u.NMI,
                         "runs": 0 if mc is None else mc.n,
                         "covariance_vs_paper": cov_m / u.NMI / paper - 1.0, "scenario": sc.name})
            if figures and which == "section4":
                row_figure(rep, row, sc, cres, mc)
                if row == 1:
                    fig5(rep, sc, cres)
    idx = index_figures(rep) if figures else None
    study.write_table4(rows, rep, idx)
    return rows
