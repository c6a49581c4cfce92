"""A pytest helper for a filter developer's own CI: the consistency verdict as an assertion.

    from insbench.testing import assert_consistent

    def test_my_filter_is_consistent(tmp_path):
        assert_consistent("scenarios/aided/my_case.yaml", "mypkg.filters:MyFilter", runs=60,
                          out=tmp_path)

It runs the scenario's study with the named filter (``studies.check``: NEES, NIS, whiteness and
coverage on disjoint run groups, a false-alarm rate of ``alpha`` per study) and raises
``AssertionError`` with the table when the verdict is a fail.
"""

from pathlib import Path


def assert_consistent(scenario, filter_name=None, runs=None, alpha=0.01, out="results/check",
                      workers=None, recording=False):
    """scenario: a path or an ``insbench.scenario.Scenario``; filter_name: eskf, ekf,
    module:Class or file.py:Class (default: the scenario's); recording: also write the
    study's recording.rrd with its verdict panel (off by default: an assertion in CI; the
    verdict is in ``summary.json`` either way).  Returns the study's verdict document when
    it passes."""
    from insbench import scenario as scenario_mod
    from insbench.runs import filter_choice
    from insbench.studies import check, compare
    from insbench.scenario.schema import FilterSection
    sc = scenario_mod.load(scenario) if isinstance(scenario, (str, Path)) else scenario
    if runs is not None:
        sc = sc.with_analysis(runs=runs)
    if filter_name is not None:
        filter_choice.factory(filter_name)
        sc = sc.model_copy(update={"filter": FilterSection(
            **{**(sc.filter.model_dump() if sc.filter else {}), "type": filter_name})})
    doc = check.check(sc, Path(out) / f"{sc.name}_{compare.label(sc.filter_name)}", alpha,
                      workers=workers, progress=False, force=True, recording=recording)
    if not doc["pass"]:
        raise AssertionError("the filter is not consistent:\n" + check.table(
            {"pass": False, "alpha": alpha, "studies": [doc]}))
    return doc
