"""The failures insbench reports to a user, each with its exit status.

Every module raises its own kind (``ScenarioError``, ``OutputError``, ...); each kind is one
of the classes below, and the command line turns any of them into one line on stderr and
the class's exit status, in one handler (``cli.main``):

====================  =====  ==========================================================
class                 exit   what happened
====================  =====  ==========================================================
``UserError``         2      the user's input (a file, a field, an option) is not what is
                             expected; the message names it and what was expected
``NumericalFailure``  3      the arithmetic broke (a covariance not positive, a filter's
                             innovation covariance not finite); nothing wrong with the input
``FinishingFailure``  4      a step after the Monte-Carlo (a report, a recording) failed;
                             the results are complete on disk
``FilterFailure``     5      a filter the runner drives raised, broke its contract
                             (``runs.filter_contract``) or exceeded its time limit; the
                             finished runs are kept, its traceback saved beside them
``WriteFailure``      6      a file could not be written once the work had begun (a full
                             disk, a folder made read-only); the finished runs are kept and
                             the same command resumes them
``Stopped``           130    interrupted (a signal, or a worker that went away); finished
                             runs are kept
====================  =====  ==========================================================

(exit 1 is a verdict: ``insbench check`` on a filter that fails it.)  A message is one line
and says where: ``where(...)`` prefixes the option or file field it came from.
"""


class InsbenchError(Exception):
    """A failure with a one-line message and an exit status (``exit_status``); ``word``
    says what kind it is on the line (``insbench run: error: ...``)."""

    exit_status = 1
    word = "error"

    def where(self, prefix):
        """The same error, its message prefixed by where it came from (``--reports``,
        ``scenario.yaml: outputs.dir``)."""
        e = BaseException.__new__(type(self))  # not through __init__: its own arguments
        e.args = (f"{prefix}: {self}",)
        vars(e).update(vars(self))
        return e


class UserError(InsbenchError):
    """The user's input is not what is expected: exit status 2."""

    exit_status = 2


class NumericalFailure(InsbenchError):
    """The arithmetic broke, not the input: exit status 3."""

    exit_status = 3
    word = "numerical failure"


class FinishingFailure(InsbenchError):
    """A step after the Monte-Carlo failed; the results are complete: exit status 4."""

    exit_status = 4


class FilterFailure(InsbenchError):
    """A driven filter raised, broke its contract or ran out of time: exit status 5."""

    exit_status = 5
    word = "filter failed"


class WriteFailure(InsbenchError):
    """A file could not be written once the work had begun (``atomic.write_atomic``): exit
    status 6.  (An output location refused before any work is a ``UserError``.)"""

    exit_status = 6


class Stopped(InsbenchError):
    """Interrupted; the finished runs are kept: exit status 130."""

    exit_status = 130
    word = "stopped"
