"""Rerun recordings (.rrd) of a study, for offline review in the Rerun viewer.

One timeline, ``sim_time`` (a duration from the start of the alignment); log time is
not used (everything that varies is sent with ``send_columns``, everything else is
static).  Entities (series that share a time axis share an entity):

* ``scenario`` (the YAML), ``summary`` (TRMS values, seeds, versions): text documents;
* ``phase``: a text log marking coarse alignment, fine alignment, free navigation;
* ``map/truth`` (GeoLineStrings) and ``map/ship`` (GeoPoints over time); ``map/runs/<i>``
  the navigated tracks of the first runs; ``local/...`` the same as 3-D lines in a local
  east-north-up frame [m] at the start point;
* ``errors/<q>`` for q in north, east, radial [m], v_N, v_E [m/s], phi_N, phi_E, phi_D
  [µrad] (``QUANTITIES``): the shown runs (one series each); ``errors/<q>/covariance``
  (+-1 and +-3 sigma; the radial error's RMS, it cannot be negative) and
  ``errors/<q>/monte_carlo`` (mean, mean +- 3 std, the scenario's percentiles; radial:
  the mean and percentiles) beside them;
* ``trms``: covariance, Monte-Carlo and (where it applies) closed-form index, against T;
  the covariance (and TRMS) logged every ``outputs.decimation_s`` (``logged_epochs``);
* ``alignment/phi_<axis>`` [µrad]: the shown runs' attitude errors during fine alignment,
  with the filter's own +-1 sigma (``/filter``) and the true error's (``/true``, the
  closed-loop covariance: with the paper's filter, which leaves the accelerometer biases
  out, the runs scatter by this one, not by the filter's);
* aided scenarios: ``consistency/<series>`` (the ANEES of the judged navigation errors and
  each aid's ANIS, mean over runs, with its per-epoch 99 % chi-square band),
  ``errors/<north|east>/filter`` (the filter's own +-1 sigma, RMS over
  runs, beside the covariance's), ``innovations/<row>`` (the shown runs' innovations of each
  aid's rows, with +-RMS over runs; gaps where the aid gave nothing), ``aiding/<aid>`` (1
  where the aid measures, 0 in its outages), and the outages' starts and ends in ``phase``.

Every series has its colour and width by kind (``STYLE``: covariance blue, Monte-Carlo
red/orange, the filter's own sigma green, the true error's purple, runs faint grey) and its
unit in its name.  A default blueprint lays out the map, the position errors with their
bounds, TRMS, and the alignment.  Written to a temporary name and renamed.
"""

import contextlib
from pathlib import Path

import numpy as np

from insbench import __version__, earth, units as u
from insbench.runs.storage import write_atomic

TIMELINE = "sim_time"
#: the errors drawn: name, the unit shown, and the SI value of one shown unit
QUANTITIES = (("north", "m", 1.0), ("east", "m", 1.0), ("radial", "m", 1.0), ("v_N", "m/s", 1.0),
              ("v_E", "m/s", 1.0), ("phi_N", "µrad", u.URAD), ("phi_E", "µrad", u.URAD),
              ("phi_D", "µrad", u.URAD))
UNIT = {q: (unit, scale) for q, unit, scale in QUANTITIES}
#: what each kind of series looks like, one home: RGBA colour and line width [ui points].
#: The covariance is blue (its 3 sigma lighter), the Monte-Carlo statistics red and orange,
#: the filter's own sigma green, the true error's sigma purple, the runs faint grey.
STYLE = {"covariance": ([31, 119, 180, 255], 2.0), "covariance 3": ([31, 119, 180, 150], 1.0),
         "monte_carlo": ([214, 39, 40, 255], 2.0), "percentile": ([255, 127, 14, 255], 1.0),
         "filter": ([44, 160, 44, 255], 2.0), "true": ([148, 103, 189, 255], 2.0),
         "index": ([20, 20, 20, 255], 1.5), "band": ([90, 90, 90, 200], 1.0),
         "run": ([150, 150, 150, 120], 0.5), "signal": ([31, 119, 180, 255], 1.5)}


def _series(rec, rr, entity, t, columns, names, kinds):
    """One entity, several series: names, colours and widths (``STYLE`` of each of
    ``kinds``) are static, values columnar."""
    rec.log(entity, rr.SeriesLines(names=list(names), colors=[STYLE[k][0] for k in kinds],
                                   widths=[STYLE[k][1] for k in kinds]), static=True)
    rr.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, float))],
                    columns=rr.Scalars.columns(scalars=np.column_stack(columns)), recording=rec)


def blueprint(t_end, t_align, aided_panels=()):
    """Default layout; plots span the whole run (the alignment plots its phase), not a window
    around the time cursor."""
    import rerun.blueprint as rrb
    from rerun.blueprint.archetypes import TimeAxis
    from rerun.blueprint.components import TimeRange
    whole = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.infinite())

    def axis(a, b):
        return TimeAxis(view_range=TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=a),
                                             end=rrb.TimeRangeBoundary.absolute(seconds=b)))

    def plot(origin, name, a=t_align, b=t_end):
        return rrb.TimeSeriesView(origin=origin, name=name, time_ranges=whole, axis_x=axis(a, b))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.MapView(origin="map", name="track"),
                         plot("trms", "TRMS")),
            rrb.Vertical(*[plot(f"errors/{q}", f"{q} error [{UNIT[q][0]}]") for q in ("north", "east", "radial")]),
            rrb.Tabs(*([rrb.Vertical(*[plot(origin, title) for origin, title in aided_panels],
                                     name="aiding")] if aided_panels else []),  # first: the aided study's own
                     rrb.Vertical(*[plot(f"alignment/phi_{a}", f"alignment phi_{a} [µrad]", 0.0, t_align)
                                    for a in "NED"],
                                  name="alignment"),
                     rrb.Vertical(*[plot(f"errors/{q}", f"{q} error [{UNIT[q][0]}]")
                                    for q in ("v_N", "v_E", "phi_N", "phi_E", "phi_D")],
                                  name="velocity and attitude"),
                     rrb.Spatial3DView(origin="local", name="local track"),
                     rrb.TextDocumentView(origin="scenario", name="scenario"),
                     rrb.TextDocumentView(origin="summary", name="summary"),
                     rrb.TextLogView(origin="phase", name="phases")),
            column_shares=[2, 3, 2]),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


def write(path, sc, summary, mc, cres, seq=None, trms=None, shown=5, availability=None, bands=None):
    """Write the recording of a study to ``path``; it draws what it is handed.

    mc: the summarised Monte-Carlo (``montecarlo.MonteCarloResult``) or None;
    cres: the covariance result of the navigation phase; seq: the alignment's filter sequence;
    trms: name -> TRMS curve [m] on ``cres.t`` (``runs.study.trms_curves``; default: the
    covariance's alone); availability: aid -> (n,) 1/0 on ``mc.t`` (``runs.study.aid_availability``);
    bands: series -> (low, high, dof) of the ANEES / ANIS (``runs.study.consistency_bands``).
    Rerun runs in strict mode, so a call the installed rerun-sdk does not accept raises
    instead of leaving a recording with parts missing; on any failure the temporary file is
    removed and nothing is written at ``path``.  Returns the path.
    """
    import rerun as rr
    import yaml
    rr.set_strict_mode(True)
    path = Path(path)
    trms = trms or {"covariance": cres.trms_curve}

    def write(tmp):
        rec = rr.RecordingStream("insbench", recording_id=f"{sc.name}-{sc.sha256()[:16]}",
                                 send_properties=False)
        try:
            rec.save(str(tmp))
            align = sc.alignment_config()
            t0 = align.duration
            rec.log("scenario", rr.TextDocument(yaml.safe_dump(sc.model_dump(mode="json"),
                                                               sort_keys=False),
                                                media_type=rr.MediaType.TEXT), static=True)
            rec.log("summary", rr.TextDocument(_summary_md(sc, summary),
                                               media_type=rr.MediaType.MARKDOWN), static=True)
            times, texts = [0.0, align.coarse, t0], ["coarse alignment", "fine alignment (Kalman filter)",
                                                     "free inertial navigation" if sc.aiding is None
                                                     else f"aided navigation ({sc.filter_name})"]
            if mc is not None and availability:
                for name, up in availability.items():
                    for k in np.flatnonzero(np.diff(up) != 0) + 1:
                        times.append(float(mc.t[k] + t0))
                        texts.append(f"{name} {'back' if up[k] else 'outage'}")
            order = np.argsort(times, kind="stable")
            rr.send_columns("phase", indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times)[order])],
                            columns=rr.TextLog.columns(text=[texts[i] for i in order]), recording=rec)
            keep = logged_epochs(cres.t, sc.outputs.decimation_s)
            _covariance(rec, rr, cres, keep)
            panels = ()
            if mc is not None:
                _monte_carlo(rec, rr, sc, mc, t0, shown)
                panels = _aided(rec, rr, mc, t0, shown, availability or {})
                if bands:
                    panels = _consistency(rec, rr, mc, t0, bands) + panels
            _trms(rec, rr, cres.t[keep], {k: v[keep] for k, v in trms.items()})
            if seq is not None:
                _alignment(rec, rr, seq, mc, shown)
            rec.send_blueprint(blueprint(t0 + sc.navigate_s, t0, panels))
            rec.flush()
        finally:  # the file is complete (or abandoned) before it is renamed (or removed)
            with contextlib.suppress(Exception):
                rec.disconnect()
    write_atomic(path, write)
    return path


def _summary_md(sc, s):
    t = s["trms_nmi"]

    def f(x):
        return "-" if x is None else f"{x:.4f} nmi"
    return "\n".join([
        f"# {sc.name}", "", sc.description, "",
        "| TRMS | value |", "|---|---|",
        f"| covariance | {f(t['covariance'])} |",
        f"| Monte-Carlo ({s['runs']} runs) | {f(t['monte_carlo'])} "
        + ("" if t["monte_carlo_stderr"] is None else f"+- {t['monte_carlo_stderr']:.4f} (s.e.)") + " |",
        f"| index eq48 + eq58 | {f(t['index'])} |", "",
        f"seed {sc.analysis.seed}, scenario sha256 {sc.sha256()[:16]}, insbench {__version__}",
    ])


def logged_epochs(t, every):
    """Indices of the covariance epochs t (N,) [s] a recording logs: one per ``every`` seconds
    (the Monte-Carlo's own record interval, ``outputs.decimation_s``) and the last; a covariance
    at a 1 s step (a sea state) would otherwise be most of the file."""
    step = t[1] - t[0] if len(t) > 1 else every
    stride = max(1, int(round(every / step)))
    return np.unique(np.r_[np.arange(0, len(t), stride), len(t) - 1])


def _covariance(rec, rr, cres, keep):
    """Each error's covariance bounds at the epochs ``keep``; the radial error, which cannot
    be negative, its RMS."""
    t = cres.t[keep]
    for q, unit, scale in QUANTITIES:
        s = cres.sigma[q][keep] / scale
        if q == "radial":
            _series(rec, rr, f"errors/{q}/covariance", t, [s], [f"RMS radial (covariance) [{unit}]"],
                    ["covariance"])
            continue
        _series(rec, rr, f"errors/{q}/covariance", t, [s, -s, 3 * s, -3 * s],
                [f"+1 sigma (covariance) [{unit}]", "-1 sigma (covariance)", "+3 sigma (covariance)",
                 "-3 sigma (covariance)"], ["covariance", "covariance", "covariance 3", "covariance 3"])


def _monte_carlo(rec, rr, sc, mc, t0, shown):
    """The shown runs and the Monte-Carlo statistics of each error; the radial error's
    mean and percentiles (no mean - 3 std below zero)."""
    t = mc.t + t0
    pct = sc.analysis.percentiles
    for q, unit, scale in QUANTITIES:
        x = mc.shown[q]
        k = min(shown, len(x))
        _series(rec, rr, f"errors/{q}", t, [r / scale for r in x[:k]],
                [f"run {i} [{unit}]" for i in range(k)], ["run"] * k)
        mean, std = mc.envelope(q, "mean") / scale, mc.envelope(q, "std") / scale
        cols = [mean] if q == "radial" else [mean, mean + 3 * std, mean - 3 * std]
        names = [f"mean over {mc.n} runs [{unit}]"] + ([] if q == "radial" else
                                                      ["mean + 3 std", "mean - 3 std"])
        kinds = ["monte_carlo"] * len(cols)
        cols += [mc.envelope(q, f"p{p:g}") / scale for p in pct]
        names += [f"p{p:g} over {mc.n} runs" for p in pct]
        kinds += ["percentile"] * len(pct)
        _series(rec, rr, f"errors/{q}/monte_carlo", t, cols, names, kinds)
    lat0, lon0 = mc.truth_lat[0], mc.truth_lon[0]
    truth = np.degrees(np.column_stack([mc.truth_lat, mc.truth_lon]))
    rec.log("map/truth", rr.GeoLineStrings(lat_lon=[truth], colors=[[255, 255, 255]]), static=True)
    rr.send_columns("map/ship", indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                    columns=rr.GeoPoints.columns(positions=truth), recording=rec)
    n, e = earth.local_ne(mc.truth_lat, mc.truth_lon, lat0, lon0)
    rec.log("local/truth", rr.LineStrips3D([np.column_stack([e, n, 0 * n])]), static=True)
    lat, lon = mc.shown["lat"][:shown], mc.shown["lon"][:shown]
    for i in range(len(lat)):
        rec.log(f"map/runs/{i}", rr.GeoLineStrings(lat_lon=[np.degrees(np.column_stack([lat[i], lon[i]]))]),
                static=True)
        n, e = earth.local_ne(lat[i], lon[i], lat0, lon0)
        rec.log(f"local/runs/{i}", rr.LineStrips3D([np.column_stack([e, n, 0 * n])]), static=True)


def _aided(rec, rr, mc, t0, shown, availability):
    """The filter's sigma beside the errors, the innovations, the aids' availability; returns
    their panels, (origin, title) each."""
    t = mc.t + t0
    names = sorted({s for s in mc.envelopes["series"].unique()})
    for q in ("north", "east"):
        if f"sigma_{q}" in names:
            s = mc.envelope(f"sigma_{q}", "rms")
            _series(rec, rr, f"errors/{q}/filter", t, [s, -s],
                    ["+1 sigma, the filter's own (RMS over runs) [m]", "-1 sigma, the filter's own"],
                    ["filter", "filter"])
    rows = [n[3:] for n in mc.shown if n.startswith("nu_")]
    for n in rows:
        x = mc.shown[f"nu_{n}"]
        k = min(shown, len(x))
        _series(rec, rr, f"innovations/{n}", t, list(x[:k]), [f"run {i}" for i in range(k)],
                ["run"] * k)
        s = mc.envelope(f"nu_{n}", "rms")
        _series(rec, rr, f"innovations/{n}/monte_carlo", t, [s, -s],
                ["+RMS over runs", "-RMS over runs"], ["monte_carlo", "monte_carlo"])
    for name, up in availability.items():
        _series(rec, rr, f"aiding/{name}", t, [up], [f"{name} measuring (1) / outage (0)"], ["signal"])
    return tuple((f"innovations/{n}", f"innovation {n}") for n in rows) + tuple(
        (f"aiding/{a}", f"{a} available") for a in availability)


def _consistency(rec, rr, mc, t0, bands):
    """``consistency/<series>``: the ANEES / ANIS (mean over runs) with its per-epoch band."""
    t = mc.t + t0
    for name, (lo, hi, dof) in bands.items():
        x = mc.envelope(name, "mean")
        _series(rec, rr, f"consistency/{name}", t, [x, 0 * x + lo, 0 * x + hi],
                [f"mean over {mc.n} runs (dof {dof})", "99 % band, low", "99 % band, high"],
                ["monte_carlo", "band", "band"])
    return tuple((f"consistency/{n}", n.replace("nees_", "ANEES ").replace("nis_", "ANIS "))
                 for n in bands)


def _trms(rec, rr, t, curves):
    names = list(curves)
    kinds = {"covariance": "covariance", "Monte-Carlo": "monte_carlo"}
    _series(rec, rr, "trms", t, [curves[k] / u.NMI for k in names], [f"{k} [nmi]" for k in names],
            [kinds.get(k, "index") for k in names])


def _alignment(rec, rr, seq, mc, shown):
    """The fine alignment's attitude errors [µrad]: the shown runs, the filter's own +-1
    sigma and the true error's +-1 sigma (the closed-loop covariance; the runs scatter by
    it, and it differs from the filter's where the filter leaves errors out)."""
    sig, true = seq.attitude_sigma / u.URAD, seq.true_attitude_sigma / u.URAD
    phi = None if mc is None else mc.shown["align_phi"][:shown] / u.URAD
    ta = None if mc is None else mc.align_t
    for i, a in enumerate("NED"):
        _series(rec, rr, f"alignment/phi_{a}/filter", seq.t, [sig[:, i], -sig[:, i]],
                ["+1 sigma, the filter's own [µrad]", "-1 sigma, the filter's own"], ["filter", "filter"])
        _series(rec, rr, f"alignment/phi_{a}/true", seq.t, [true[:, i], -true[:, i]],
                ["+1 sigma of the true error (closed-loop covariance) [µrad]", "-1 sigma of the true error"],
                ["true", "true"])
        if phi is not None:
            _series(rec, rr, f"alignment/phi_{a}", ta, list(phi[:, :, i]),
                    [f"run {k} [µrad]" for k in range(len(phi))], ["run"] * len(phi))
