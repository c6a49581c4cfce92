"""A user's module, named in a scenario or on the command line: a filter's ("module:Class",
``runs.filter_choice``) or an aid plug-in's (``aiding.plugins``, ``runs.aid_registry``).

``where`` is a dotted module importable with the working directory on the path
("package.module") or a Python file ("path/to/file.py", relative to the working directory
or absolute).  A file is imported once per process under a name of its own; worker
processes import it themselves, so it must be reachable from theirs.
"""

import contextlib
import importlib
import importlib.util
import io
import os
from pathlib import Path
import sys

from insbench.errors import UserError


class PluginError(UserError, ValueError):
    """A user's module that cannot be found or imported; the message is one line."""


class ImportFailed(PluginError):
    """The user's module was found, and its own code failed while it was imported."""


def module(where):
    """The module ``where`` (see the module docstring); PluginError if there is no such file.
    An exception raised by the module's own code while it is imported propagates."""
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise PluginError(f"{where!r}: no such file (paths are relative to the working "
                              f"directory, {os.getcwd()})")
        key = "insbench_user_module_" + str(abs(hash(str(path.resolve()))))
        if key not in sys.modules:
            spec = importlib.util.spec_from_file_location(key, path)
            mod = importlib.util.module_from_spec(spec)
            sys.modules[key] = mod
            try:
                spec.loader.exec_module(mod)
            except BaseException:
                del sys.modules[key]
                raise
        return sys.modules[key]
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    return importlib.import_module(where)


def imported(where):
    """``module(where)``, any failure of the import said in one line as a PluginError.

    The module is imported with ``sys.argv = [where]`` (none of insbench's command line: a
    module that parses its arguments at import finds none) and its standard error held back
    while it imports: a module that fails or exits at import (``sys.exit``, an argparse
    usage error) is one line, its own last line of stderr in it; one that imports is
    given its stderr back, as written."""
    argv, err = sys.argv, io.StringIO()
    try:
        sys.argv = [where]
        with contextlib.redirect_stderr(err):
            mod = module(where)
    except PluginError:
        raise
    except (Exception, SystemExit) as e:  # the user's module failed (or exited) at import: say why
        said = [line for line in err.getvalue().splitlines() if line.strip()]
        why = str(e).splitlines()[0] if str(e) else ""
        raise ImportFailed(f"cannot import {where!r} ({type(e).__name__}: {why}"
                           + (f"; it wrote: {said[-1].strip()}" if said else "") + ")") from None
    finally:
        sys.argv = argv
    sys.stderr.write(err.getvalue())
    return mod
