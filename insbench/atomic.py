"""Atomic files: a file is there whole or not at all.

Every file insbench writes (results, reports, figures, recordings) goes through
:func:`write_atomic`: written under a temporary name beside its destination
(``.<name>.tmp<pid>``), then renamed over it, so a reader, a crash or an interrupt never
sees half a file.  A writer that dies leaves only its temporary, which
:func:`remove_temporaries` clears (called by a folder's owner only: see
``runs.storage.FolderLock``).
"""

import os
from pathlib import Path

from insbench.errors import WriteFailure

#: the names of the temporaries :func:`write_atomic` writes (a glob)
TEMPORARIES = ".*.tmp*"


def write_atomic(path, write):
    """Write ``path`` through ``write(tmp)`` to a temporary name, then rename it; on any
    failure (or interrupt) the temporary is removed and ``path`` is left as it was.  The
    system refusing the write (``OSError``: no space, no permission) is raised as
    ``errors.WriteFailure``, one line naming ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException as e:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        if isinstance(e, OSError):  # a full disk, a folder gone read-only: one line
            raise WriteFailure(f"cannot write {path}: {e.strerror or e}") from None
        raise


def remove_temporaries(folder):
    """Remove the temporaries of dead writers in ``folder`` (not below it); returns their
    names.  Only the folder's owner may call this: every temporary it finds is stale."""
    folder = Path(folder)
    gone = []
    if folder.is_dir():
        for f in folder.glob(TEMPORARIES):
            if f.is_file():
                f.unlink(missing_ok=True)
                gone.append(f.name)
    return gone
