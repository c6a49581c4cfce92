"""Figures as PNG (matplotlib, Agg): they draw what they are handed and compute nothing.

* ``index_figure``: one of the paper's Figs 2-4, TRMS against T: the covariance and the
  closed-form indices, each marked where it holds exactly (``studies.table4.index_figure_cases``);
* ``fig5``: position error (1 sigma north, east, RMS radial) and TRMS over 24 h with the
  section-4 spec, after the 1 h alignment, from a covariance result;
* ``row_figure``: a Table 4 row's radial error (covariance RMS and 95 % radial bound,
  Monte-Carlo RMS and 95th percentile, a few runs) and its TRMS against the paper's value;
* ``aided_figure``: an aided study's north and east errors: Monte-Carlo RMS, the filter's own
  sigma and the closed-loop covariance's, the outages shaded;
* ``consistency_figure``: its ANEES and each aid's ANIS against their per-epoch bands.

Every file is written at ``DPI`` to a temporary name and renamed.
"""

from pathlib import Path

from insbench import units as u
from insbench.atomic import write_atomic

LINE_STYLES = ("-", "--", ":")
#: resolution of every PNG: fit for a design review
DPI = 150


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    path = Path(path)
    fig.tight_layout()
    try:
        write_atomic(path, lambda p: fig.savefig(p, dpi=DPI, format="png"))
    finally:
        _plt().close(fig)


def index_figure(path, case):
    """One of Figs 2-4 (``studies.table4.index_figure_cases``): ``title``, ``t_h`` (N,) [h],
    ``covariance`` (N,) the covariance TRMS [m]; ``indices``: dicts with ``label``, ``t_h``,
    ``trms`` [m] (drawn over the T where it is read) and ``at`` (T [h], TRMS [m]), the
    point where it holds exactly (marked)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.6))
    cov = case["covariance"] / u.NMI
    ax.plot(case["t_h"], cov, "C0", lw=1.6,
            label=f"covariance analysis: {cov[-1]:.3f} nmi at {case['t_h'][-1]:g} h")
    for k, ix in enumerate(case["indices"]):
        colour = f"C{k + 1}"
        T, v = ix["at"]
        ax.plot(ix["t_h"], ix["trms"] / u.NMI, color=colour, ls=LINE_STYLES[k + 1], lw=1.2,
                label=f"{ix['label']}: {v / u.NMI:.3f} nmi at {T:g} h")
        ax.plot([T], [v / u.NMI], "o", color=colour, ms=6)
    ax.set(xlabel="TRMS horizon T [h]", ylabel="TRMS over [0, T] [nmi]", ylim=(0, None))
    ax.set_title(case["title"], fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    _save(fig, path)


def fig5(path, title, cres):
    """cres: the covariance result of the navigation phase (``CovarianceResult``); title
    names the spec, the site and the alignment it starts from."""
    plt = _plt()
    th = (cres.t - cres.t[0]) / 3600.0
    s = cres.sigma
    fig, ax = plt.subplots(figsize=(8, 4.6))
    ax.plot(th, s["north"] / u.NMI, label="1 sigma north")
    ax.plot(th, s["east"] / u.NMI, label="1 sigma east")
    ax.plot(th, s["radial"] / u.NMI, label="RMS radial")
    ax.plot(th, cres.trms_curve / u.NMI, "k", lw=2, label="TRMS over [0, t]")
    ax.axhline(1.0, color="r", ls=":", label="1 nmi (the system spec, as TRMS at 24 h)")
    ax.set(xlabel="time after alignment [h]", ylabel="position error [nmi]", ylim=(0, None))
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    _save(fig, path)


def row_figure(path, case):
    """One study's radial error (top) and TRMS (bottom) against time after alignment.

    case (``studies.table4.row_figure_case``): ``title``; ``cov`` with ``t_h``, ``rms``,
    ``bound`` (the covariance's 95 % radial bound), ``trms`` [m]; ``mc`` (or None) with
    ``t_h``, ``n``, ``rms``, ``p95`` (or None), ``trms``, ``runs`` (a few runs' radial) [m];
    ``paper`` (the published TRMS at ``hours``) [m] or None."""
    plt = _plt()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True, height_ratios=(3, 2))
    c, mc = case["cov"], case["mc"]
    ax.fill_between(c["t_h"], 0, c["bound"] / u.NMI, color="C0", alpha=0.12,
                    label="covariance: 95 % radial bound (2-D)")
    ax.plot(c["t_h"], c["rms"] / u.NMI, "C0", lw=1.6, label="covariance: RMS radial")
    bx.plot(c["t_h"], c["trms"] / u.NMI, "C0", lw=1.6, label="covariance TRMS")
    if mc is not None:
        for k, r in enumerate(mc["runs"]):
            ax.plot(mc["t_h"], r / u.NMI, color="0.55", lw=0.6, alpha=0.6, label="runs" if k == 0 else None)
        ax.plot(mc["t_h"], mc["rms"] / u.NMI, "C1--", lw=1.4, label=f"Monte-Carlo RMS ({mc['n']} runs)")
        if mc["p95"] is not None:
            ax.plot(mc["t_h"], mc["p95"] / u.NMI, "C1:", lw=1.4, label="Monte-Carlo 95th percentile")
        bx.plot(mc["t_h"], mc["trms"] / u.NMI, "C1--", lw=1.4, label=f"Monte-Carlo TRMS ({mc['n']} runs)")
    if case["paper"] is not None:
        bx.plot([case["hours"]], [case["paper"] / u.NMI], "k*", ms=11,
                label=f"paper, Table 4: {case['paper'] / u.NMI:.2f} nmi at {case['hours']:g} h")
    ax.set(ylabel="radial error [nmi]", ylim=(0, None))
    ax.set_title(case["title"], fontsize=10)
    bx.set(xlabel="time after alignment [h]", ylabel="TRMS over [0, t] [nmi]", ylim=(0, None))
    for a in (ax, bx):
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper left")
    _save(fig, path)


def aided_figure(path, title, cres, mc, availability):
    """An aided study (module docstring): cres (``CovarianceResult``), mc (``MonteCarloResult``
    with the filter's sigma), availability (aid -> (n,) 1/0 on mc.t, ``study.aid_availability``).
    Log scale: the errors span the aided metres and an outage's hundreds."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    t = mc.t / 3600.0
    tc = (cres.t - cres.t[0]) / 3600.0
    for ax, q in zip(axes, ("north", "east")):
        for k, (name, up) in enumerate(availability.items()):
            out = up < 0.5
            ax.fill_between(t, 0, 1, where=out, transform=ax.get_xaxis_transform(),
                            color=f"C{k + 3}", alpha=0.15, step="post",
                            label=f"{name} outage" if out.any() else None)
        ax.plot(t, mc.envelope(q, "rms"), "C1", lw=1.4, label=f"Monte-Carlo RMS ({mc.n} runs)")
        # the filter's sigma broad and pale, the covariance's thin and dotted over it: the
        # truth-linearised ES-KF's are the same numbers, and both stay visible
        ax.plot(t, mc.envelope(f"sigma_{q}", "rms"), "C2", lw=4.5, alpha=0.45,
                label="filter's own sigma (RMS over runs)")
        ax.plot(tc, cres.sigma[q], "C0", ls=(0, (1, 1.5)), lw=1.6,
                label="closed-loop covariance sigma (dotted over the filter's where they agree)")
        ax.set(ylabel=f"{q} error [m]", yscale="log")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_title(title, fontsize=10)
    axes[0].legend(fontsize=8, loc="upper left")
    axes[1].set(xlabel="time after alignment [h]")
    _save(fig, path)


def consistency_figure(path, title, mc, bands, availability):
    """mc (``MonteCarloResult``), bands (series -> (low, high, dof), ``study.consistency_bands``),
    availability as for ``aided_figure``: one panel per series, its mean over runs, the band."""
    plt = _plt()
    fig, axes = plt.subplots(len(bands), 1, figsize=(9, 2.6 * len(bands) + 0.6), sharex=True,
                             squeeze=False)
    t = mc.t / 3600.0
    for ax, (name, (lo, hi, dof)) in zip(axes[:, 0], bands.items()):
        for k, (aid, up) in enumerate(availability.items()):
            ax.fill_between(t, 0, 1, where=up < 0.5, transform=ax.get_xaxis_transform(),
                            color=f"C{k + 3}", alpha=0.15, step="post",
                            label=f"{aid} outage" if (up < 0.5).any() else None)
        ax.plot(t, mc.envelope(name, "mean"), "C0", lw=1.0, label=f"mean over {mc.n} runs")
        ax.axhline(dof, color="k", lw=0.8, ls=":", label=f"expected ({dof})")
        ax.axhspan(lo, hi, color="C2", alpha=0.15, label="99 % band per epoch")
        ax.set(ylabel=name.replace("nees_", "ANEES ").replace("nis_", "ANIS "))
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")  # the same entries in every panel
    axes[0, 0].set_title(title, fontsize=10)
    axes[-1, 0].set(xlabel="time after alignment [h]")
    _save(fig, path)


def budget_figure(path, title, labels, shares, note=None):
    """A horizontal bar per source, largest at the top: shares (S,) of the TRMS^2 [-]
    (the caller sorts them and sums the small ones into one label); ``note`` under the title."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 0.32 * len(labels) + 1.6))
    y = list(range(len(labels)))[::-1]
    ax.barh(y, [100 * x for x in shares], color="C0")
    for yi, s in zip(y, shares):
        ax.text(100 * s, yi, f" {100 * s:.1f} %", va="center", fontsize=8)
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlim(0, 100 * max(shares) * 1.18)
    ax.set_xlabel("share of TRMS$^2$ over [0, T] [%]")
    ax.set_title(title if note is None else f"{title}\n{note}", fontsize=9)
    ax.grid(alpha=0.3, axis="x")
    _save(fig, path)


def sensitivity_figure(path, title, scales, curves, at_scenario):
    """A curve per source group: TRMS [nmi] (curves: group -> (len(scales),)) against the
    group's scale on its sigmas (log axis); ``at_scenario`` the TRMS at scale 1 [nmi]."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for k, (name, y) in enumerate(curves.items()):
        ax.plot(scales, y, color=f"C{k % 10}", ls="-" if k < 10 else "--", label=name)
    ax.axhline(at_scenario, color="k", lw=0.8, ls=":", label=f"as specified ({at_scenario:.3g} nmi)")
    ax.set(xscale="log", xlabel="scale on the group's sigmas (the filter's model unchanged) [-]",
           ylabel="TRMS over [0, T] [nmi]", title=title)
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    _save(fig, path)


def latitude_figure(path, title, lats_deg, trms_nmi, lat0_deg):
    """TRMS [nmi] against latitude [deg], the scenario's own latitude marked."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(lats_deg, trms_nmi, "o-", color="C0", label="covariance")
    ax.axvline(lat0_deg, color="k", lw=0.8, ls=":", label=f"the scenario's latitude ({lat0_deg:g} deg)")
    ax.set(xlabel="latitude [deg]", ylabel="TRMS over [0, T] [nmi]", title=title)
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def duration_figure(path, title, t_h, curves):
    """The paper's Fig 5 for any scenario: curves (name -> [nmi] on t_h [h after the
    alignment]), the TRMS drawn heavier."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, (name, y) in enumerate(curves.items()):
        ax.plot(t_h, y, color="k" if k == 0 else f"C{k - 1}", lw=2 if k == 0 else 1, label=name)
    ax.set(xlabel="time after alignment T [h]", ylabel="error [nmi]", title=title)
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def stacked_budget_figure(path, title, labels, groups):
    """One horizontal bar per study (``labels``, top to bottom), split into its source
    groups' shares of the TRMS^2 (groups: name -> a share per study [-], in legend order)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 0.36 * len(labels) + 2.2))
    y = list(range(len(labels)))[::-1]
    left = [0.0] * len(labels)
    for k, (name, shares) in enumerate(groups.items()):
        ax.barh(y, [100 * x for x in shares], left=left, color=f"C{k % 10}",
                hatch="//" if k >= 10 else None, label=name)
        left = [a + 100 * b for a, b in zip(left, shares)]
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of the 24 h TRMS$^2$ [%]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.18))
    _save(fig, path)
