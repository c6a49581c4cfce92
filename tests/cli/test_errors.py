"""The command line's one handler: every failure of the library is one of the kinds of
``insbench.errors``, said in one line with its command and its exit status; old option
spellings still work, with a one-line warning; the output-folder policy is the library's."""

import pytest

from insbench import cli, errors
from insbench.estimation.covariance import NumericalHealthError
from insbench.runs.filter_choice import FilterChoiceError
from insbench.runs.montecarlo import RunInterrupted
from insbench.runs.storage import OutputError
from insbench.scenario import ScenarioError
from insbench.studies.budget import BudgetError
from insbench.studies.check import TooFewRuns
from insbench.studies.spec import SpecError
from insbench.studies.study import FinishingError

from conftest import tiny_scenario


@pytest.mark.parametrize("kind, status, word", [
    (ScenarioError, 2, "error"), (OutputError, 2, "error"), (BudgetError, 2, "error"),
    (SpecError, 2, "error"), (TooFewRuns, 2, "error"), (FilterChoiceError, 2, "error"),
    (NumericalHealthError, 3, "numerical failure"), (FinishingError, 4, "error")])
def test_each_failure_is_one_line_with_its_exit_status(monkeypatch, capsys, kind, status, word):
    """A command that raises (here ``insbench view``, its work replaced) exits with the
    status of the failure's kind and says it in one line naming the command."""
    def fails(args):
        raise kind("what went wrong")
    monkeypatch.setattr(cli, "view", fails)
    assert cli.main(["view", "x.rrd"]) == status
    assert capsys.readouterr().err.splitlines() == [f"insbench view: {word}: what went wrong"]


def test_a_stopped_run_and_an_interrupt_exit_130(monkeypatch, capsys):
    def stopped(args):
        raise RunInterrupted("SIGTERM", 3, 8, "out")
    monkeypatch.setattr(cli, "view", stopped)
    assert cli.main(["view", "x.rrd"]) == 130
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("insbench view: stopped: SIGTERM; 3 of 8 runs"), err

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "view", interrupted)
    assert cli.main(["view", "x.rrd"]) == 130
    assert capsys.readouterr().err.splitlines() == ["insbench view: interrupted"]


def test_where_prefixes_the_message_and_keeps_the_kind():
    e = RunInterrupted("SIGINT", 1, 2, "out").where("--results")
    assert isinstance(e, RunInterrupted) and isinstance(e, errors.Stopped)
    assert str(e).startswith("--results: SIGINT; 1 of 2 runs") and (e.kept, e.total) == (1, 2)


def test_a_user_mistake_in_the_library_is_said_where_it_came_from(tmp_path, capsys):
    """``insbench budget SCENARIO --out FILE``: the folder refused by the library
    (OutputError) comes out prefixed by the option it came from, exit 2, nothing written."""
    _, path = tiny_scenario(tmp_path, nav_h=1.0)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["budget", str(path), "--out", str(blocker)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("insbench budget: error: --out: "), err
    assert blocker.read_text() == ""


@pytest.mark.parametrize("argv, old, new, dest, value", [
    (["budget", "s.yaml", "--align", "none"], "--align", "--alignment", "alignment", "none"),
    (["spec", "s.yaml", "--align", "independent"], "--align", "--alignment", "alignment", "independent"),
    (["table4", "--out", "elsewhere"], "--out", "--results", "out", "elsewhere")])
def test_an_old_spelling_works_with_a_one_line_warning(capsys, argv, old, new, dest, value):
    args = cli.parser().parse_args(argv)
    assert getattr(args, dest) == value
    assert capsys.readouterr().err.splitlines() == [f"warning: {old} is the old name of {new}; use {new}"]
    args = cli.parser().parse_args([new if a == old else a for a in argv])
    assert getattr(args, dest) == value and capsys.readouterr().err == ""


def test_the_results_folder_comes_from_the_option_then_the_file_then_the_name(tmp_path):
    from insbench.scenario import load
    from insbench.studies import study
    sc = load(tiny_scenario(tmp_path)[1])
    assert study.results_dir(sc, "s.yaml", "given") == ("given", "--out")
    assert study.results_dir(sc, "s.yaml") == (f"results/{sc.name}", "s.yaml: name")
    sc_dir = sc.model_copy(update={"outputs": sc.outputs.model_copy(update={"dir": "there"})})
    assert study.results_dir(sc_dir, "s.yaml") == ("there", "s.yaml: outputs.dir")
