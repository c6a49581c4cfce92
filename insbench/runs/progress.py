"""Progress on stderr for the steps that take more than a few seconds.

A step says one line when it starts and one with its elapsed time when it ends
(``insbench: covariance analysis of row3 ... done in 12.3 s``), on a terminal or not (a CI
log keeps them); a series of steps (``Series``) numbers them, k/N, and says the time left.
The Monte-Carlo's runs: a bar on a terminal (tqdm's, with its estimate of the time left),
else a line per tenth of the runs with the time left at the mean rate so far (``runs``).
Off unless a command turns it on (``enable``): the library is quiet, and ``--quiet`` keeps
a command so.
"""

from contextlib import contextmanager
import sys
import time

_state = {"on": False}


def enable(on=True):
    """Turn the progress lines on (the CLI, unless ``--quiet``) or off."""
    _state["on"] = bool(on)


def enabled():
    return _state["on"]


def _line(text):
    sys.stderr.write(f"insbench: {text}\n")
    sys.stderr.flush()


def _elapsed(s):
    return f"{s:.1f} s" if s < 120 else f"{s / 60:.1f} min"


def _left(spent, done, total):
    """'about T left' for the ``total - done`` items still to do, at the mean of the
    ``done`` ones (``spent`` seconds in all); '' when nothing is done or nothing is left."""
    if done <= 0 or done >= total:
        return ""
    return f"about {_elapsed(spent / done * (total - done))} left"


@contextmanager
def step(what, _after=None):
    """``with step("covariance analysis of X"):`` a line before and one after (with the
    elapsed time); nothing after a failure (the error says what went wrong)."""
    if not _state["on"]:
        yield
        return
    t0 = time.perf_counter()
    _line(f"{what} ...")
    yield
    took = time.perf_counter() - t0
    tail = _after(took) if _after is not None else ""
    _line(f"{what}: done in {_elapsed(took)}" + (f"; {tail}" if tail else ""))


class Series:
    """``total`` steps of one kind (the covariance analyses of a table4), each said as
    ``step`` says it with its count, ``(k/N)``, and after it the time the others should
    take at the mean of those done (``about 3.2 min left``: steps of unequal length make
    it a guide, not a promise)."""

    def __init__(self, total):
        self.total, self.done, self.spent = total, 0, 0.0

    def step(self, what):
        return step(f"{what} ({self.done + 1}/{self.total})", self._finished)

    def _finished(self, took):
        self.done += 1
        self.spent += took
        return _left(self.spent, self.done, self.total)


class _Lines:
    """The runs done, a line per tenth of them (off a terminal)."""

    def __init__(self, total, what):
        self.total, self.what, self.done, self.said = total, what, 0, 0
        self.t0 = time.perf_counter()
        _line(f"{what}: {total} runs ...")

    def update(self, n):
        self.done += n
        if self.done * 10 // self.total > self.said * 10 // self.total or self.done == self.total:
            self.said = self.done
            spent = time.perf_counter() - self.t0
            left = _left(spent, self.done, self.total)
            _line(f"{self.what}: {self.done}/{self.total} runs, {_elapsed(spent)}"
                  + (f", {left}" if left else ""))

    def close(self):
        pass


class _Silent:
    def update(self, n):
        pass

    def close(self):
        pass


def runs(total, what="Monte-Carlo", enabled=True):
    """A counter of finished runs (``update(n)``, ``close()``): a tqdm bar on a terminal, a
    line per tenth of the runs elsewhere (once ``enable`` was called: by a command); silent when
    ``enabled`` (the caller's own switch, a library call's ``progress=``) is false or there is
    nothing to run."""
    if not enabled or not total:
        return _Silent()
    if sys.stderr.isatty():
        from tqdm import tqdm
        return tqdm(total=total, unit="run", desc=what, file=sys.stderr)
    return _Lines(total, what) if _state["on"] else _Silent()
