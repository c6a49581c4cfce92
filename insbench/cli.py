"""Command line: parses arguments and calls the library; nothing else."""

import argparse
from contextlib import contextmanager
import json
import sys

import numpy as np

from insbench import __version__
from insbench.earth import MAX_LAT_DEG
from insbench.errors import InsbenchError, NumericalFailure, UserError


def _say(message):
    """Write one line to stderr, whatever the message holds: control characters (a newline
    in a file name, say) are escaped."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(message))
    sys.stderr.write(text + "\n")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2, no usage dump
        _say(f"{self.prog}: error: {message}")  # (the sub-command's: "insbench run")
        sys.exit(2)


@contextmanager
def _at(where, kind=InsbenchError):
    """Errors of ``kind`` raised in the block, said with where they came from (an option, a
    file's field: ``--reports: ...``)."""
    try:
        yield
    except kind as e:
        raise e.where(where) from None


@contextmanager
def _user_values():
    """A ValueError of the library's arithmetic on the user's numbers (a target the closed
    form cannot meet, a duration that is no whole number of steps) is the user's: a UserError."""
    try:
        yield
    except InsbenchError:
        raise
    except ValueError as e:
        raise UserError(str(e)) from None


def _numbers(text, flag, what):
    """Comma-separated numbers of option ``flag``, or a UserError naming it."""
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"{flag}: expected {what} separated by commas, got {text!r}") from None


class _Spelling(argparse.Action):
    """An option with an old spelling kept: the old one does what the new one does, with a
    one-line warning naming the new (``option_strings[0]`` is the new)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if option_string != self.option_strings[0]:
            _say(f"warning: {option_string} is the old name of {self.option_strings[0]}; "
                 f"use {self.option_strings[0]}")
        setattr(namespace, self.dest, values)


def _number(kind, ok, expected):
    """argparse type: a finite number of ``kind`` for which ``ok(x)`` holds."""
    def conv(text):
        try:
            x = kind(text)
        except ValueError:
            x = None
        if x is None or not np.isfinite(x) or not ok(x):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return x
    return conv


def _positive(kind):
    return _number(kind, lambda x: x > 0, "a positive number")


_nonnegative = _number(float, lambda x: x >= 0, "a number >= 0")


def _workers(text):
    from insbench.scenario.fields import MAX_WORKERS
    return _number(int, lambda x: 1 <= x <= MAX_WORKERS, f"a whole number in 1..{MAX_WORKERS}")(text)
_nonnegative_int = _number(int, lambda x: 0 <= x <= 100_000, "a whole number in 0..100000")


def _seed(text):
    from insbench.scenario.fields import MAX_SEED
    try:
        x = int(text)
    except ValueError:
        x = -1
    if not 0 <= x <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a whole number in 0..{MAX_SEED}, got {text!r}")
    return x


def _latitude(text):
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a latitude in degrees, got {text!r}")
    if not abs(x) <= MAX_LAT_DEG:
        raise argparse.ArgumentTypeError(
            f"expected a latitude within +-{MAX_LAT_DEG} deg (NED mechanization), got {text!r}")
    return x


def _one_of(names, what):
    """argparse type: one of ``names()`` (called only when the option is given, so that
    commands that do not use it do not import the modules behind it)."""
    def conv(text):
        choices = sorted(names())
        if text not in choices:
            raise argparse.ArgumentTypeError(f"expected {what}: {', '.join(choices)}; got {text!r}")
        return text
    return conv


def _motion_names():
    from insbench.truth.motions import table4_motions
    return table4_motions()


def _method_names():
    from insbench.analysis.index import METHODS
    return METHODS


_motion = _one_of(_motion_names, "a Table 4 manoeuvre")
_method = _one_of(_method_names, "a method")
_MOTION_HELP = "a Table 4 manoeuvre (default stationary; a wrong name lists them)"


def drift(args):
    """24 h perfect-sensor run: how much the integrator itself drifts (a Table 4 motion, or a
    scenario's own truth)."""
    _options(args)
    from insbench.studies.drift import perfect_sensor_drift, scenario_drift
    from insbench.runs.progress import step
    if args.scenario is not None:
        sc = _load(args.scenario, args.allow_large)
        with step(f"perfect-sensor run of {sc.name}"):
            res = scenario_drift(sc)
    else:
        with step(f"perfect-sensor run, {args.motion}"):
            res = perfect_sensor_drift(args.motion, args.lat_deg, args.hours, args.rate_hz)
    if args.json:
        print(json.dumps(res))
    else:
        print(f"perfect sensors, {res['motion']}, {res['lat_deg']:g} deg N, {res['hours']:g} h "
              f"at {res['rate_hz']:g} Hz ({res['samples']:.3g} samples)")
        print(f"  max horizontal position error  {res['max_horizontal_error_m']:.3e} m")
        print(f"  final horizontal position error {res['final_horizontal_error_m']:.3e} m")
        print(f"  max attitude error             {res['max_attitude_error_rad']:.3e} rad")
        print(f"  max velocity error             {res['max_velocity_error_mps']:.3e} m/s")
        print(f"  wall time {res['wall_s']:.2f} s")
    return 0


def _scenario_or_options(p, names):
    """The options ``names`` of sub-command ``p`` are what a SCENARIO says when one is given:
    their defaults move to ``_fallback`` (filled in by ``_options``), so that one given beside
    a scenario is seen and refused rather than silently ignored."""
    fallback = {}
    for a in p._actions:
        if a.dest in names:
            fallback[a.dest], a.default = a.default, None
    p.set_defaults(_fallback=fallback)


def _options(args):
    """Refuse (UserError) an option the scenario gives when given beside it; else fill in
    the defaults of those not given."""
    given = [k for k in args._fallback if getattr(args, k) is not None]
    if args.scenario is not None and given:
        flag = "--" + given[0].replace("_", "-")
        raise UserError(f"{flag}: the scenario {args.scenario} gives it; drop {flag} (or the scenario)")
    for k, v in args._fallback.items():
        if getattr(args, k) is None:
            setattr(args, k, v)


def _print_table(title, rows):
    print(title)
    width = max(len(r[0]) for r in rows)
    for r in rows:
        print(f"  {r[0]:<{width}}  " + "  ".join(r[1:]))


def index(args):
    """The paper's closed-form TRMS indices (corrected, and as printed where they differ)."""
    from insbench import units as u
    from insbench.analysis import index as closed_forms
    from insbench.sensors.imu_errors import ImuSpec
    spec_ = ImuSpec.from_field_units(gyro_bias_dph=args.gyro_bias_dph, arw_dpsh=args.arw_dpsh,
                                     accel_bias_ug=args.accel_bias_ug)
    res = closed_forms.indices(spec_, args.lat_deg * u.DEG, args.hours * u.HOUR)
    if args.json:
        print(json.dumps(res))
        return 0
    rows = []
    for key in ("eq48", "eq51", "eq58", "eq48_rss_eq58", "eq51_rss_eq58"):
        nmi = res[f"{key}_nmi"]
        printed = res.get(f"{key}_nmi_as_printed")
        note = "" if printed is None else f"(as printed: {printed:.4f} nmi)"
        rows.append((key, f"{nmi * u.NMI:9.1f} m", f"{nmi:7.4f} nmi", note))
    _print_table(f"TRMS indices at T = {args.hours:g} h, L = {args.lat_deg:g} deg, gyro bias "
                 f"{args.gyro_bias_dph:g} deg/h, ARW {args.arw_dpsh:g} deg/sqrt(h), accel bias "
                 f"{args.accel_bias_ug:g} ug", rows)
    return 0


def spec(args):
    """The spec that meets a TRMS target: on a scenario by its covariance (``studies.spec``), or
    without one by the section-4 closed forms (gyro bias = random walk)."""
    _options(args)
    if args.scenario is not None:
        return _scenario_spec(args)
    from insbench import units as u
    from insbench.analysis import index as closed_forms
    if args.solve or args.ratio or args.alignment:
        raise UserError("--solve, --ratio and --alignment need a SCENARIO (the closed form "
                        "solves the gyro bias = random walk)")
    lat, accel = args.lat_deg, args.accel_bias_ug
    with _user_values():
        g, _ = closed_forms.solve_spec(args.target_nmi * u.NMI, accel * u.UG,
                                       lat * u.DEG, args.hours * u.HOUR, args.method)
    x = g / u.DPH
    res = {"gyro_bias_dph": x, "arw_dpsh": x, "method": args.method,
           "gyro_bias_dph_paper_rounding": round(round(x / 5e-5) * 5e-5, 5)}
    if args.json:
        print(json.dumps(res))
    else:
        print(f"for {args.target_nmi:g} nmi TRMS in {args.hours:g} h at {lat:g} deg with "
              f"{accel:g} ug accelerometer bias (method {args.method}):")
        print(f"  gyro bias {x:.6f} deg/h and random walk {x:.6f} deg/sqrt(h)"
              f"  (paper's rounding, to 0.00005: {res['gyro_bias_dph_paper_rounding']:.5f})")
    return 0


def _scenario_spec(args):
    from insbench import units as u
    from insbench.studies import spec as spec_solver
    sc = _load(args.scenario, allow_large=True)
    keys = (args.solve or "gyro_bias_dph,arw_dpsh").split(",")
    ratios = None if args.ratio is None else _numbers(args.ratio, "--ratio", "numbers")
    alignment = args.alignment or "filter"
    with _at(args.scenario), _at("the covariance of a trial spec", NumericalFailure), _user_values():
        res = spec_solver.solve(sc, args.target_nmi * u.NMI, args.hours, keys, ratios, alignment)
    doc = {**res["values"], "scenario": sc.name, "target_nmi": args.target_nmi,
           "hours": args.hours, "align": alignment, "trms_nmi": res["trms_nmi"],
           "covariance_runs": res["runs"]}
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"{sc.name}: for {args.target_nmi:g} nmi TRMS in {args.hours:g} h (alignment "
              f"{doc['align']}, the other error terms as the scenario gives them):")
        for key, value in res["values"].items():
            print(f"  {key} = {value:.6g}")
        print(f"  (TRMS {res['trms_nmi']:.5f} nmi, {res['runs']} covariance runs)")
    return 0


def scan(args):
    """Sensitivity to each source group, latitude and duration scans of a scenario."""
    from insbench.studies import budget as budgets, scan as scans
    from insbench.runs.storage import check_output_dir
    sc = _load(args.scenario, allow_large=True)
    out = scans.out_dir(sc, args.out)
    lats = _numbers(args.latitudes, "--latitudes", "numbers [deg]")
    if not all(abs(x) <= MAX_LAT_DEG for x in lats):
        raise UserError(f"--latitudes: expected latitudes between -{MAX_LAT_DEG:g} and "
                        f"{MAX_LAT_DEG:g} deg")
    with _at("--out" if args.out else f"{args.scenario}: name"):  # (default results/<name>/scan)
        check_output_dir(str(out))
    with _at(args.scenario):
        b = budgets.scenario_budget(sc)
        doc = budgets.document(sc, b, args.at_hours)
        doc_scan = scans.run(sc, doc, lats, args.workers, out)
    if args.json:
        print(json.dumps(doc_scan))
    else:
        print(f"{sc.name}: TRMS over [0, {doc['hours']:g} h] {doc['total_trms_nmi']:.4f} nmi; "
              f"scans in {out}/ (sensitivity.png, latitude.png, duration.png, scan.json)")
        for lat, t in zip(doc_scan["latitude"]["lat_deg"], doc_scan["latitude"]["trms_nmi"]):
            print(f"  latitude {lat:6.1f} deg: {t:.4f} nmi")
    return 0


def _budget_report(args, name, compute, markdown):
    """A budget report of several scenarios: REPORTS/name written from ``markdown(items)``
    of ``items = compute()``, the folder checked first.  Returns (path, items)."""
    from pathlib import Path
    from insbench.atomic import write_atomic
    from insbench.runs.storage import check_output_dir
    with _at("--reports"):
        check_output_dir(args.reports)
    items = compute()
    path = Path(args.reports) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda p: p.write_text(markdown(items)))
    return path, items


def _rotation_budget(args):
    from insbench.studies import budget as budgets
    from insbench.runs.progress import step

    mc = {}

    def compute():
        with step("budgets of scenarios/rotation, with and without the table"):
            items = budgets.rotation_budgets(args.at_hours)
        if args.runs:
            mc.update(budgets.rotation_monte_carlo(args.runs, args.results, args.workers, args.force))
        return items
    path, items = _budget_report(args, "rotation.md", compute,
                                 lambda items: budgets.rotation_markdown(items, mc=mc or None))
    if args.json:
        print(json.dumps([{"scenario": n, "with": a, "without": b} for n, a, b in items]))
    else:
        for n, a, b in items:
            extra = (f"; Monte-Carlo {mc[n]['monte_carlo']:.4f} +- {mc[n]['monte_carlo_stderr']:.4f}"
                     if mc else "")
            print(f"{n:<32} TRMS {b['total_trms_nmi']:.4f} -> {a['total_trms_nmi']:.4f} nmi{extra}")
        print(f"written: {path}")
    return 0


def _gravity_budget(args):
    from insbench.studies import budget as budgets
    from insbench.runs.progress import step

    def compute():
        with step("budgets and gyro specs of scenarios/gravity, with and without the field"):
            return budgets.gravity_rows()
    path, rows = _budget_report(args, "gravity.md", compute, budgets.gravity_markdown)
    if args.json:
        print(json.dumps([{k: r[k] for k in ("name", "hours", "gravity_share", "gyro_on", "gyro_off")}
                          | {"with": r["on"]["total_trms_nmi"], "without": r["off"]["total_trms_nmi"]}
                          for r in rows]))
    else:
        for r in rows:
            print(f"{r['name']:<40} TRMS {r['off']['total_trms_nmi']:.4f} -> {r['on']['total_trms_nmi']:.4f} "
                  f"nmi; field {100 * r['gravity_share']:.1f} % of TRMS^2")
        print(f"written: {path}")
    return 0


def _table4_budget(args):
    from insbench.studies import budget as budgets
    path, docs = _budget_report(args, "table4_budget.md", lambda: budgets.table4_budgets(args.at_hours),
                                budgets.table4_markdown)
    budgets.table4_figure(path.with_name("table4_budget.png"), docs)
    if args.json:
        print(json.dumps([{"row": r, "errors": w, **d} for r, w, d in docs]))
    else:
        for r, w, d in docs:
            top = d["sources"][0]
            print(f"row {r} {w:<8} TRMS {d['total_trms_nmi']:.4f} nmi; largest: {top['name']} "
                  f"({100 * top['share']:.1f} %)")
        print(f"written: {path}")
    return 0


def budget(args):
    """The error budget of a scenario: each source's share of the TRMS and of the position error."""
    from pathlib import Path
    from insbench.studies import budget as budgets
    if args.table4 + args.rotation + args.gravity + (args.scenario is not None) != 1:
        raise UserError("expected a SCENARIO, --table4, --rotation or --gravity (one of them)")
    if args.runs and not args.rotation:
        raise UserError("--runs: only with --rotation (a budget is the covariance's)")
    if args.table4:
        return _table4_budget(args)
    if args.rotation:
        return _rotation_budget(args)
    if args.gravity:
        return _gravity_budget(args)
    sc = _load(args.scenario, allow_large=True)
    if args.out:  # before the work: a folder that cannot take the budget is refused at once
        from insbench.runs.storage import check_output_dir
        with _at("--out"):
            check_output_dir(args.out)
    with _at(args.scenario):
        b = budgets.scenario_budget(sc, args.alignment)
        doc = budgets.document(sc, b, args.at_hours)
    if args.out:
        with _at("--out"):
            budgets.write(Path(args.out), doc)
    print(json.dumps(doc) if args.json else budgets.table(doc))
    return 0


def covariance(args):
    """Covariance TRMS of a Table 4 motion with the given sensor specs, or of a scenario."""
    _options(args)
    from insbench import units as u
    from insbench.runs.progress import step
    from insbench.studies import study
    from insbench.sensors.imu_errors import ImuSpec
    if args.scenario is not None:
        sc = _load(args.scenario, args.allow_large)
        if args.out:  # before the work: a folder that cannot take the table is refused at once
            from insbench.runs.storage import check_output_dir
            with _at("--out"):
                check_output_dir(args.out)
        with step(f"covariance analysis of {sc.name}"):
            out, cres = study.scenario_covariance(sc)
        if args.out:
            from pathlib import Path
            Path(args.out).mkdir(parents=True, exist_ok=True)
            study.write_covariance(Path(args.out), sc, cres)
            out["outputs"] = {"covariance": str(Path(args.out) / "covariance.parquet")}
        title = (f"covariance analysis, {sc.name}, {out['hours']:g} h, {out['states']} states, "
                 f"after its {sc.alignment.duration_h:g} h alignment")
    else:
        if args.out:
            raise UserError("--out: needs a SCENARIO (the table is a scenario's)")
        spec_ = ImuSpec.from_field_units(gyro_bias_dph=args.gyro_bias_dph, arw_dpsh=args.arw_dpsh,
                                         accel_bias_ug=args.accel_bias_ug, vrw_ug_rthz=args.vrw_ug_rthz)
        with _user_values():
            out = study.motion_covariance(args.motion, args.lat_deg * u.DEG, spec_, args.hours * u.HOUR,
                                          args.step_s, args.alignment, args.align_hours * u.HOUR)
        title = (f"covariance analysis, {args.motion}, {args.hours:g} h, {out['states']} states, "
                 f"alignment errors: {args.alignment}")
    trms = out["trms_m"]
    if args.json:
        print(json.dumps(out))
        return 0
    rows = [("TRMS", f"{trms:9.1f} m", f"{trms / u.NMI:7.4f} nmi")]
    if "index_nmi" in out:
        rows.append((f"index {out['index']}", f"{out['index_nmi'] * u.NMI:9.1f} m",
                     f"{out['index_nmi']:7.4f} nmi"))
    rows += [("sigma north at end", f"{out['sigma_north_end_m']:9.1f} m"),
             ("sigma east at end", f"{out['sigma_east_end_m']:9.1f} m"),
             ("CEP50 at end", f"{out['cep50_end_m']:9.1f} m"),
             ("95 % radial bound at end", f"{out['radial_95_end_m']:9.1f} m")]
    _print_table(title, rows)
    if out.get("outputs"):
        print(f"  written {out['outputs']['covariance']}")
    return 0


def _load(path, allow_large=False, runs=None, workers=None):
    """The scenario in ``path`` (``runs`` overriding its analysis.runs), checked against the
    cost limits unless ``allow_large``; a bad one raises ScenarioError (a UserError)."""
    from insbench.runs.cost import check_cost
    from insbench.scenario import load
    sc = load(path)
    if runs is not None:
        sc = sc.with_analysis(runs=runs)
    if not allow_large:
        check_cost(sc, path, workers)
    return sc


def _ready(sc, path, out=None, cluster="processes", scheduler_option=False, mc=True):
    """What ``run`` checks before any work, each named by where it came from: where the
    results go (``study.results_dir``: --out, outputs.dir or results/<name>) can be written,
    and a dask scheduler answers (with a Monte-Carlo).  Returns (results folder, cluster);
    writes nothing."""
    from insbench.studies import study
    from insbench.runs.montecarlo import check_scheduler
    from insbench.runs.storage import check_output_dir
    out, out_from = study.results_dir(sc, path, out)
    cluster = study.cluster_for(sc, cluster)
    with _at(out_from):
        check_output_dir(out)
    if mc and cluster not in ("processes", "local"):
        with _at("--scheduler" if scheduler_option else f"{path}: analysis.scheduler"):
            check_scheduler(cluster)
    return out, cluster


def validate(args):
    """Check scenario files as ``run`` would before any work (the file, its cost, its filter,
    where its results go, its scheduler); one line per file (each bad one said, then exit 2)."""
    bad = 0
    for f in args.files:
        try:
            sc = _with_filter(_load(f, args.allow_large), None, f"{f}: filter.type")
            _ready(sc, f, mc=sc.analysis.runs > 0)
            print(f"{f}: ok ({sc.name}, sha256 {sc.sha256()})")
        except UserError as e:
            _say(f"insbench validate: error: {e}")
            bad += 1
    return 2 if bad else 0


#: the first bytes of a Rerun recording file (.rrd)
RRD_MAGIC = b"RRF2"


def view(args):
    """Open FILE.rrd in the viewer where a display exists; otherwise say how, exit 2."""
    import os
    import shutil
    import subprocess
    from pathlib import Path
    if not Path(args.file).is_file():
        raise UserError(f"{args.file}: no such recording")
    with open(args.file, "rb") as f:
        magic = f.read(4)
    if magic != RRD_MAGIC:
        raise UserError(f"{args.file}: not a Rerun recording (.rrd; it starts with {magic!r}, "
                        f"a recording with {RRD_MAGIC!r})")
    viewer = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return subprocess.call([viewer, args.file])
    # nothing was opened: a refusal (exit 2), so that a script can tell, with how to see it
    raise UserError(f"{args.file}: no display here (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                    f"open it with `rerun {args.file}` on a machine with a display, or serve it "
                    f"with `rerun {args.file} --web-viewer --bind 127.0.0.1` and open the printed "
                    f"address in a browser (map tiles need a network)")


def schema(args):
    from insbench.scenario import json_schema
    print(json.dumps(json_schema(), indent=1))
    return 0


def _mc_ready(args, outs):
    """What a Monte-Carlo command checks before any work: each results folder of ``outs``,
    [(folder, where it came from)], can be written, and the ``--scheduler`` answers."""
    from insbench.runs.montecarlo import check_scheduler
    from insbench.runs.storage import check_output_dir
    for out, where in outs:
        with _at(where):
            check_output_dir(out)
    if args.scheduler:
        with _at("--scheduler"):
            check_scheduler(args.scheduler)


def _cluster(args):
    return args.scheduler or ("local" if args.cluster == "local" else "processes")


def _with_filter(sc, name, where, option="--filter"):
    """The scenario with its filter replaced by ``name`` (given with ``option``), and
    checked: the filter resolves to a class (``runs.filter_choice``); else a UserError said
    at ``where`` (the scenario's field), or at ``option`` for a name the user gave."""
    from insbench.runs.filter_choice import factory
    if name is not None:
        from pydantic import ValidationError
        from insbench.scenario.schema import FILTER_CHOICES, FilterSection
        try:
            section = FilterSection(**{**(sc.filter.model_dump() if sc.filter else {}), "type": name})
        except ValidationError:
            raise UserError(f"{option}: {name!r}: expected {FILTER_CHOICES}") from None
        sc = sc.model_copy(update={"filter": section})
        where = option
    with _at(where):
        factory(sc.filter_name)
    return sc


#: below this many runs a Monte-Carlo's standard error is not printed (it is itself too
#: uncertain: with n runs its relative uncertainty is about 1 / sqrt(2 (n - 1)), 24 % at 10)
MIN_RUNS_FOR_STDERR = 10


def run_cmd(args):
    """Covariance, Monte-Carlo and index of one scenario."""
    runs = 0 if args.no_mc else args.runs
    sc = _load(args.scenario, args.allow_large, runs, args.workers)
    if args.seed is not None:
        sc = sc.with_analysis(seed=args.seed)
    sc = _with_filter(sc, args.filter, f"{args.scenario}: filter.type")
    from insbench.studies import study
    out, cluster = _ready(sc, args.scenario, args.out, _cluster(args), bool(args.scheduler),
                          mc=not args.no_mc)
    s = study.run_scenario(sc, out, mc=not args.no_mc, workers=args.workers, cluster=cluster,
                           progress=not args.quiet, force=args.force,
                           recording=not args.no_recording)
    t = s["trms_nmi"]

    def f(x, why):
        return f"- ({why})" if x is None else f"{x:.4f} nmi"

    def stderr():
        if t["monte_carlo"] is None:
            return ""
        if s["runs"] < MIN_RUNS_FOR_STDERR:
            return f" ({s['runs']} runs; no standard error below {MIN_RUNS_FOR_STDERR} runs)"
        return f" +- {t['monte_carlo_stderr']:.4f} (s.e., {s['runs']} runs)"
    if not args.json and sc.aiding is not None and s["runs"]:  # its verdict, in metres
        from insbench.outputs import reports
        _print_table(f"{sc.name}: verdict", reports.verdict_rows(s["verdict"])[1:])
    elif not args.json:
        rows = [("covariance", f(t["covariance"], "not computed")),
                ("Monte-Carlo", f(t["monte_carlo"], "--no-mc" if args.no_mc else "no runs") + stderr()),
                ("index eq48+eq58", f(t["index"], "applies to a stationary ship, no manoeuvre, "
                                                  "aids or turntable, at least 24 h"))]
        _print_table(f"{sc.name}: {sc.navigation.duration_h:g} h TRMS after "
                     f"{sc.alignment.duration_h:g} h alignment", rows)
    if not args.json:
        from insbench import scenario
        file_sha = scenario.load(args.scenario).sha256()
        print(f"  scenario sha256 {s['sha256']}" + ("" if file_sha == s["sha256"] else
              f" (as run; the file's is {file_sha}: --runs, --no-mc, --seed or --filter change it)"))
        _say_written(out, s["outputs"])
    print(json.dumps(s)) if args.json else None
    return 0


#: the outputs of a study (``summary.json``'s "outputs") said on their own lines
SHOWN_ALONE = {"recording": "recording", "figure": "figures", "consistency_figure": "figures"}


def _say_written(out, outputs):
    """The files a study wrote (``outputs``: name -> path), its last lines: the results
    folder and its tables, then the recording (and how to open it) and the figures."""
    if not outputs:
        return
    from pathlib import Path
    tables = [Path(p).name for k, p in outputs.items() if k not in SHOWN_ALONE]
    print(f"  results in {out}/: {', '.join(tables)}")
    if "recording" in outputs:
        print(f"  recording {outputs['recording']} (insbench view {outputs['recording']})")
    figures = [p for k, p in outputs.items() if SHOWN_ALONE.get(k) == "figures"]
    if figures:
        print(f"  figures {', '.join(figures)}")


def compare_cmd(args):
    """Several filters on the same runs of one scenario, and their table."""
    sc = _load(args.scenario, args.allow_large, args.runs, args.workers)
    names = [n.strip() for n in args.filters.split(",") if n.strip()]
    if not names:
        raise UserError("--filters: give at least one filter name")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UserError(f"--filters: {', '.join(twice)} given twice (each filter once)")
    for name in names:
        _with_filter(sc, name, None, "--filters")
    if sc.analysis.runs < 1:
        raise UserError(f"{args.scenario}: analysis.runs (or --runs): a comparison needs at "
                        f"least 1 run, got 0")
    from insbench.studies import compare
    out = compare.out_dir(sc, args.out)
    _mc_ready(args, [(out, "--out" if args.out else f"{args.scenario}: name")])
    table = compare.compare(sc, names, out, workers=args.workers, cluster=_cluster(args),
                            progress=not args.quiet, force=args.force)
    print(json.dumps(table) if args.json else compare.markdown(table))
    if not args.json:
        if "recording" in table:
            print(f"recording {table['recording']} (insbench view {table['recording']}): the filters overlaid")
        print(f"written {out}/compare.md and compare.json; each filter's results in "
              + ", ".join(f"{r['results']}/" for r in table["filters"]))
    return 0


def check_cmd(args):
    """Consistency verdicts of studies (scenario x filter x runs); exit 0 all pass, 1 any fails."""
    from insbench.studies import check
    if not 0.0 < args.alpha < 0.5:
        raise UserError(f"--alpha: expected a false-alarm rate between 0 and 0.5, got {args.alpha:g}")
    studies = []
    for path in args.scenarios:
        sc = _load(path, True, args.runs)
        needed = check.runs_for_power(sc, args.alpha)
        if args.runs is None and needed is not None and sc.analysis.runs < needed:
            sc = sc.with_analysis(runs=needed)  # the default: what the tests need for their power
        if not args.allow_large:
            from insbench.runs.cost import check_cost
            check_cost(sc, path, args.workers)
        with _at(f"{path}: analysis.runs (or --runs)", check.TooFewRuns):
            check.enough_runs(sc)
            check.powerful_enough(sc, needed, args.low_power)
        studies.append(_with_filter(sc, args.filter, f"{path}: filter.type"))
    _mc_ready(args, [(check.out_dir(sc, args.out), "--out") for sc in studies])
    out = []
    for sc in studies:
        with _at(f"{sc.name}: analysis.runs (or --runs)", check.TooFewRuns):
            out.append(check.check(sc, check.out_dir(sc, args.out), args.alpha, workers=args.workers,
                                   cluster=_cluster(args), progress=not args.quiet, force=args.force,
                                   recording=not args.no_recording))
    report = {"pass": all(d["pass"] for d in out), "alpha": args.alpha, "studies": out}
    print(json.dumps(report) if args.json else check.table(report))
    if not args.json:
        for d in out:
            if "recording" in d["outputs"]:
                print(f"recording {d['outputs']['recording']} (insbench view {d['outputs']['recording']})")
        print("results in " + ", ".join(f"{d['results']}/" for d in out))
    return 0 if report["pass"] else 1


def table4_cmd(args):
    """Table 4 of the paper: every row, both error sets."""
    from insbench.studies import table4
    from insbench.runs.storage import check_output_dir
    args.reports = args.reports or table4.REPORTS
    with _at("--reports"):
        table4.check_reports(args.reports, args.runs, args.force)
    for path, flag in ((args.out, "--results"), (args.reports, "--reports")):
        with _at(flag):
            check_output_dir(path)
    if args.runs > 0:
        _mc_ready(args, [])
    rows = table4.table4(runs=args.runs, out=args.out, reports=args.reports, workers=args.workers,
                         cluster=_cluster(args), progress=not args.quiet, force=args.force,
                         recordings=not args.no_recording)
    if args.json:
        print(json.dumps({"rows": rows}))
    else:
        print(table4.printed_table(rows))
        _say_table4_written(args.reports, args.out if args.runs > 0 and not args.no_recording else None)
    return 0


def _say_table4_written(reports, results):
    """The files a Table 4 wrote: the table and figures; each row's recording where the rows
    have results (``results``; None: none)."""
    print(f"written {reports}/table4.md, table4.csv and the figures (table4_row*.png, fig2-5)")
    if results is not None:
        print(f"recordings {results}/row<N>_<errors>/recording.rrd, one a row and error set "
              f"(insbench view {results}/row1_section4/recording.rrd)")


def report_cmd(args):
    """Rebuild reports/ (Table 4, figures) from the results on disk."""
    from insbench.runs.storage import check_output_dir
    from insbench.studies.study import finishing
    from insbench.studies.table4 import REPORTS, table4_report
    args.reports = args.reports or REPORTS
    with _at("--reports"):  # before the covariances: a folder that cannot take the report is refused at once
        check_output_dir(args.reports)
    rows = finishing(
        "report", args.reports, f"insbench report --results {args.results} --reports {args.reports}",
        lambda: table4_report(args.results, args.reports, force=args.force,
                              recordings=not args.no_recording),
        kept="the results are unchanged")
    if args.json:
        print(json.dumps({"rows": rows}))
    else:
        _say_table4_written(args.reports, None if args.no_recording or not any(r["runs"] for r in rows)
                            else args.results)
    return 0


def record_cmd(args):
    """Rebuild a results directory's recording.rrd from its finished results."""
    from insbench.studies import study
    s = study.record(args.results)
    if args.json:
        print(json.dumps(s))
    else:
        print(f"written {s['outputs']['recording']}")
    return 0


def export_cmd(args):
    """Every run's histories as series.parquet (``runs.summary.export``)."""
    from insbench.runs.summary import export
    path, runs, epochs = export(args.results, args.out)
    if args.json:
        print(json.dumps({"series": str(path), "runs": runs, "epochs": epochs}))
    else:
        print(f"written {path} ({runs} runs x {epochs} epochs)")
    return 0


def _add_mc_args(p):
    p.add_argument("--workers", type=_workers, default=None,
                   help="worker processes, at least 1 (default: all cores)")
    p.add_argument("--cluster", choices=("processes", "local"), default="processes",
                   help="local worker processes, or a dask LocalCluster on 127.0.0.1")
    p.add_argument("--scheduler", default=None, help="address of a dask scheduler, tcp://host:port")
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress lines")
    p.add_argument("--force", action="store_true",
                   help="reuse an output directory that holds another scenario's results")
    p.add_argument("--json", action="store_true", help="last line: one JSON object")


def _add_sensor_args(p, accel_default=30.0, gyro=True):
    p.add_argument("--lat-deg", type=_latitude, default=36.0, help="latitude [deg] (default 36)")
    p.add_argument("--hours", type=_positive(float), default=24.0,
                   help="navigation time T [h] (default 24)")
    p.add_argument("--accel-bias-ug", type=_nonnegative, default=accel_default,
                   help=f"accelerometer bias, 1 sigma per axis [ug] (default {accel_default:g})")
    if gyro:
        p.add_argument("--gyro-bias-dph", type=_nonnegative, default=0.0011,
                       help="gyro bias, 1 sigma per axis [deg/h] (default 0.0011)")
        p.add_argument("--arw-dpsh", type=_nonnegative, default=0.0011,
                       help="angle random walk [deg/sqrt(h)] (default 0.0011)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def parser():
    """The command line: every sub-command and its options (each with its help text)."""
    from insbench.scenario.schema import FILTER_CHOICES
    p = _Parser(prog="insbench", description="test bench for ship's strapdown INS")
    p.add_argument("--version", action="version", version=f"insbench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    d = sub.add_parser("drift", help="perfect-sensor run: the integrator's own drift")
    d.add_argument("scenario", nargs="?", default=None, help="a scenario file: its own truth, "
                   "IMU rate and durations (default: none, a Table 4 motion by the options)")
    d.add_argument("--motion", default="stationary", type=_motion, help=_MOTION_HELP)
    d.add_argument("--lat-deg", type=_latitude, default=36.0, help="latitude [deg] (default 36)")
    d.add_argument("--hours", type=_positive(float), default=24.0,
                   help="navigation time [h] (default 24)")
    d.add_argument("--rate-hz", type=_positive(float), default=100.0,
                   help="IMU rate [Hz] (default 100)")
    d.add_argument("--json", action="store_true", help="print one JSON object")
    d.add_argument("--allow-large", action="store_true", help="with a SCENARIO: skip the cost check")
    d.add_argument("--quiet", action="store_true", help="no progress lines")
    _scenario_or_options(d, ("motion", "lat_deg", "hours", "rate_hz"))
    d.set_defaults(func=drift)
    i = sub.add_parser("index", help="the paper's closed-form TRMS indices (eqs 48, 51, 58)")
    _add_sensor_args(i)
    i.set_defaults(func=index)
    s = sub.add_parser("spec", help="the sensor spec that meets a TRMS target: on a scenario "
                       "(covariance), or the section-4 closed form")
    s.add_argument("scenario", nargs="?", default=None,
                   help="a scenario file (default: none, the closed form of eqs 48 + 58)")
    s.add_argument("--target-nmi", type=_positive(float), default=1.0,
                   help="TRMS target [nmi] (default 1)")
    s.add_argument("--hours", type=_positive(float), default=24.0,
                   help="navigation time the TRMS is taken over [h] (default 24)")
    s.add_argument("--lat-deg", type=_latitude, default=36.0, help="closed form: latitude (default 36)")
    s.add_argument("--accel-bias-ug", type=_nonnegative, default=30.0,
                   help="closed form: accelerometer bias [ug] (default 30)")
    s.add_argument("--solve", default=None, help="scenario: the error keys solved for, comma "
                   "separated (default gyro_bias_dph,arw_dpsh)")
    s.add_argument("--ratio", default=None, help="scenario: their ratios to one scale, comma "
                   "separated (default 1 each: gyro bias = ARW, as the paper)")
    s.add_argument("--alignment", "--align", action=_Spelling, choices=("filter", "independent", "none"),
                   default=None,
                   help="scenario: its alignment filter (default), or the attitude errors taken "
                   "independent of the biases (the closed form's assumption)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--method", type=_method, default="48+58",
                   help="indices combined: 48+58 (reproduces the paper), 51+58, 51p+58 (eq 51 as printed)")
    s.add_argument("--quiet", action="store_true", help="no progress lines (a scenario's covariance runs)")
    _scenario_or_options(s, ("lat_deg", "accel_bias_ug"))
    s.set_defaults(func=spec)
    b = sub.add_parser("budget", help="error budget of a scenario: each source's share of the "
                       "TRMS and of the position error")
    b.add_argument("scenario", nargs="?", default=None, help="a scenario file (YAML)")
    b.add_argument("--table4", action="store_true", help="every Table 4 row with both error "
                   "sets, written to REPORTS/table4_budget.md (instead of a SCENARIO)")
    b.add_argument("--rotation", action="store_true", help="every scenario of scenarios/rotation "
                   "with and without its turntable, written to REPORTS/rotation.md")
    b.add_argument("--gravity", action="store_true", help="every scenario of scenarios/gravity with "
                   "and without its gravity field, and the gyro each leaves for 1 nmi, written to "
                   "REPORTS/gravity.md")
    b.add_argument("--quiet", action="store_true", help="no progress lines")
    b.add_argument("--reports", default="reports", help="with --table4, --rotation or --gravity: where "
                   "the report goes (default reports)")
    b.add_argument("--runs", type=_positive(int), default=None, help="with --rotation: also the "
                   "Monte-Carlo of each scenario on its table, with RUNS runs, beside the covariance")
    b.add_argument("--results", default="results/rotation", help="with --rotation --runs: where the "
                   "runs go, one folder per scenario (default results/rotation)")
    b.add_argument("--workers", type=_workers, default=None, help="with --runs: worker processes")
    b.add_argument("--force", action="store_true", help="with --runs: replace results of another "
                   "scenario in those folders")
    b.add_argument("--at-hours", type=_positive(float), default=None,
                   help="the epoch T [h after the alignment] (default: the end of the navigation)")
    b.add_argument("--alignment", "--align", action=_Spelling, choices=("filter", "independent", "none"),
                   default="filter",
                   help="the scenario's alignment filter (default), or the attitude errors "
                   "taken independent of the biases, or none")
    b.add_argument("--out", default=None, help="also write budget.json, budget.md and budget.png here")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(func=budget)
    sc_ = sub.add_parser("scan", help="sensitivity of a scenario's TRMS to each source group, "
                         "and its latitude and duration scans")
    sc_.add_argument("scenario", help="a scenario file (YAML)")
    sc_.add_argument("--at-hours", type=_positive(float), default=None,
                     help="the TRMS over [0, T], T [h after the alignment] (default: the end)")
    sc_.add_argument("--latitudes", default="0,10,20,30,40,50,60,70,80",
                     help="latitudes of the scan [deg], comma separated (default every 10 deg, 0 to 80)")
    sc_.add_argument("--workers", type=_workers, default=None,
                     help="worker processes of the latitude scan (default: the cores)")
    sc_.add_argument("--out", default=None, help="where the figures and scan.json go "
                     "(default results/<name>/scan)")
    sc_.add_argument("--json", action="store_true", help="print one JSON object")
    sc_.set_defaults(func=scan)
    c = sub.add_parser("covariance", help="covariance analysis TRMS of a Table 4 motion, or of a scenario")
    c.add_argument("scenario", nargs="?", default=None, help="a scenario file: its motion, errors, "
                   "alignment and aids (default: none, a Table 4 motion by the options)")
    _add_sensor_args(c)
    c.add_argument("--vrw-ug-rthz", type=_nonnegative, default=0.0,
                   help="velocity random walk [ug/sqrt(Hz)] (default 0)")
    c.add_argument("--motion", default="stationary", type=_motion, help=_MOTION_HELP)
    c.add_argument("--step-s", type=_positive(float), default=10.0,
                   help="covariance step [s] (default 10)")
    c.add_argument("--alignment", choices=("filter", "independent", "none"), default="none",
                   help="errors when navigation starts: the fine-alignment filter's (correlated with "
                        "the biases), the self-alignment's taken independent of the biases (eq 48), "
                        "or none (eq 51)")
    c.add_argument("--align-hours", type=_positive(float), default=1.0,
                   help="alignment before navigation [h] (stationary or on the motion's initial course; default 1)")
    c.add_argument("--out", default=None, help="with a SCENARIO: write covariance.parquet (1 sigma "
                   "of each error, RMS radial, 95 %% radial bound, TRMS; units in the names) here")
    c.add_argument("--allow-large", action="store_true", help="with a SCENARIO: skip the cost check")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    _scenario_or_options(c, ("lat_deg", "hours", "accel_bias_ug", "gyro_bias_dph", "arw_dpsh",
                             "vrw_ug_rthz", "motion", "step_s", "alignment", "align_hours"))
    c.set_defaults(func=covariance)
    w = sub.add_parser("view", help="open a recording in the Rerun viewer")
    w.add_argument("file", help="a recording, FILE.rrd")
    w.set_defaults(func=view)
    v = sub.add_parser("validate", help="check scenario files")
    v.add_argument("files", nargs="+", help="scenario files (YAML)")
    v.add_argument("--allow-large", action="store_true",
                   help="accept a scenario beyond the cost limits (samples, memory, steps)")
    v.set_defaults(func=validate)
    sc = sub.add_parser("schema", help="print the scenario JSON Schema")
    sc.set_defaults(func=schema)
    r = sub.add_parser("run", help="covariance, Monte-Carlo and index of a scenario")
    r.add_argument("scenario", help="a scenario file (YAML)")
    r.add_argument("--runs", type=_nonnegative_int, default=None,
                   help="Monte-Carlo runs (default: the scenario's analysis.runs)")
    r.add_argument("--seed", type=_seed, default=None,
                   help="the Monte-Carlo's seed (default: the scenario's analysis.seed)")
    r.add_argument("--no-mc", action="store_true", help="covariance (and index) only")
    r.add_argument("--filter", default=None, metavar="NAME",
                   help="the navigation filter instead of the scenario's: " + FILTER_CHOICES
                        + " (a NavigationFilter)")
    r.add_argument("--out", default=None, help="results directory (default results/<name>)")
    r.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
    r.add_argument("--allow-large", action="store_true",
                   help="run a scenario beyond the cost limits (samples, memory, steps)")
    _add_mc_args(r)
    r.set_defaults(func=run_cmd)
    t = sub.add_parser("table4", help="reproduce the paper's Table 4 (both error sets)")
    t.add_argument("--runs", type=_nonnegative_int, default=16,
                   help="Monte-Carlo runs per row and error set (0: covariance only)")
    t.add_argument("--results", "--out", dest="out", action=_Spelling, default="results/table4",
                   help="where the rows' Monte-Carlo results go, as insbench report --results "
                        "(default results/table4; --out is the old name)")
    t.add_argument("--reports", default=None, help="where table4.md, table4.csv and the figures "
                   "go (default results/table4/reports; the committed ones: --reports reports)")
    t.add_argument("--no-recording", action="store_true", help="do not write each row's "
                   "recording.rrd and summary.json (in its results folder)")
    _add_mc_args(t)
    t.set_defaults(func=table4_cmd)
    cp = sub.add_parser("compare", help="several filters on the same runs of a scenario, tabulated")
    cp.add_argument("scenario", help="a scenario file (YAML)")
    cp.add_argument("--filters", default="eskf,eskf_truth,ekf",
                    help="comma-separated filter names (" + FILTER_CHOICES + ")")
    cp.add_argument("--runs", type=_nonnegative_int, default=None,
                    help="Monte-Carlo runs (default: the scenario's analysis.runs)")
    cp.add_argument("--out", default=None, help="results directory (default results/<name>_compare)")
    cp.add_argument("--allow-large", action="store_true", help="skip the cost check")
    _add_mc_args(cp)
    cp.set_defaults(func=compare_cmd)
    ck = sub.add_parser("check", help="consistency verdicts (NEES, NIS, whiteness, coverage) of "
                                      "studies (without aids: the alignment's); exit 1 if any fails")
    ck.add_argument("scenarios", nargs="+", help="scenario files (YAML), a study each")
    ck.add_argument("--filter", default=None, metavar="NAME",
                    help="the filter instead of each scenario's: " + FILTER_CHOICES)
    ck.add_argument("--runs", type=_nonnegative_int, default=None,
                    help="runs per study (default: the scenario's analysis.runs, raised to what "
                         "its tests need for power 0.8, docs/test-my-filter.md)")
    ck.add_argument("--low-power", action="store_true", help="judge with fewer runs than the "
                    "tests need for their power (at least 2 a test; the report states each power)")
    ck.add_argument("--alpha", type=float, default=0.01, help="each study's false-alarm rate (default 0.01)")
    ck.add_argument("--out", default="results/check", help="where the studies' results go")
    ck.add_argument("--allow-large", action="store_true", help="skip the cost check")
    ck.add_argument("--no-recording", action="store_true", help="do not write each study's "
                    "recording.rrd (with its verdict panel)")
    _add_mc_args(ck)
    ck.set_defaults(func=check_cmd)
    rc = sub.add_parser("record", help="rebuild recording.rrd of a results directory (no simulation)")
    rc.add_argument("results", help="a results directory written by insbench run")
    rc.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    rc.set_defaults(func=record_cmd)
    rp = sub.add_parser("report", help="rebuild reports/ (Table 4, figures) from existing results")
    rp.add_argument("--results", default="results/table4", help="the results of insbench "
                    "table4 (default results/table4)")
    rp.add_argument("--reports", default=None, help="where table4.md, table4.csv and the figures "
                    "go (default results/table4/reports; the committed ones: --reports reports)")
    rp.add_argument("--force", action="store_true", help="replace a Table 4 made with more runs")
    rp.add_argument("--no-recording", action="store_true", help="do not write each row's "
                    "recording.rrd and summary.json (in its results folder)")
    rp.add_argument("--json", action="store_true", help="print one JSON object")
    rp.add_argument("--quiet", action="store_true", help="no progress lines")
    rp.set_defaults(func=report_cmd)
    ex = sub.add_parser("export", help="every run's time series of a results directory as one "
                        "parquet table, units in the column names")
    ex.add_argument("results", help="a results directory written by insbench run")
    ex.add_argument("--out", default=None, help="the parquet file (default RESULTS/series.parquet)")
    ex.add_argument("--json", action="store_true", help="print one JSON object")
    ex.set_defaults(func=export_cmd)
    return p


def _notice(message, category, filename, lineno, file=None, line=None):
    """A warning as one line on stderr (a deprecated scenario key, say), no source line."""
    print(f"warning: {message}", file=sys.stderr)


def _json_error(args, message, kind, status):
    """With ``--json``, a failure is one JSON object on stdout too, ``{"error": ..., "kind":
    ..., "exit_status": ...}`` (never a verdict: no ``"pass"``), so that a pipeline reading
    stdout tells a crash from a result."""
    if getattr(args, "json", False):
        print(json.dumps({"error": message, "kind": kind, "exit_status": status}), flush=True)


def main(argv=None):
    """The command line's one handler: an insbench failure (``insbench.errors``) becomes one
    line, ``insbench COMMAND: error: ...``, and its exit status (2 a user's mistake, 3 a
    numerical failure, 4 a step after the Monte-Carlo, 5 a filter that failed, 130 stopped);
    an interrupt or SIGTERM one line and 130; with ``--json`` a JSON line too (``_json_error``)."""
    args = parser().parse_args(argv)
    import signal
    import threading
    import warnings
    from insbench.runs import progress

    def on_term(signum, frame):
        raise KeyboardInterrupt
    shown, warnings.showwarning = warnings.showwarning, _notice
    progress.enable(not getattr(args, "quiet", False))
    here = threading.current_thread() is threading.main_thread()  # (signals: the main thread only)
    term = signal.signal(signal.SIGTERM, on_term) if here else None
    try:
        return args.func(args)
    except InsbenchError as e:
        _say(f"insbench {args.command}: {e.word}: {e}")
        _json_error(args, str(e), e.word, e.exit_status)
        return e.exit_status
    except KeyboardInterrupt:
        _say(f"insbench {args.command}: interrupted")
        _json_error(args, "interrupted", "stopped", 130)
        return 130
    finally:
        if here:
            signal.signal(signal.SIGTERM, term)
        warnings.showwarning = shown
        progress.enable(False)


if __name__ == "__main__":
    sys.exit(main())
