"""Which filter a run drives: a scenario's ``filter.type`` (or ``--filter``) to a factory.

"eskf" is the closed-loop error-state filter linearised at its own estimate
(``ErrorStateKF``, on the runner's compiled path: ``filters.runs_compiled``); "eskf_truth"
the same filter with its model along the truth (``TruthLinearisedKF``, the linear
covariance's reference, compiled, its gains shared over a batch); "ekf"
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
from insbench.scenario.schema import BUILT_IN_FILTERS, FILTER_CHOICES


class FilterChoiceError(UserError, ValueError):
    """A filter name that does not resolve to a filter class; the message is one line."""


#: the built-in filters by name (``scenario.schema.BUILT_IN_FILTERS``, the same names)
BUILT_IN = {"eskf": filters.ErrorStateKF, "eskf_truth": filters.TruthLinearisedKF,
            "ekf": ekf.TotalStateEKF}
assert tuple(BUILT_IN) == BUILT_IN_FILTERS


def factory(name):
    """The filter class of ``name`` (see the module docstring): a built-in one's
    (``BUILT_IN``), else the user's."""
    if name in BUILT_IN:
        return BUILT_IN[name]
    where, _, cls_name = name.rpartition(":")
    if not where or not cls_name:
        raise FilterChoiceError(f"{name!r}: expected {FILTER_CHOICES}")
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
