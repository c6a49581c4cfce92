"""A filter the runner drives is untrusted code: its contract checked, its calls bounded in time.

The contract (``docs/filters.md``, "The contract"), as the runner checks it for every driven
filter (a user's, and the built-in ``ekf`` and the example UKF alike; the compiled ES-KF is
insbench's own arithmetic):

* construction, ``Class(layout, P0, fed_back)``: raises nothing; the object sets ``layout``
  to the layout it was given; ``x`` is (n,) and ``P`` (n, n), both finite, P's diagonal
  not negative;
* every verb (``predict``/``propagate``, ``update``, ``feedback``, and reading ``x``, ``P``,
  ``S``): raises nothing and returns within the time limit (``filter.time_limit_s``);
  ``update`` returns the innovation, (m,) and finite; ``feedback`` returns (n,), finite;
  ``S`` (where the filter gives it) is (m, m) and finite; after each verb ``x`` and ``P``
  are as at construction;
* at every record (the output interval) and at the end of the alignment, where the NEES
  and the recorded sigma are taken from P: P symmetric, each |P_ij - P_ji| within
  ``SYMMETRY_TOL`` of sqrt(P_ii P_jj), and positive semi-definite, the smallest eigenvalue
  of its correlation matrix not below ``-PSD_TOL`` (the correlation matrix: P's states
  span twenty orders of magnitude in SI, radians of latitude to m/s^2, so P's own
  eigenvalues say nothing scale-free).  The full test costs about 50 us; every verb's
  cheap tests about 5 us.

A breach, an exception or a time-out is one ``FilterBroke``: its line names the filter, the
run, the verb and the epoch, and says what was expected; ``detail`` holds the filter's
traceback (``runs.montecarlo`` saves it beside the results).

The time limit: on the main thread of the process that runs the filter (a local worker
process, or ``--workers 1``) an interval timer (SIGALRM) interrupts the call, a sleep or a
loop alike.  Off the main thread (a dask worker's thread, or runs threaded in one process) a
watchdog thread raises in the filter's thread: that stops a filter that loops in Python
but not one blocked inside a C call (a sleep, a lock), which finishes its call first.
"""

import ctypes
import math
from dataclasses import dataclass
import signal
import threading
import time
import traceback

import numpy as np

from insbench.errors import FilterFailure

#: [s] the default time limit of one call of a filter's (``filter.time_limit_s``): no honest
#: filter takes this long for one update of a navigation-grade INS
DEFAULT_TIME_LIMIT_S = 10.0
#: the largest asymmetry of P accepted, relative to sqrt(P_ii P_jj): a filter that does not
#: symmetrise grows its round-off by about 2x per 100 updates (docs/filters.md, "Keep P
#: symmetric"); this stops it long before its S stops being finite
SYMMETRY_TOL = 1e-6
#: the most negative eigenvalue accepted of P's correlation matrix (round-off of a PSD P
#: is about 1e-15 there)
PSD_TOL = 1e-6


class FilterBroke(FilterFailure):
    """A filter raised, broke its contract or exceeded its time limit; the message is one
    line, ``detail`` the traceback (empty for a breach found by the runner's checks)."""

    def __init__(self, message, detail=""):
        super().__init__(message)
        self.detail = detail


class _TimedOut(BaseException):
    """Raised into a filter's call at its time limit (a BaseException: a filter's own
    ``except Exception`` does not swallow it)."""


class _Watchdog:
    """One thread per process raising ``_TimedOut`` in threads whose call is past its
    deadline (``PyThreadState_SetAsyncExc``), checked every ``every`` seconds."""

    def __init__(self, every=0.2):
        self.every, self.deadlines, self.lock = every, {}, threading.Lock()
        self.thread = None

    def arm(self, limit_s):
        with self.lock:
            self.deadlines[threading.get_ident()] = time.monotonic() + limit_s
            if self.thread is None:
                self.thread = threading.Thread(target=self._watch, daemon=True,
                                               name="insbench-filter-watchdog")
                self.thread.start()

    def disarm(self):
        with self.lock:
            self.deadlines.pop(threading.get_ident(), None)

    def _watch(self):
        while True:
            time.sleep(self.every)
            now = time.monotonic()
            with self.lock:
                for tid in [t for t, d in self.deadlines.items() if d < now]:
                    del self.deadlines[tid]
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(tid),
                                                               ctypes.py_object(_TimedOut))


_WATCHDOG = _Watchdog()
_MAIN = threading.main_thread().ident
_ALARM_SET = False


def _alarm(signum, frame):
    raise _TimedOut


def _arm(limit_s):
    """Start the time limit of one call on this thread (module docstring); ``_disarm`` ends it."""
    global _ALARM_SET
    if threading.get_ident() == _MAIN:
        if not _ALARM_SET:  # once per process: this module's handler raises only when armed
            signal.signal(signal.SIGALRM, _alarm)
            _ALARM_SET = True
        signal.setitimer(signal.ITIMER_REAL, limit_s)
    else:
        _WATCHDOG.arm(limit_s)


def _disarm():
    if threading.get_ident() == _MAIN:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
    else:
        _WATCHDOG.disarm()


def _shape(a):
    """a's array shape, or "(not an array)" (None, a ragged list, an object: what a filter's
    verb may return)."""
    if isinstance(a, np.ndarray):
        return a.shape
    try:
        return np.shape(a)
    except ValueError:
        return "(not an array)"


@dataclass(frozen=True)
class Contract:
    """What the runner holds a batch's driven filters to: ``name`` the filter in messages (its
    ``filter.type``), ``time_limit_s`` [s] the longest one call may take."""
    name: str
    time_limit_s: float = DEFAULT_TIME_LIMIT_S

    @classmethod
    def of(cls, factory):
        """The default contract of ``factory``'s filters (named by the factory)."""
        return cls(getattr(factory, "__name__", type(factory).__name__))

    def for_run(self, run):
        return RunContract(self.name, run, self.time_limit_s)


class RunContract:
    """Run ``run``'s filter ``name`` (its ``filter.type``) held to the contract (module
    docstring); ``limit_s`` the time limit of one call [s]."""

    def __init__(self, name, run, limit_s=DEFAULT_TIME_LIMIT_S):
        self.name, self.run, self.limit_s = name, run, limit_s
        self.n, self.names = None, None

    def _state(self, i):
        """State i of the layout, by index and name (``layout.names``)."""
        return f"{i} ({self.names[i]})"

    def broke(self, verb, t, what, detail=""):
        when = "" if t is None else f" at t = {t:.3f} s"
        return FilterBroke(f"filter {self.name}, run {self.run}, {verb}{when}: {what}", detail)

    def call(self, verb, t, fn, *args):
        """fn(*args) within the time limit; an exception or a time-out a ``FilterBroke``."""
        try:
            _arm(self.limit_s)
            try:
                return fn(*args)
            finally:
                _disarm()
        except _TimedOut:  # (the traceback: where the call was when it was stopped)
            raise self.broke(verb, t, f"took longer than {self.limit_s:g} s "
                                      f"(filter.time_limit_s)", traceback.format_exc()) from None
        except (Exception, SystemExit) as e:
            raise self.raised(verb, t, e) from None

    def raised(self, verb, t, e):
        """The FilterBroke of an exception e the filter raised in ``verb``."""
        text = str(e).strip().splitlines()
        return self.broke(verb, t, f"raised {type(e).__name__}" + (f": {text[0]}" if text else ""),
                          traceback.format_exc())

    def read(self, filt, name, verb, t):
        """The filter's attribute ``name`` (x, P, S: a property, user code), after ``verb``;
        an exception a ``FilterBroke``."""
        try:
            return getattr(filt, name)
        except (Exception, SystemExit) as e:
            raise self.raised(f"{name} after {verb}", t, e) from None

    def floats(self, a, verb, t, noun):
        """a (of the right shape) as a float array; one that holds no numbers (strings,
        objects) a ``FilterBroke``."""
        try:
            return np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            raise self.broke(verb, t, f"{noun} holds no numbers ({np.asarray(a).dtype})") from None

    def construct(self, factory, layout, P0, fed_back):
        """The run's filter, ``factory(layout, P0, fed_back)``, checked."""
        filt = self.call("construction", None, factory, layout, P0, fed_back)
        self.n, self.names = layout.n, layout.names
        own = getattr(filt, "layout", None)
        if own is None:
            raise self.broke("construction", None, "the filter has no layout; its __init__ "
                                                   "must set self.layout = layout (the first "
                                                   "argument)")
        if own != layout:
            raise self.broke("construction", None, f"its layout {own} is not the one it was "
                                                   f"given, {layout}")
        self.state(filt, "construction", None)
        return filt

    def x(self, filt, verb, t):
        """The filter's x, checked: (n,), finite."""
        x = self.read(filt, "x", verb, t)
        if _shape(x) != (self.n,):
            raise self.broke(verb, t, f"x has shape {_shape(x)}, expected ({self.n},)")
        x = self.floats(x, verb, t, "x")
        if not np.isfinite(x).all():
            raise self.broke(verb, t, f"x is not finite in state {self._state(_first_bad(x))}")
        return x

    def P(self, filt, verb, t):
        """The filter's P, checked: (n, n), finite, no negative variance."""
        P = self.read(filt, "P", verb, t)
        if _shape(P) != (self.n, self.n):
            raise self.broke(verb, t, f"P has shape {_shape(P)}, expected ({self.n}, {self.n})")
        P = self.floats(P, verb, t, "P")
        if not np.isfinite(P).all():
            raise self.broke(verb, t, f"P is not finite in row {self._state(_first_bad(P) // self.n)}")
        d = P.diagonal()
        if d.min() < 0:
            i = int(np.argmin(d))
            raise self.broke(verb, t, f"P has a negative variance, P[{i}, {i}] = {d[i]:.3g} "
                                      f"({self.names[i]})")
        return P

    def state(self, filt, verb, t):
        """x and P after a verb, checked (the cheap tests: ``x`` and ``P``), as float arrays."""
        x, P = self.read(filt, "x", verb, t), self.read(filt, "P", verb, t)
        if (type(x) is np.ndarray and type(P) is np.ndarray and x.dtype == P.dtype == np.float64
                and x.shape == (self.n,) and P.shape == (self.n, self.n)
                and math.isfinite(x.sum() + P.sum()) and P.diagonal().min() >= 0.0):
            return x, P  # (the common case, about 4 us; else the tests that say what is wrong)
        return self.x(filt, verb, t), self.P(filt, verb, t)

    def covariance(self, filt, verb, t):
        """P checked in full: as ``P``, and symmetric and positive semi-definite."""
        P = self.P(filt, verb, t)
        s = np.sqrt(P.diagonal())
        s[s == 0.0] = 1.0
        C = P / np.outer(s, s)
        asym = np.abs(C - C.T)
        if asym.max() > SYMMETRY_TOL:
            i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
            raise self.broke(verb, t, f"P is not symmetric: P[{i}, {j}] and P[{j}, {i}] "
                                      f"({self.names[i]}, {self.names[j]}) differ by "
                                      f"{asym[i, j]:.2g} of sqrt(P_ii P_jj) (at most "
                                      f"{SYMMETRY_TOL:g}; symmetrise P, docs/filters.md)")
        lam = np.linalg.eigvalsh(0.5 * (C + C.T))[0]
        if lam < -PSD_TOL:
            raise self.broke(verb, t, f"P is not positive semi-definite: its correlation matrix "
                                      f"has the eigenvalue {lam:.3g} (at least {-PSD_TOL:g})")
        return P

    def innovation(self, nu, m, t):
        """What ``update`` returned, checked: the innovation (m,), finite."""
        if nu is None:
            raise self.broke("update", t, f"returned None; it must return the innovation "
                                          f"z - H x, ({m},)")
        if _shape(nu) != (m,):
            raise self.broke("update", t, f"returned an innovation of shape {_shape(nu)}, "
                                          f"expected ({m},) (the measurement's rows)")
        nu = self.floats(nu, "update", t, "the innovation")
        if not math.isfinite(nu.sum()):
            raise self.broke("update", t, f"returned an innovation not finite in row {_first_bad(nu)}")
        return nu

    def correction(self, fb, t):
        """What ``feedback`` returned, checked: (n,), finite."""
        if _shape(fb) != (self.n,):
            raise self.broke("feedback", t, f"returned shape {_shape(fb)}, expected ({self.n},)")
        fb = self.floats(fb, "feedback", t, "the correction")
        if not math.isfinite(fb.sum()):
            raise self.broke("feedback", t, f"returned a correction not finite in state "
                                            f"{self._state(_first_bad(fb))}")
        return fb

    def innovation_covariance(self, S, m, t):
        """The filter's own S, checked: (m, m), finite."""
        if _shape(S) != (m, m):
            raise self.broke("S", t, f"has shape {_shape(S)}, expected ({m}, {m})")
        S = self.floats(S, "S", t, "S")
        if not np.isfinite(S).all():
            raise self.broke("S", t, "is not finite")
        return S


def _first_bad(a):
    """The flat index of a's first entry that is not finite."""
    return int(np.flatnonzero(~np.isfinite(a.ravel()))[0])
