"""The README and the user guide: the README a newcomer reads in five minutes (under 80
lines, its test command the one CI runs, every command it shows parses and names files
that exist, the cheap ones run), the generated reference pages up to date, and the guide
built by mkdocs in strict mode (a broken link or a page left out of the nav fails)."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from insbench import cli

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
#: names the README uses for a user's own files
PLACEHOLDERS = {"my.yaml", "FILE.rrd", "COMMAND", "..."}


def _commands():
    """Every `insbench ...` code span of the README, optional parts ([...]) left out."""
    spans = re.findall(r"`(insbench [^`]*)`", README)
    return [re.sub(r"\s*\[[^\]]*\]", "", s).strip() for s in spans]


def test_the_readme_is_short_and_its_test_line_is_what_ci_runs():
    """Under 80 lines; its test command is .ci/run's last line, character for character."""
    assert len(README.splitlines()) < 80
    test_line = [ln for ln in README.splitlines() if ln.startswith("python3 -m venv") and "pytest" in ln]
    ci = (ROOT / ".ci/run").read_text().strip().splitlines()[-1]
    assert test_line == [ci]


@pytest.mark.parametrize("command", _commands())
def test_every_readme_command_parses_and_names_files_that_exist(command):
    """Each command the README shows is one the parser takes, and each file it names is in
    the repository (a user's own, such as my.yaml, and what a command writes under
    results/ apart)."""
    words = shlex.split(command)[1:]
    if not words or words[0] in PLACEHOLDERS:
        return
    cli.parser().parse_args(words)
    for w in words:
        if w.endswith((".yaml", ".py", ".rrd")) and w not in PLACEHOLDERS and not w.startswith("results/"):
            assert (ROOT / w).is_file(), w


def test_the_readme_closed_form_and_validate_examples_run():
    """The cheap examples, run: the closed-form spec gives the paper's 0.0011 deg/h, and
    each scenario file the README names validates."""
    (spec,) = [c for c in _commands() if c.startswith("insbench spec --target-nmi")]
    out = subprocess.run([sys.executable, "-m", "insbench.cli", *shlex.split(spec)[1:], "--json"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    import json
    assert round(json.loads(out.stdout)["gyro_bias_dph_paper_rounding"], 5) == 0.0011
    files = sorted({w for c in _commands() for w in shlex.split(c) if w.endswith(".yaml") and w not in PLACEHOLDERS})
    assert files
    out = subprocess.run([sys.executable, "-m", "insbench.cli", "validate", *files],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_generated_reference_pages_are_up_to_date():
    """docs/reference/*.md equal what docs/generate.py makes from the schema and the parser
    (``python docs/generate.py`` rewrites them)."""
    out = subprocess.run([sys.executable, str(ROOT / "docs/generate.py"), "--check"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr


def test_the_user_guide_builds_strict(tmp_path):
    """``mkdocs build --strict``: every page in the nav, every link and anchor found."""
    pytest.importorskip("mkdocs")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                         capture_output=True, text=True, cwd=ROOT, env={**__import__("os").environ,
                                                                        "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "site" / "index.html").is_file()
