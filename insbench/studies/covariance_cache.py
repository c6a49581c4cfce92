"""A results folder's covariance analysis, kept for the next report.

A Table 4 report (``table4.table4_report``, run by ``table4`` and ``report``) draws each
row's covariance analysis; it is kept in the row's results folder, ``covariance.npz``
(every array of the ``CovarianceResult`` in full: a load gives the same numbers; with the
fine alignment's attitude sigmas, ``AlignmentSigmas``, that its recording draws), under a
key (``key``) of the scenario's run identity, the alignment model and the
digest of insbench's own sources (``sources_sha256``), so that a rerun or a resumed
``table4`` computes none twice and a changed insbench never reads one it did not compute.
"""

from dataclasses import dataclass
import functools
import hashlib
import json
from pathlib import Path
import zipfile

import numpy as np

from insbench.atomic import write_atomic
from insbench.errors import WriteFailure

#: a results folder's cached covariance analysis (``save``): what a report draws
#: from it, so that a rerun or a resumed ``table4`` does not compute it again
FILE = "covariance.npz"
FORMAT = 2


@dataclass
class AlignmentSigmas:
    """What a recording draws of the fine alignment's ``alignment.FilterSequence``: the
    update times t (J,) [s] and, after each update, the filter's own 1-sigma attitude
    errors and the true ones' (J, 3) [rad]."""
    t: np.ndarray
    attitude_sigma: np.ndarray
    true_attitude_sigma: np.ndarray


@functools.lru_cache(maxsize=1)
def sources_sha256(package=Path(__file__).resolve().parents[1]):
    """sha256 of every source file of the insbench package (path and bytes): part of the
    key of a cached result, so that a changed insbench never reads a covariance it did not
    compute (also the stamp of the test suite's numba cache)."""
    digest = hashlib.sha256()
    for path in sorted(Path(package).rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def key(sc, alignment="filter"):
    """The identity of ``sc``'s covariance analysis: its run identity (every setting that
    changes a number; ``Scenario.run_identity``), the alignment model and insbench's own
    sources (``sources_sha256``)."""
    text = f"covariance:{FORMAT}:{alignment}:{sc.run_identity()}:{sources_sha256()}"
    return hashlib.sha256(text.encode()).hexdigest()


def save(out, key, cres, seq=None):
    """Write ``cres`` (``covariance.CovarianceResult``) and the attitude sigmas of the
    alignment's ``seq`` (``alignment.FilterSequence`` or ``AlignmentSigmas``; None: none)
    under ``key`` into ``out`` (``FILE``; every array in full, so a load gives the same
    numbers)."""
    times = sorted(cres.P_full)
    meta = np.array(json.dumps({"format": FORMAT, "key": key, "n": cres.layout.n,
                                "blocks": [list(b) for b in cres.layout.blocks]}))
    full = np.array([cres.P_full[t] for t in times]).reshape(len(times), cres.layout.n, cres.layout.n)

    def write(p):
        with open(p, "wb") as f:
            aligned = {} if seq is None else dict(
                align_t=seq.t, align_sigma=seq.attitude_sigma, align_true_sigma=seq.true_attitude_sigma)
            np.savez(f, meta=meta, t=cres.t, P_ne=cres.P_ne, var_v=cres.var_v,
                     var_phi=cres.var_phi, full_t=np.array(times, dtype=float), full_P=full, **aligned)
    write_atomic(Path(out) / FILE, write)


def keep(out, key, cres, seq=None):
    """``save``, for the next report; a folder that takes no more is left alone (a cache:
    the next report computes it again)."""
    try:
        save(out, key, cres, seq)
    except WriteFailure:
        pass


def holds(out, key):
    """Whether ``out`` holds a covariance cached under ``key`` (its label read, not its
    arrays)."""
    return _read(out, key, arrays=False) is not None


def load(out, key):
    """(the ``CovarianceResult``, its ``AlignmentSigmas`` or None) cached in ``out`` under
    ``key``, else None (none there, of another key, or unreadable: it is computed again)."""
    return _read(out, key, arrays=True)


def _read(out, key, arrays):
    from insbench.estimation.covariance import CovarianceResult
    from insbench.estimation.errormodel import StateLayout
    try:
        with np.load(Path(out) / FILE, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != FORMAT or meta.get("key") != key:
                return None
            if not arrays:
                return True
            layout = StateLayout(tuple((str(b), int(a), int(n)) for b, a, n in meta["blocks"]),
                                 int(meta["n"]))
            full = dict(zip(z["full_t"].tolist(), z["full_P"]))
            seq = (AlignmentSigmas(z["align_t"], z["align_sigma"], z["align_true_sigma"])
                   if "align_t" in z.files else None)
            return CovarianceResult(z["t"], z["P_ne"], z["var_v"], z["var_phi"], layout, full), seq
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError):
        return None
