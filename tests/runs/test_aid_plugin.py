"""An aid added as a plug-in (issue 28): one module, one registration, end to end.

The toy is a heading reference (``tests/runs/heading_reference_aid.py``).  Through the
scenario path (YAML -> Scenario -> the worker's batch -> the driven ES-KF), its Monte-Carlo
heading error is judged against the closed-loop covariance of the same scenario (a second
method: the covariance sees the aid only through its model's H and R along the truth), and
its innovations against the chi-square law; a wrong sign or scale in its H, its R or the
registry's plumbing fails them.
"""

from pathlib import Path
import re

import numpy as np
import pytest
from scipy import stats

from insbench import plugins
from insbench.estimation import errormodel
from insbench.runs import aid_registry, worker
from insbench.scenario import aiding, files, schema
from insbench.studies import study

PLUGIN = Path(__file__).with_name("heading_reference_aid.py")
RUNS = 32
SIGMA_DEG = 0.05

SCENARIO = f"""
name: heading_reference_toy
site: {{lat_deg: 36.0, lon_deg: 127.0}}
errors: {{preset: paper_section4}}
alignment: {{method: analytic, duration_h: 0.16666666666666666, coarse_s: 300, interval_s: 1.0,
             filter_states: [b_g, b_a]}}
navigation: {{duration_h: 0.3333333333333333}}
aiding:
  interval_s: 1.0
  plugins: [{PLUGIN}]
  heading_reference: {{rate_hz: 1.0, sigma_deg: {SIGMA_DEG}}}
imu: {{rate_hz: 10, output_interval_s: 60}}
analysis: {{runs: {RUNS}, seed: 23, covariance_step_s: 10}}
outputs: {{decimation_s: 60}}
"""


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    path = tmp_path_factory.mktemp("plugin") / "heading.yaml"
    path.write_text(SCENARIO)
    sc = files.load(path)
    out = worker.run_batch(sc.model_dump_json(), list(range(RUNS)), threads=2)
    _, cres, _ = study.aided_covariance(sc)
    return sc, out, cres


def test_a_new_aid_is_one_module_and_one_registration():
    """What adding the toy took: its module (section, spec, record, simulator, model) and the
    one ``register`` call in it; no module of insbench names it in its code (its name as a
    string, its classes) -- a docstring may point at it as the example."""
    mod = plugins.imported(str(PLUGIN))
    aid = aid_registry.AIDS["heading_reference"]
    assert aid is mod.AID and aiding.AID_SECTIONS["heading_reference"] is mod.HeadingReferenceSection
    for part in (aid.section, aid.simulate, aid.model):
        assert part.__module__ == mod.__name__
    assert len(re.findall(r"aid_registry\.register\(", PLUGIN.read_text())) == 1
    package = Path(aid_registry.__file__).parents[1]
    named = re.compile(r"[\"']heading_reference[\"']|HeadingReference|heading_reference_aid\b(?!\.py)")
    touched = [p for p in package.rglob("*.py") if named.search(p.read_text())]
    assert touched == []


def test_the_registry_refuses_a_taken_name_or_stream():
    plugins.imported(str(PLUGIN))
    gnss = aid_registry.AIDS["gnss"]
    with pytest.raises(ValueError, match="name is taken"):
        aid_registry.register(aid_registry.AidType("gnss", 40, gnss.section, gnss.simulate, gnss.model, "m",
                                                   names=("a",)))
    with pytest.raises(ValueError, match="insbench's"):
        aid_registry.register(aid_registry.AidType("toy2", 3, gnss.section, gnss.simulate, gnss.model, "m",
                                                   names=("a",)))
    with pytest.raises(ValueError, match="is 'heading_reference'"):
        aid_registry.register(aid_registry.AidType("toy3", 16, gnss.section, gnss.simulate, gnss.model, "m",
                                                   names=("a",)))


def test_a_plugin_section_is_validated_by_its_own_class(tmp_path):
    """Its mistakes are said in one line under its key, like a built-in's."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.replace(f"sigma_deg: {SIGMA_DEG}", "sigma_deg: -1.0"))
    with pytest.raises(schema.ScenarioError, match=r"aiding\.heading_reference\.sigma_deg: .*greater than 0"):
        files.load(bad)
    missing = tmp_path / "missing.yaml"
    missing.write_text(SCENARIO.replace(str(PLUGIN), str(tmp_path / "nope.py")))
    with pytest.raises(schema.ScenarioError, match=r"aiding: plugins: .*nope\.py.*no such file"):
        files.load(missing)


def test_the_heading_error_is_what_the_covariance_predicts(toy):
    """At the end of the navigation, the heading error over the runs against the closed-loop
    covariance: sum(e^2) / sigma^2 is chi-square with RUNS degrees of freedom (the runs are
    independent), inside its two-sided 99.9 % bounds.  The filter's own sigma equals the
    covariance's to 0.1 % (the filter's P runs along its estimate, the covariance's along the
    truth: they differ at second order in the errors, 1e-4 rad here).  And the aid does its
    work: the heading sigma falls to under a third of the alignment's."""
    sc, out, cres = toy
    e = out["phi_D"][:, -1]
    k = int(np.argmin(np.abs(cres.t - (sc.alignment.duration_h * 3600.0 + out["t"][-1]))))
    var = cres.var_phi[k, 2]
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], RUNS)
    assert lo < np.sum(e**2) / var < hi
    kj = int(round(np.sqrt(out["P_judged"].shape[-1])))
    P = out["P_judged"][:, -1].reshape(RUNS, kj, kj)
    i = errormodel.JUDGED.index(errormodel.PHID)
    assert np.sqrt(P[:, i, i]) == pytest.approx(np.sqrt(var), rel=1e-3)
    assert np.sqrt(var) < np.sqrt(cres.var_phi[0, 2]) / 3


def test_the_heading_innovations_follow_the_chi_square_law(toy):
    """The NIS of the reference at the records (one degree of freedom, NaN where it gave
    nothing): their mean over n independent samples is chi-square(n) / n, inside its
    two-sided 99.9 % bounds (an innovation sequence of an honest filter is white)."""
    _, out, _ = toy
    nis = out["nis_heading_reference"][:, 1:].ravel()
    nis = nis[np.isfinite(nis)]
    n = len(nis)
    assert n >= RUNS * 10
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], n) / n
    assert lo < nis.mean() < hi
    assert worker.series_unit("nu_heading") == "rad"
