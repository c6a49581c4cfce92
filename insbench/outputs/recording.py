"""Rerun recordings (.rrd) of a study, for offline review in the Rerun viewer.

One timeline, ``time_after_alignment`` (``TIMELINE``): a duration from the end of the
alignment, the start of navigation, the origin of ``envelopes.parquet``,
``covariance.parquet``, ``series.parquet`` and the reports; the alignment runs at negative
times.  Log time is not used (everything that varies is sent with ``send_columns``,
everything else is static).  Entities (series that share a time axis share an entity):

* ``verdict`` (``studies.verdict``: who, the headline numbers in their units, the check per
  phase where one was made, the notes; its view first, at the top left), ``scenario`` (the
  settings that differ from the defaults: the file as a user writes it),
  ``scenario_expanded`` (every setting), ``summary`` (TRMS values, seeds, versions): text
  documents;
* ``phase``: a text log marking coarse alignment, fine alignment, free navigation;
* ``map/truth`` (GeoLineStrings, dark) and ``map/ship`` (GeoPoints over time);
  ``map/runs/<i>`` the navigated tracks of the first runs (grey); the map view zoomed to
  them (``map_zoom``), in the layout only where the ship moves (a ship at the quay's map is
  a dot: the error plane takes its room);
* ``error_plane``: the horizontal error plane, east right and north up (points at (east,
  -north): Rerun's 2-D y points down), every ``PLANE_EVERY_S``: the covariance's 1
  and 3 sigma ellipses (``/covariance``) and the shown runs' errors (``/runs``), so the view
  at the time cursor shows that epoch's; ``/scale`` a scale bar of a round length,
  ``/axes`` the zero-error cross, ``/compass`` arrows labelled north (up) and east (right)
  (no rulers: theirs would count south);
* ``errors/<q>`` for q in north, east, radial [m], v_N, v_E [m/s], phi_N, phi_E, phi_D
  [µrad] (``QUANTITIES``): the shown runs (one series each); ``errors/<q>/covariance``
  (+-1 and +-3 sigma; the radial error's RMS, it cannot be negative) and
  ``errors/<q>/monte_carlo`` (mean, mean +- 3 std, the scenario's percentiles where the
  runs are not all drawn: ``percentiles_drawn``; radial: the mean and percentiles) beside them;
* ``trms``: covariance, Monte-Carlo and (where it applies) closed-form index, against T;
  the covariance (and TRMS) logged every ``outputs.decimation_s`` (``logged_epochs``);
* ``alignment/phi_<axis>`` [µrad]: the shown runs' attitude errors during fine alignment,
  with the filter's own +-1 sigma (``/filter``) and the true error's (``/true``, the
  closed-loop covariance: with the paper's filter, which leaves the accelerometer biases
  out, the runs scatter by this one, not by the filter's);
* aided scenarios: ``consistency/<series>`` (the ANEES of the judged navigation errors and
  each aid's ANIS, mean over runs, with its per-epoch 99 % chi-square band, its expected
  value and the share of epochs outside the band),
  ``errors/<north|east>/filter`` (the filter's own +-1 sigma, RMS over
  runs, beside the covariance's), ``innovations/<row>`` (the shown runs' innovations of each
  aid's rows, with +-RMS over runs; gaps where the aid gave nothing), ``aiding/<aid>`` (1
  where the aid measures, 0 in its outages), and the outages' starts and ends in ``phase``;
  ``biases/<block>_<axis>`` (gyro [deg/h], accelerometer [µg]): each bias the filter
  estimates, its estimate minus the truth for the shown runs with the filter's own +-3 sigma
  and +-3 RMS over runs (``_biases``; the "biases" tab); ``<panel>/outage`` on every error
  and bias panel: a pale amber bar along zero over each outage, to the first record after
  it (``_outages``); ``nis/<aid>``: each aid's NIS over all runs and records as a density
  (bar chart) beside the chi-square density of its dof (``/chi2``; the "NIS histograms" tab);
* ``turntable``: the table's outer (and inner) angle [deg, wrapped to [-45, 315)] over its
  first periods (``studies.study.table_angles``; the "turntable" tab).

Every series has its colour and width by kind (``STYLE``: covariance blue, Monte-Carlo
red/orange, the filter's own sigma green, the true error's purple, runs faint grey) and its
unit in its name.  A default blueprint lays out the map, the position errors with their
bounds, TRMS, the error plane and the alignment; the error panels hide their legends (they
would cover a third of the plot) and say the colours in their titles (``key``); a series'
name shows on hover.  Every plot's time range is its span and ``PAD`` either side, so
its first and last ticks ("+0s", "+24h") show whole.  The alignment panels' vertical range leaves out the first quarter of
the fine alignment, where a moving coarse alignment's errors are 100x the rest (zoom out to
see them).  Written to a temporary name and renamed.
"""

import contextlib
from pathlib import Path

import numpy as np

from insbench import __version__, units as u
from insbench.atomic import write_atomic
from insbench.outputs import reports

TIMELINE = "time_after_alignment"
#: the share of a plot's time span left free either side (its end ticks not clipped)
PAD = 0.03
#: interval of the error plane's ellipses and run points [s] (at least the decimation)
PLANE_EVERY_S = 3600.0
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
         "run": ([150, 150, 150, 120], 0.5), "signal": ([31, 119, 180, 255], 1.5),
         "truth": ([20, 20, 20, 255], 2.5), "expected": ([20, 20, 20, 255], 1.0),
         "outage": ([255, 200, 120, 255], 6.0), "table": ([31, 119, 180, 255], 1.5),
         "table inner": ([214, 39, 40, 255], 1.5), "histogram": ([60, 60, 60, 255], 1.0),
         "density": ([31, 119, 180, 90], 1.0), "axis": ([120, 120, 120, 255], 1.0)}
#: the colours said in words, for the panel titles (``key``)
#: (MC: Monte-Carlo; short, so the titles fit their panels)
WORDS = {"covariance": "blue: covariance ±1σ, ±3σ", "covariance rms": "blue: covariance RMS",
         "monte_carlo": "red: MC mean, ±3 std", "mean": "red: MC mean",
         "innovation rms": "red: ±RMS over runs", "nees": "red: mean over runs", "percentile":
         "orange: percentiles", "filter": "green: filter σ", "true": "purple: true σ",
         "run": "grey: runs", "band": "grey: 99 % band", "signal": "blue: 1 measuring, 0 outage",
         "bias rms": "red: ±3 RMS over runs", "filter 3": "green: filter ±3σ",
         "expected": "black: expected", "outage": "amber bar: aid outage",
         "table": "blue: outer A", "table inner": "red: inner B"}


def key(title, kinds):
    """A panel title with its colours said (``WORDS``), the panel's legend being hidden."""
    return f"{title} · " + " · ".join(WORDS[k] for k in kinds)


def _series(rec, rr, entity, t, columns, names, kinds):
    """One entity, several series: names, colours and widths (``STYLE`` of each of
    ``kinds``) are static, values columnar."""
    rec.log(entity, rr.SeriesLines(names=list(names), colors=[STYLE[k][0] for k in kinds],
                                   widths=[STYLE[k][1] for k in kinds]), static=True)
    rr.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, float))],
                    columns=rr.Scalars.columns(scalars=np.column_stack(columns)), recording=rec)


def blueprint(t_end, t_align, aided_panels=(), zoom=None, plane=None, align_y=None, kinds=None,
              bias_panels=(), moving=True, table_window=None, histogram_panels=(), y_ranges=None):
    """Default layout on the ``TIMELINE`` (0: the end of the alignment); plots span the
    whole navigation (the alignment plots [-t_align, 0]), not a window around the time
    cursor, with ``PAD`` of the span either side, so that the first and last ticks (hours:
    "+12h") are not clipped.  zoom: the map's (``map_zoom``); plane: the error plane's
    half-width [m]; align_y: axis -> (low, high) of the alignment panels [µrad]; kinds: panel
    origin -> the series kinds it draws (for its title, ``key``); aided_panels, bias_panels:
    (origin, title) of the "consistency" (``consistency/*``), "aiding" (the rest) and
    "biases" tabs; histogram_panels: (origin, title) of
    the "NIS histograms" tab (bar charts); moving: the ship moves (else no map: a stationary
    ship's map is a dot, the error plane takes its room); table_window: (start, end) [s] of
    the "turntable" tab's angles, or None (no turntable); y_ranges: panel origin -> its
    vertical range where the viewer's own would label only its zero (``readable_range``)."""
    import rerun.blueprint as rrb
    kinds = kinds or {}
    hidden = rrb.PlotLegend(visible=False)

    y_ranges = y_ranges or {}

    def plot(origin, name, a=0.0, b=t_end, y=None, legend=hidden):
        title = key(name, kinds[origin]) if origin in kinds else name
        y = y if y is not None else y_ranges.get(origin)
        return rrb.TimeSeriesView(origin=origin, name=title, time_ranges=_whole(), axis_x=_time_axis(a, b),
                                  plot_legend=legend,
                                  axis_y=None if y is None else rrb.ScalarAxis(range=y))
    align_y = align_y or {}
    half = plane or 1.0
    error_plane = rrb.Spatial2DView(
        origin="error_plane", name="error plane, north up · blue: covariance 1σ, 3σ · grey: runs",
        visual_bounds=rrb.VisualBounds2D(x_range=[-half, half], y_range=[-half, half]),
        rulers=rrb.archetypes.Rulers(visible=False))
    left = [rrb.TextDocumentView(origin="verdict", name="verdict")]  # first: what it says
    if moving:
        left.append(rrb.MapView(origin="map", name="track · dark: truth · grey: runs", zoom=zoom))
    left += [error_plane,
             plot("trms", "TRMS over [0, t] [nmi]", legend=rrb.PlotLegend(corner="RightBottom"))]
    tabs = []
    judged = [(o, t) for o, t in aided_panels if o.startswith("consistency/")]
    aiding = [(o, t) for o, t in aided_panels if not o.startswith("consistency/")]
    if judged:  # first: the aided study's own, each tab few panels (tall enough to read)
        tabs.append(rrb.Vertical(*[plot(origin, title) for origin, title in judged], name="consistency"))
    if aiding:
        tabs.append(rrb.Vertical(*[plot(origin, title) for origin, title in aiding], name="aiding"))
    if histogram_panels:
        tabs.append(rrb.Vertical(*[rrb.BarChartView(origin=origin, name=title,
                                                    plot_legend=rrb.PlotLegend(corner="RightTop"))
                                   for origin, title in histogram_panels], name="NIS histograms"))
    if bias_panels:
        tabs.append(rrb.Vertical(*[plot(origin, title) for origin, title in bias_panels], name="biases"))
    if table_window is not None:
        tabs.append(rrb.Vertical(plot("turntable", "turntable angles [deg] (the first periods: the "
                                      "pattern repeats)", *table_window), name="turntable"))
    tabs += [rrb.Vertical(*[plot(f"alignment/phi_{a}", f"phi_{a} [µrad]", -t_align, 0.0,
                                 y=align_y.get(a)) for a in "NED"], name="alignment"),
             rrb.Vertical(*[plot(f"errors/{q}", f"{q} error [{UNIT[q][0]}]")
                            for q in ("v_N", "v_E", "phi_N", "phi_E", "phi_D")],
                          name="velocity and attitude"),
             rrb.TextDocumentView(origin="scenario", name="scenario"),
             rrb.TextDocumentView(origin="scenario_expanded", name="scenario, expanded"),
             rrb.TextDocumentView(origin="summary", name="summary"),
             rrb.TextLogView(origin="phase", name="phases")]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*left, row_shares=[4, 2, 3, 2] if moving else [4, 5, 2]),
            rrb.Vertical(*[plot(f"errors/{q}", f"{q} error [{UNIT[q][0]}]") for q in ("north", "east", "radial")]),
            rrb.Tabs(*tabs),
            column_shares=[2, 4, 2]),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


#: the viewer labels a plot's vertical axis at powers of ten only, and hides a step whose
#: labels would come closer than about 18 pixels: in a column of n panels of a 1000-pixel
#: window (about 750 / n pixels each) a reach of more than ``CROWDED_PANELS`` / n times its
#: leading power of ten is crowded (only 0 labelled), and gets the next power as its range,
#: so that -10^k, 0 and 10^k are labelled (measured in the web viewer: a reach of 9 x 10^2
#: in a column of three showed 0 alone, one of 6 x 10^3 every 10^3)
CROWDED_PANELS = 21.0


def readable_range(arrays, nonnegative=False, panels=3):
    """(low, high) for a plot of ``arrays`` (any shapes; NaN ignored), one of ``panels`` in
    its column, whose largest magnitude H is more than ``CROWDED_PANELS`` / panels x
    10^floor(log10 H): +-1.05 x 10^(floor(log10 H) + 1) (a nonnegative quantity from just
    below 0); None where the viewer's own range labels several ticks (or nothing is drawn)."""
    values = [np.abs(np.ravel(np.asarray(a, float))) for a in arrays]
    finite = [v[np.isfinite(v)] for v in values]
    reach = max((float(v.max()) for v in finite if v.size), default=0.0)
    if reach <= 0.0:
        return None
    k = 10.0 ** np.floor(np.log10(reach))
    if reach / k <= CROWDED_PANELS / panels:
        return None
    top = 1.05 * 10.0 * k
    return (-0.03 * top, top) if nonnegative else (-top, top)


def _whole():
    """The data a plot draws: all of it, not a window around the time cursor."""
    import rerun.blueprint as rrb
    return rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                end=rrb.TimeRangeBoundary.infinite())


def _time_axis(a, b):
    """A plot's time axis over [a, b] [s] and ``PAD`` of it either side."""
    import rerun.blueprint as rrb
    from rerun.blueprint.archetypes import TimeAxis
    from rerun.blueprint.components import TimeRange
    pad = PAD * (b - a)
    return TimeAxis(view_range=TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=a - pad),
                                         end=rrb.TimeRangeBoundary.absolute(seconds=b + pad)))


def map_zoom(lat, lon, pixels=400.0):
    """A web-map zoom level that holds the tracks ``lat``, ``lon`` [rad] (any shapes) in a
    view of about ``pixels``: at zoom z a 256-pixel tile spans 360 / 2^z deg of longitude."""
    lat, lon = np.degrees(np.ravel(lat)), np.degrees(np.ravel(lon))
    span = max(np.ptp(lat), np.ptp(lon) * np.cos(np.radians(np.mean(lat))), 1e-5)
    return float(np.clip(np.log2(360.0 * pixels / 256.0 / (1.3 * span)), 1.0, 19.0))


def ellipse(P, k=1.0, n=73):
    """(n, 2) points of the k-sigma ellipse of a north-east covariance P (2, 2) [m^2], as
    (east, -north): the error plane's x right = east, y down = south."""
    lam, V = np.linalg.eigh(np.asarray(P, float)[:2, :2])
    a = np.linspace(0.0, 2.0 * np.pi, n)
    ne = (V * (k * np.sqrt(np.clip(lam, 0.0, None)))) @ np.vstack([np.cos(a), np.sin(a)])
    return np.column_stack([ne[1], -ne[0]])


def write(path, sc, summary, mc, cres, seq=None, trms=None, shown=None, availability=None, bands=None,
          outside=None, histograms=None, table=None):
    """Write the recording of a study to ``path``; it draws what it is handed.

    mc: the summarised Monte-Carlo (``montecarlo.MonteCarloResult``) or None; shown: the runs
    drawn one by one (default: every run whose histories the summary kept, all of a small
    study's: ``runs.summary.shown_runs``);
    cres: the covariance result of the navigation phase; seq: the alignment's filter sequence;
    trms: name -> TRMS curve [m] on ``cres.t`` (``studies.study.trms_curves``; default: the
    covariance's alone); availability: aid -> (n,) 1/0 on ``mc.t`` (``studies.study.aid_availability``);
    bands: series -> (low, high, dof) of the ANEES / ANIS (``studies.study.consistency_bands``);
    outside: series -> the fraction of its epochs outside its band (``studies.study.epochs_outside``);
    histograms: NIS series -> (centres, observed density, chi-square density, bin width, runs x
    records counted, share beyond the last bin, dof) (``studies.study.nis_densities``);
    table: the turntable's angles, (t [s after the alignment], A [deg], B [deg] or None,
    window (start, end) [s]) (``studies.study.table_angles``), or None.
    Rerun runs in strict mode, so a call the installed rerun-sdk does not accept raises
    instead of leaving a recording with parts missing; on any failure the temporary file is
    removed and nothing is written at ``path``.  Returns the path.
    """
    import rerun as rr
    import yaml
    rr.set_strict_mode(True)
    path = Path(path)
    trms = trms or {"covariance": cres.trms_curve}
    if shown is None:
        shown = 5 if mc is None else len(mc.shown["north"])

    def write(tmp):
        rec = rr.RecordingStream("insbench", recording_id=f"{sc.name}-{sc.sha256()[:16]}",
                                 send_properties=False)
        try:
            rec.save(str(tmp))
            align = sc.alignment_config()
            t0 = align.duration
            rec.log("scenario", rr.TextDocument(
                "# the settings that differ from insbench's defaults (every one: the next tab)\n"
                + yaml.safe_dump(sc.model_dump(mode="json", exclude_defaults=True), sort_keys=False),
                media_type=rr.MediaType.TEXT), static=True)
            rec.log("scenario_expanded", rr.TextDocument(
                yaml.safe_dump(sc.model_dump(mode="json"), sort_keys=False),
                media_type=rr.MediaType.TEXT), static=True)
            rec.log("summary", rr.TextDocument(_summary_md(sc, summary),
                                               media_type=rr.MediaType.MARKDOWN), static=True)
            rec.log("verdict", rr.TextDocument(reports.verdict_markdown(summary["verdict"]),
                                               media_type=rr.MediaType.MARKDOWN), static=True)
            times, texts = [-t0, align.coarse - t0, 0.0], ["coarse alignment", "fine alignment (Kalman filter)",
                                                           "free inertial navigation" if sc.aiding is None
                                                           else f"aided navigation ({sc.filter_name})"]
            if mc is not None and availability:
                for name, up in availability.items():
                    for k in np.flatnonzero(np.diff(up) != 0) + 1:
                        times.append(float(mc.t[k]))
                        texts.append(f"{name} {'back' if up[k] else 'outage'}")
            order = np.argsort(times, kind="stable")
            rr.send_columns("phase", indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times)[order])],
                            columns=rr.TextLog.columns(text=[texts[i] for i in order]), recording=rec)
            keep = logged_epochs(cres.t, sc.outputs.decimation_s)
            _covariance(rec, rr, cres, keep, t0)
            panels, bias_panels, zoom, histogram_panels = (), (), None, ()
            pct = [] if mc is not None and not percentiles_drawn(sc, mc) else ["percentile"]
            error_kinds = ["covariance", "monte_carlo"] + pct + ["run"]  # the titles say what is drawn
            kinds = {f"errors/{q}": error_kinds for q, _, _ in QUANTITIES}
            kinds["errors/radial"] = ["covariance rms", "mean"] + pct + ["run"]
            kinds |= {f"alignment/phi_{a}": ["filter", "true", "run"] for a in "NED"}
            if mc is not None:
                zoom = _monte_carlo(rec, rr, sc, mc, shown)
                panels = _aided(rec, rr, mc, shown, availability or {})
                bias_panels = _biases(rec, rr, mc, shown)
                kinds |= {o: ["filter 3", "bias rms", "run"] for o, _ in bias_panels}
                if bands:
                    panels = _consistency(rec, rr, mc, bands, outside or {}) + panels
                kinds |= {o: ["nees", "band", "expected"] if o.startswith("consistency") else
                          ["innovation rms", "run"] if o.startswith("innovations") else ["signal"]
                          for o, _ in panels}
                kinds |= {f"errors/{q}": ["covariance", "filter"] + error_kinds[1:] for q in ("north", "east")
                          if f"sigma_{q}" in set(mc.envelopes["series"])}
                shaded = _outages(rec, rr, mc.t, availability or {},
                                  [f"errors/{q}" for q, _, _ in QUANTITIES] + [o for o, _ in bias_panels])
                kinds |= {o: kinds[o] + ["outage"] for o in shaded}
                if histograms:
                    histogram_panels = _histograms(rec, rr, histograms)
            if table is not None:
                kinds["turntable"] = _table(rec, rr, table)
            y_ranges = _error_ranges(cres, keep, mc, shown)
            if mc is not None:
                y_ranges |= _tab_ranges(mc, shown, [o for o, _ in panels if not o.startswith("consistency/")],
                                        [o for o, _ in bias_panels])
            half = _error_plane(rec, rr, cres, mc, t0, shown)
            _trms(rec, rr, cres.t[keep] - t0, {k: v[keep] for k, v in trms.items()})
            align_y = None
            if seq is not None:
                align_y = _alignment(rec, rr, seq, mc, shown, t0, align.coarse)
            rec.send_blueprint(blueprint(sc.navigate_s, t0, panels, zoom, half, align_y, kinds, bias_panels,
                                         sc.motion.moves, None if table is None else table[3],
                                         histogram_panels, y_ranges))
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
        f"seed {sc.analysis.seed}, scenario sha256 {sc.sha256()}, insbench {__version__}",
    ])


def _error_ranges(cres, keep, mc, shown):
    """{``errors/<q>``: its ``readable_range``} over what its panel draws: the covariance's
    3 sigma, the Monte-Carlo's mean +- 3 std and the shown runs (in the panel's unit; the
    radial error: the covariance's RMS, the mean and the runs)."""
    out = {}
    for q, _, scale in QUANTITIES:
        radial = q == "radial"
        drawn = [(1.0 if radial else 3.0) * cres.sigma[q][keep] / scale]
        if mc is not None:
            mean, std = mc.envelope(q, "mean") / scale, mc.envelope(q, "std") / scale
            drawn += [mean, mc.shown[q][:shown] / scale] + ([] if radial else [mean + 3 * std, mean - 3 * std])
        r = readable_range(drawn, nonnegative=radial, panels=3 if q in ("north", "east", "radial") else 5)
        if r is not None:
            out[f"errors/{q}"] = r
    return out


def _table(rec, rr, table):
    """``turntable``: the outer (and inner) angle [deg] (``write``'s ``table``); returns the
    kinds drawn."""
    t, A, B, _ = table
    kinds = ["table"] + ([] if B is None else ["table inner"])
    _series(rec, rr, "turntable", t, [A] + ([] if B is None else [B]),
            ["outer axis A [deg]"] + ([] if B is None else ["inner axis B [deg]"]), kinds)
    return kinds


def _tab_ranges(mc, shown, *columns):
    """{origin: ``readable_range``} of the innovation and bias panels of the tabs' columns
    (each a list of origins, its length the column's panel count)."""
    out = {}
    for column in columns:
        for o in column:
            if o.startswith(("innovations/", "biases/")):
                r = readable_range(_drawn(mc, o, shown), panels=len(column))
                if r is not None:
                    out[o] = r
    return out


def _drawn(mc, origin, shown):
    """What an innovation or bias panel draws, in its unit: the shown runs and its bands."""
    if origin.startswith("innovations/"):
        name = f"nu_{origin.split('/', 1)[1]}"
        return [mc.shown[name][:shown], mc.envelope(name, "rms")]
    block, axis = origin.split("/", 1)[1][:3], origin.split("/", 1)[1][4:]
    scale = BIAS_UNITS[block][1]
    return [mc.shown[f"bias_{block}_{axis}"][:shown] / scale,
            3 * mc.envelope(f"sigma_{block}_{axis}", "rms") / scale,
            3 * mc.envelope(f"bias_{block}_{axis}", "rms") / scale]


def logged_epochs(t, every):
    """Indices of the covariance epochs t (N,) [s] a recording logs: one per ``every`` seconds
    (the Monte-Carlo's own record interval, ``outputs.decimation_s``) and the last; a covariance
    at a 1 s step (a sea state) would otherwise be most of the file."""
    step = t[1] - t[0] if len(t) > 1 else every
    stride = max(1, int(round(every / step)))
    return np.unique(np.r_[np.arange(0, len(t), stride), len(t) - 1])


def _covariance(rec, rr, cres, keep, t0):
    """Each error's covariance bounds at the epochs ``keep``; the radial error, which cannot
    be negative, its RMS.  t0: the end of the alignment on ``cres.t``."""
    t = cres.t[keep] - t0
    for q, unit, scale in QUANTITIES:
        s = cres.sigma[q][keep] / scale
        if q == "radial":
            _series(rec, rr, f"errors/{q}/covariance", t, [s], [f"RMS radial (covariance) [{unit}]"],
                    ["covariance"])
            continue
        _series(rec, rr, f"errors/{q}/covariance", t, [s, -s, 3 * s, -3 * s],
                [f"+1 sigma (covariance) [{unit}]", "-1 sigma (covariance)", "+3 sigma (covariance)",
                 "-3 sigma (covariance)"], ["covariance", "covariance", "covariance 3", "covariance 3"])


def percentiles_drawn(sc, mc):
    """The scenario's percentiles the recording draws: none where the summary kept every run
    to be drawn (a small study, ``runs.summary.shown_runs``: a percentile of a few runs is one
    of the runs again, in another colour)."""
    return sc.analysis.percentiles if len(mc.shown["north"]) < mc.n else []


def _monte_carlo(rec, rr, sc, mc, shown):
    """The shown runs and the Monte-Carlo statistics of each error; the radial error's
    mean and percentiles (no mean - 3 std below zero; ``percentiles_drawn``); the map.
    Returns the map's zoom."""
    t = mc.t
    pct = percentiles_drawn(sc, mc)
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
    truth = np.degrees(np.column_stack([mc.truth_lat, mc.truth_lon]))
    lat, lon = mc.shown["lat"][:shown], mc.shown["lon"][:shown]
    for i in range(len(lat)):  # first, so the truth is drawn over them
        rec.log(f"map/runs/{i}", rr.GeoLineStrings(lat_lon=[np.degrees(np.column_stack([lat[i], lon[i]]))],
                                                   colors=[STYLE["run"][0][:3] + [200]], radii=rr.Radius.ui_points(1.0)),
                static=True)
    rec.log("map/truth", rr.GeoLineStrings(lat_lon=[truth], colors=[STYLE["truth"][0]],
                                           radii=rr.Radius.ui_points(STYLE["truth"][1])), static=True)
    rr.send_columns("map/ship", indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                    columns=rr.GeoPoints.columns(positions=truth), recording=rec)
    rec.log("map/ship", rr.GeoPoints.from_fields(colors=[STYLE["truth"][0]], radii=rr.Radius.ui_points(5.0)),
            static=True)
    return map_zoom(np.concatenate([mc.truth_lat, np.ravel(lat)]), np.concatenate([mc.truth_lon, np.ravel(lon)]))


def _error_plane(rec, rr, cres, mc, t0, shown):
    """Every ``PLANE_EVERY_S`` of the navigation: the covariance's 1 and 3 sigma ellipses and
    the shown runs' horizontal errors, as (east, -north) [m].  Returns the half-width that
    holds the largest 3 sigma ellipse and every shown run."""
    t = cres.t - t0
    every = max(PLANE_EVERY_S, t[1] - t[0] if len(t) > 1 else PLANE_EVERY_S)
    at = np.unique(np.r_[np.arange(0.0, t[-1], every), t[-1]])
    k = np.clip(np.searchsorted(t, at - 1e-6), 0, len(t) - 1)
    strips = [[ellipse(cres.P_ne[i], 1.0), ellipse(cres.P_ne[i], 3.0)] for i in k]
    rr.send_columns("error_plane/covariance", indexes=[rr.TimeColumn(TIMELINE, duration=t[k])],
                    columns=rr.LineStrips2D.columns(strips=[x for pair in strips for x in pair])
                    .partition([2] * len(k)), recording=rec)
    c1, c3 = STYLE["covariance"], STYLE["covariance 3"]
    rec.log("error_plane/covariance", rr.LineStrips2D.from_fields(
        colors=[c1[0], c3[0]], radii=[rr.Radius.ui_points(c1[1]), rr.Radius.ui_points(c3[1])]), static=True)
    half = 3.0 * float(np.sqrt(np.max(np.linalg.eigvalsh(cres.P_ne[k, :2, :2]))))
    if mc is not None:
        j = np.clip(np.searchsorted(mc.t, t[k] - 1e-6), 0, len(mc.t) - 1)
        n, e = mc.shown["north"][:shown][:, j], mc.shown["east"][:shown][:, j]
        pts = np.stack([e.T, -n.T], axis=-1)  # (epochs, runs, 2)
        rr.send_columns("error_plane/runs", indexes=[rr.TimeColumn(TIMELINE, duration=mc.t[j])],
                        columns=rr.Points2D.columns(positions=pts.reshape(-1, 2)).partition([n.shape[0]] * len(j)),
                        recording=rec)
        rec.log("error_plane/runs", rr.Points2D.from_fields(colors=[[90, 90, 90, 255]],
                                                            radii=rr.Radius.ui_points(4.0)), static=True)
        half = max(half, float(np.max(np.abs(pts), initial=0.0)))
    half = 1.1 * max(half, 1.0)
    bar = scale_bar(half)  # a round length, bottom left (y down)
    rec.log("error_plane/scale", rr.LineStrips2D([[[-0.95 * half, 0.8 * half], [-0.95 * half + bar, 0.8 * half]]],
                                                 colors=[STYLE["truth"][0]], radii=rr.Radius.ui_points(2.0),
                                                 labels=[f"{bar:g} m"]), static=True)
    # zero error: the cross through the origin; north up (y down, so north is -y), east right
    grey, w = STYLE["axis"]
    rec.log("error_plane/axes", rr.LineStrips2D([[[-half, 0.0], [half, 0.0]], [[0.0, -half], [0.0, half]]],
                                                colors=[grey], radii=rr.Radius.ui_points(w)), static=True)
    rec.log("error_plane/compass", rr.Arrows2D(origins=[[0.6 * half, -0.6 * half]] * 2,
                                               vectors=[[0.0, -0.25 * half], [0.25 * half, 0.0]],
                                               labels=["north", "east"], colors=[STYLE["truth"][0]],
                                               radii=rr.Radius.ui_points(1.5)), static=True)
    return half


def _outages(rec, rr, t, availability, origins):
    """On each panel of ``origins``: a bar along zero (``/outage``, ``STYLE["outage"]``) over
    each aid's outages (``availability``: aid -> (n,) 1/0 on ``t``), a gap where it measures.
    Returns the origins shaded (none without an outage)."""
    out = np.any([up == 0 for up in availability.values()], axis=0) if availability else None
    if out is None or not out.any():
        return []
    names = [a for a, up in availability.items() if (up == 0).any()]
    out[1:] |= out[:-1]  # on to the first record after each outage: the bar ends where it ends
    bar = np.where(out, 0.0, np.nan)
    for origin in origins:
        _series(rec, rr, f"{origin}/outage", t, [bar], [f"outage of {', '.join(names)}"], ["outage"])
    return list(origins)


def _histograms(rec, rr, histograms):
    """``nis/<aid>``: the NIS over every run and record as a density (narrow dark bars) with
    the chi-square density of its dof over the same bins (``/chi2``, wide pale bars).  Returns
    the panels, (origin, title) each."""
    panels = []
    for name, (centres, observed, expected, width, count, beyond, dof) in histograms.items():
        aid = name[4:]
        rec.log(f"nis/{aid}", rr.BarChart(observed, abscissa=centres, widths=np.full(len(centres), 0.4 * width),
                                          color=STYLE["histogram"][0]), static=True)
        rec.log(f"nis/{aid}/chi2", rr.BarChart(expected, abscissa=centres, widths=np.full(len(centres), width),
                                               color=STYLE["density"][0]), static=True)
        panels.append((f"nis/{aid}", f"NIS {aid}, density · dark: {count} values, runs x records "
                       f"({100 * beyond:.1f} % beyond the last bin) · pale blue: chi-square, {dof} dof"))
    return tuple(panels)


def scale_bar(half):
    """A round length (1, 2 or 5 x 10^k) [m] of about a quarter of the half-width ``half``."""
    x = 0.25 * half
    k = 10.0 ** np.floor(np.log10(x))
    return float(max(m * k for m in (1.0, 2.0, 5.0) if m * k <= x))


def _aided(rec, rr, mc, shown, availability):
    """The filter's sigma beside the errors, the innovations, the aids' availability; returns
    their panels, (origin, title) each."""
    t = mc.t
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


#: an estimated bias block's unit on its panels and the SI value of one (``_biases``)
BIAS_UNITS = {"b_g": ("deg/h", u.DPH), "b_a": ("µg", u.UG)}


def _biases(rec, rr, mc, shown):
    """``biases/<block>_<axis>``: each estimated bias's estimate minus the truth (the series
    ``bias_<block>_<axis>`` of an aided study) for the shown runs, with the filter's own
    +-3 sigma (RMS over runs, ``/filter``) and +-3 RMS of the runs' errors (``/monte_carlo``):
    an honest filter's two bands agree.  Returns the panels, (origin, title) each."""
    t = mc.t
    panels = []
    for name in mc.shown:
        if not name.startswith("bias_"):
            continue
        block, axis = name[5:8], name[9:]
        unit, scale = BIAS_UNITS[block]
        x = mc.shown[name]
        k = min(shown, len(x))
        _series(rec, rr, f"biases/{block}_{axis}", t, [r / scale for r in x[:k]],
                [f"run {i} [{unit}]" for i in range(k)], ["run"] * k)
        s = 3 * mc.envelope(f"sigma_{block}_{axis}", "rms") / scale
        _series(rec, rr, f"biases/{block}_{axis}/filter", t, [s, -s],
                [f"+3 sigma, the filter's own (RMS over runs) [{unit}]", "-3 sigma"], ["filter", "filter"])
        m = 3 * mc.envelope(name, "rms") / scale
        _series(rec, rr, f"biases/{block}_{axis}/monte_carlo", t, [m, -m],
                [f"+3 RMS over {mc.n} runs [{unit}]", "-3 RMS"], ["monte_carlo", "monte_carlo"])
        panels.append((f"biases/{block}_{axis}", f"{block} {axis}: estimate - truth [{unit}]"))
    return tuple(panels)


def _consistency(rec, rr, mc, bands, outside):
    """``consistency/<series>``: the ANEES / ANIS (mean over runs) with its per-epoch band and
    its expected value (the dof); the share of epochs outside the band (``outside``, where
    given) in the band's name and the panel's title."""
    t = mc.t
    said = {n: "" if n not in outside else f" ({100 * outside[n]:.0f} % of epochs outside)" for n in bands}
    for name, (lo, hi, dof) in bands.items():
        x = mc.envelope(name, "mean")
        _series(rec, rr, f"consistency/{name}", t, [x, 0 * x + lo, 0 * x + hi, 0 * x + dof],
                [f"mean over {mc.n} runs (dof {dof})", f"99 % band, low{said[name]}", "99 % band, high",
                 f"expected: {dof}"], ["monte_carlo", "band", "band", "expected"])
    return tuple((f"consistency/{n}", n.replace("nees_", "ANEES ").replace("nis_", "ANIS ") + said[n])
                 for n in bands)


def _trms(rec, rr, t, curves):
    names = list(curves)
    kinds = {"covariance": "covariance", "Monte-Carlo": "monte_carlo"}
    _series(rec, rr, "trms", t, [curves[k] / u.NMI for k in names], [f"{k} [nmi]" for k in names],
            [kinds.get(k, "index") for k in names])


def _alignment(rec, rr, seq, mc, shown, t0, coarse):
    """The fine alignment's attitude errors [µrad]: the shown runs, the filter's own +-1
    sigma and the true error's +-1 sigma (the closed-loop covariance; the runs scatter by
    it, and it differs from the filter's where the filter leaves errors out).  Returns each
    axis' vertical range (low, high) [µrad]: what the runs and 3 true sigmas reach after the
    first quarter of the fine alignment."""
    sig, true = seq.attitude_sigma / u.URAD, seq.true_attitude_sigma / u.URAD
    phi = None if mc is None else mc.shown["align_phi"][:shown] / u.URAD
    ta = None if mc is None else mc.align_t
    late = seq.t >= coarse + 0.25 * (t0 - coarse)
    ranges = {}
    for i, a in enumerate("NED"):
        _series(rec, rr, f"alignment/phi_{a}/filter", seq.t - t0, [sig[:, i], -sig[:, i]],
                ["+1 sigma, the filter's own [µrad]", "-1 sigma, the filter's own"], ["filter", "filter"])
        _series(rec, rr, f"alignment/phi_{a}/true", seq.t - t0, [true[:, i], -true[:, i]],
                ["+1 sigma of the true error (closed-loop covariance) [µrad]", "-1 sigma of the true error"],
                ["true", "true"])
        reach = 3.0 * float(np.max(np.r_[true[late, i], sig[late, i]], initial=0.0))
        if phi is not None:
            _series(rec, rr, f"alignment/phi_{a}", ta - t0, list(phi[:, :, i]),
                    [f"run {k} [µrad]" for k in range(len(phi))], ["run"] * len(phi))
            reach = max(reach, float(np.max(np.abs(phi[:, ta >= coarse + 0.25 * (t0 - coarse), i]), initial=0.0)))
        ranges[a] = (-1.15 * reach, 1.15 * reach) if reach > 0 else None
    return ranges


#: the filters' colours in an overlay (``write_overlay``), in the order given: none is the
#: covariance's blue
PALETTE = ([214, 39, 40, 255], [44, 160, 44, 255], [148, 103, 189, 255], [255, 127, 14, 255],
           [140, 86, 75, 255], [227, 119, 194, 255], [23, 190, 207, 255], [127, 127, 127, 255])


def write_overlay(path, recording_id, text, panels, tabs=()):
    """A recording of several studies drawn over each other (``studies.compare``): a text
    document ``verdict`` (Markdown ``text``) first, then time-series panels; it draws what it
    is handed.

    panels: list of dicts, ``origin``, ``title``, ``span`` (a, b) [s] of the time axis,
    ``series``: [(name, colour, width, t [s after the alignment], values)] (a colour from
    ``PALETTE``, or a ``STYLE`` kind's);
    each series is its own entity ``<origin>/<k>`` (their times differ).  The first three
    panels go in the middle column, the rest in tabs (``tabs``: (tab name, [origins])).
    Written to a temporary name and renamed (as ``write``)."""
    import rerun as rr
    import rerun.blueprint as rrb
    rr.set_strict_mode(True)

    def write(tmp):
        rec = rr.RecordingStream("insbench", recording_id=recording_id, send_properties=False)
        try:
            rec.save(str(tmp))
            rec.log("verdict", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
            for p in panels:
                for k, (name, colour, width, t, values) in enumerate(p["series"]):
                    entity = f"{p['origin']}/{k}"
                    rec.log(entity, rr.SeriesLines(names=[name], colors=[colour], widths=[width]), static=True)
                    rr.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, float))],
                                    columns=rr.Scalars.columns(scalars=np.asarray(values, float)), recording=rec)

            def view(p):
                return rrb.TimeSeriesView(origin=p["origin"], name=p["title"], time_ranges=_whole(),
                                          axis_x=_time_axis(*p["span"]),
                                          plot_legend=rrb.PlotLegend(corner="LeftTop"))
            by_origin = {p["origin"]: p for p in panels}
            main = [p for p in panels if not any(p["origin"] in o for _, o in tabs)]
            rec.send_blueprint(rrb.Blueprint(
                rrb.Horizontal(rrb.TextDocumentView(origin="verdict", name="verdict"),
                               rrb.Vertical(*[view(p) for p in main]),
                               rrb.Tabs(*[rrb.Vertical(*[view(by_origin[o]) for o in origins], name=name)
                                          for name, origins in tabs if origins]),
                               column_shares=[2, 4, 2]),
                rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
                rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed")))
            rec.flush()
        finally:
            with contextlib.suppress(Exception):
                rec.disconnect()
    write_atomic(Path(path), write)
    return Path(path)
