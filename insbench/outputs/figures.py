"""Figures as PNG (matplotlib, Agg): they draw what they are handed and compute nothing.

* ``index_figure``: one of the paper's Figs 2-4, TRMS against T (curves from
  ``runs.table4.index_figure_cases``);
* ``fig5``: position error (1 sigma north, east, RMS radial) and TRMS over 24 h with the
  section-4 spec, after the 1 h alignment, from a covariance result;
* ``row_figure``: a Table 4 row's radial error: covariance bound, Monte-Carlo envelope and
  a few runs;
* ``aided_figure``: an aided study's north and east errors: Monte-Carlo RMS, the filter's own
  sigma and the closed-loop covariance's, the outages shaded;
* ``consistency_figure``: its ANEES and each aid's ANIS against their per-epoch bands.

Every file is written to a temporary name and renamed.
"""

from pathlib import Path

from insbench import units as u

LINE_STYLES = ("-", "--", ":")


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    path = Path(path)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=90)
    _plt().close(fig)
    tmp.replace(path)


def index_figure(path, case):
    """case: ``title``, ``t_h`` (N,) [h] and ``curves`` (label -> TRMS [m] on t_h)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for style, (label, curve) in zip(LINE_STYLES, case["curves"].items()):
        ax.plot(case["t_h"], curve / u.NMI, style, label=label)
    ax.set(xlabel="T [h]", ylabel="TRMS [nmi]", title=case["title"])
    ax.grid(alpha=0.3)
    ax.legend()
    _save(fig, path)


def fig5(path, cres):
    """cres: the covariance result of the navigation phase (``CovarianceResult``)."""
    plt = _plt()
    th = (cres.t - cres.t[0]) / 3600.0
    s = cres.sigma
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(th, s["north"] / u.NMI, label="1 sigma north")
    ax.plot(th, s["east"] / u.NMI, label="1 sigma east")
    ax.plot(th, s["radial"] / u.NMI, label="RMS radial")
    ax.plot(th, cres.trms_curve / u.NMI, "k", lw=2, label="TRMS")
    ax.axhline(1.0, color="r", ls=":", label="1 nmi")
    ax.set(xlabel="time after alignment [h]", ylabel="[nmi]",
           title="Fig 5: section-4 spec (30 ug, 0.0011 deg/h, 0.0011 deg/sqrt(h)), 36 deg N")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


def row_figure(path, title, cres, mc, p95=True, shown=5):
    """The radial error of one study: cres (``CovarianceResult``), mc (``MonteCarloResult``
    or None); ``p95``: the envelopes hold a 95th percentile."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    th = (cres.t - cres.t[0]) / 3600.0
    sig = cres.sigma["radial"]
    ax.fill_between(th, 0, 3 * sig / u.NMI, color="C0", alpha=0.15, label="covariance: 3 x RMS radial")
    ax.plot(th, sig / u.NMI, "C0", label="covariance: RMS radial")
    if mc is not None:
        t = mc.t / 3600.0
        ax.plot(t, mc.envelope("radial", "rms") / u.NMI, "C1--", label=f"Monte-Carlo RMS ({mc.n} runs)")
        if p95:
            ax.plot(t, mc.envelope("radial", "p95") / u.NMI, "C1:", label="Monte-Carlo 95th percentile")
        r = mc.shown["radial"]
        for k in range(min(shown, len(r))):
            ax.plot(t, r[k] / u.NMI, color="grey", lw=0.6, alpha=0.7, label="runs" if k == 0 else None)
    ax.set(xlabel="time after alignment [h]", ylabel="radial error [nmi]", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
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
                            color=f"C{k + 3}", alpha=0.15, step="mid",
                            label=f"{name} outage" if out.any() else None)
        ax.plot(t, mc.envelope(q, "rms"), "C1", lw=1.4, label=f"Monte-Carlo RMS ({mc.n} runs)")
        ax.plot(t, mc.envelope(f"sigma_{q}", "rms"), "C2--", lw=1.2, label="filter's own sigma (RMS over runs)")
        ax.plot(tc, cres.sigma[q], "C0:", lw=1.6, label="closed-loop covariance sigma")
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
                            color=f"C{k + 3}", alpha=0.15, step="mid",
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
