"""Which filter a run drives: a scenario's ``filter.type`` (or ``--filter``) to a factory.

"eskf" is the closed-loop error-state filter (``ErrorStateKF``, on the runner's compiled
path: ``filters.runs_compiled``); "ekf"
the total-state EKF (``estimation.ekf.TotalStateEKF``); anything else names a user's
``estimation.filters.NavigationFilter`` subclass as "package.module:Class" (imported with
the working directory on the path) or "path/to/file.py:Class" (a file, relative to the
working directory: ``insbench.plugins``).  The class is called as ``Class(layout, P0, fed_back)`` once per run.
Worker processes resolve the name themselves, so a file must be reachable from theirs.
"""

import inspect

from insbench import plugins
from insbench.errors import UserError
from insbench.estimation import ekf, filters


class FilterChoiceError(UserError, ValueError):
    """A filter name that does not resolve to a filter class; the message is one line."""


def factory(name):
    """The filter class of ``name`` (see the module docstring): "eskf" the ``ErrorStateKF``
    (compiled: ``filters.runs_compiled``), "ekf" the ``TotalStateEKF``, else the user's."""
    if name == "eskf":
        return filters.ErrorStateKF
    if name == "ekf":
        return ekf.TotalStateEKF
    where, _, cls_name = name.rpartition(":")
    if not where or not cls_name:
        raise FilterChoiceError(f"{name!r}: expected eskf, ekf, module:Class or file.py:Class")
    try:
        module = plugins.imported(where)
    except plugins.ImportFailed as e:  # its own code failed: say which filter
        raise FilterChoiceError(f"{name!r}: {e}") from None
    except plugins.PluginError as e:  # no such file: the message names it
        raise FilterChoiceError(str(e)) from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise FilterChoiceError(f"{name!r}: {where!r} has no {cls_name!r}")
    if not (isinstance(cls, type) and issubclass(cls, filters.NavigationFilter)):
        raise FilterChoiceError(f"{name!r}: {cls_name} is not an "
                                f"insbench.estimation.filters.NavigationFilter subclass")
    if inspect.isabstract(cls):
        raise FilterChoiceError(f"{name!r}: {cls_name} does not implement "
                                f"{', '.join(sorted(cls.__abstractmethods__))} (abstract in "
                                f"NavigationFilter)")
    return cls
