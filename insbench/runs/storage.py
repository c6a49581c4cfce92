"""A results folder: one owner at a time, atomic writes, batch files keyed by run.

Layout of ``out/``::

    .lock                      held (flock) by the command that owns the folder, there only
                               while it does; holds its PID, start time and command line
    scenario.yaml              the scenario of the last command (its full sha256 in
    scenario.sha256            scenario.sha256), and its run identity in run_identity.sha256
    run_identity.sha256        (what makes run i's numbers: ``Scenario.run_identity``)
    runs/batch_<a>_<b>.npz     runs a..b: arrays, meta (format, run identity, checksum)
    runs.parquet, envelopes.parquet, summary.json, recording.rrd
    covariance.npz             the covariance analysis a report drew, keyed by its identity
                               (``studies.covariance_cache``): a resumed table4 reads it

Ownership: :class:`FolderLock` takes an exclusive ``flock`` on ``.lock`` before anything
is written; the kernel releases it when the owner dies, however it dies.  A second
command is refused with the owner's PID and start time.  The owner removes temporary
files (``.*.tmp<pid>``) left by dead writers when it takes the folder: only the owner
writes, so every temporary file it finds is stale.

Batches are keyed by run, not by split: :func:`scan` reads every sound batch file (each
verified by its checksum, one at a time), :func:`select` keeps a set of files that covers
each run id at most once (the files that cover the most runs first), and the runs no file
covers are computed.  A rerun with another worker count or ``batch_runs`` reuses every
finished run; raising ``runs`` computes only the new ones; lowering it uses the first N.
"""

import functools
import fcntl
import hashlib
import json
import os
from pathlib import Path
import sys
import time
import zipfile

import numpy as np

from insbench.errors import UserError, WriteFailure
from insbench.atomic import remove_temporaries, write_atomic

FORMAT = 5  #: batch file format (3: keyed by the run identity; 4: aided runs hold their bias errors;
#: 5: "eskf" linearises at its estimate, a format-4 run of it was the truth-linearised filter's)
#: arrays of a batch shared by its runs (every other array has one row per run)
SHARED = ("t", "truth_lat", "truth_lon", "align_t")
#: memory [bytes] for one epoch chunk of one series over all runs, when summaries read the
#: batch files (``summary.summarise``); its statistics need about one more chunk
CHUNK_BYTES = 64 * 2**20


class OutputError(UserError, RuntimeError):
    """The output directory cannot be used (one-line message)."""


# ------------------------------------------------------------------ ownership

class FolderLock:
    """Exclusive ownership of a results folder while this object is held (or the process
    lives).  Creating it creates the folder and takes the lock, or raises OutputError
    naming the owner.

    The lock file ``.lock`` exists only while the folder is owned: the owner removes it as
    it lets go (while still holding the flock), so a command that refuses, or finishes,
    leaves none behind.  A taker that wins the flock on a file its owner has just removed
    (opened before the removal) sees that the path no longer names its file and tries
    again: two owners never hold one folder (``_take``)."""

    #: how many times a taker tries again when the lock file it won was removed meanwhile
    RETRIES = 20

    def __init__(self, out):
        self.out = Path(out)
        self.path = self.out / ".lock"
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"{self.out}: cannot write the results: {e.strerror or e}") from None
        self.fd = self._take()
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, json.dumps({"pid": os.getpid(), "started": time.strftime(
            "%Y-%m-%d %H:%M:%S %Z"), "command": " ".join(sys.argv)[:300]}).encode(), 0)
        for d in (self.out, self.out / "runs"):
            remove_temporaries(d)

    def _take(self):
        for _ in range(self.RETRIES):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise OutputError(f"{self.out}: cannot write the results: {e.strerror or e}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = os.pread(fd, 4096, 0).decode(errors="replace")
                os.close(fd)
                raise OutputError(f"{self.out}: in use by another insbench command ({_owner(owner)}); "
                                  f"wait for it to finish or choose another --out") from None
            if _same_file(fd, self.path):
                return fd
            os.close(fd)  # its owner removed it as it let go: take the new one
        raise OutputError(f"{self.out}: the lock file keeps changing; another program is "
                          f"taking and leaving the folder")

    def release(self):
        if self.fd is not None:
            if _same_file(self.fd, self.path):
                self.path.unlink(missing_ok=True)  # (still held: no taker can win it now)
            os.close(self.fd)  # closing the descriptor releases the flock
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def _same_file(fd, path):
    """Whether ``path`` still names the open file ``fd``."""
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _owner(text):
    try:
        d = json.loads(text)
        return f"PID {d['pid']}, started {d['started']}"
    except (ValueError, KeyError, TypeError):
        return "owner unknown"


# ------------------------------------------------------------------ the scenario of a folder

def prepare(out: Path, sc, force=False):
    """Record ``sc`` as the folder's scenario (the caller owns the folder).  A folder holding
    results of another run identity is refused unless ``force``, which removes its batches.
    Returns the run identity."""
    ident = sc.run_identity()
    marker = out / "run_identity.sha256"
    if marker.exists():
        old = marker.read_text().strip()
        if old != ident and not force:
            raise OutputError(f"{out}: holds results of another scenario (run identity "
                              f"{old[:12]}, this one {ident[:12]}); choose another --out or "
                              f"pass --force")
        if old != ident:
            for f in (out / "runs").glob("batch_*.npz"):
                f.unlink()
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
        write_atomic(out / "scenario.yaml", lambda p: p.write_text(scenario_yaml(sc)))
        write_atomic(out / "scenario.sha256", lambda p: p.write_text(sc.sha256() + "\n"))
        write_atomic(marker, lambda p: p.write_text(ident + "\n"))
    except OSError as e:
        raise OutputError(f"{out}: cannot write the results: {e.strerror or e}") from None
    except WriteFailure as e:  # before any work: the output location's fault, exit 2
        raise OutputError(str(e)) from None
    return ident


def scenario_yaml(sc):
    import yaml
    return yaml.safe_dump(sc.model_dump(mode="json"), sort_keys=False)


def load_scenario(out: Path):
    """The scenario stored in ``out``, checked against its run identity (OutputError)."""
    from insbench.scenario import load, ScenarioError
    try:
        sc = load(out / "scenario.yaml")
    except ScenarioError as e:
        raise OutputError(f"{out}: no results here ({e})") from None
    marker = out / "run_identity.sha256"
    if not marker.is_file() or marker.read_text().strip() != sc.run_identity():
        raise OutputError(f"{out}: scenario.yaml does not match run_identity.sha256; rerun "
                          f"`insbench run` to rebuild the results")
    return sc


# ------------------------------------------------------------------ batch files

def checksum(arrays):
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(k.encode())
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    return h.hexdigest()


def batch_path(out: Path, ids):
    return out / "runs" / f"batch_{ids[0]:06d}_{ids[-1]:06d}.npz"


def save_batch(out: Path, result, ident):
    """Write one batch (uncompressed, so that its arrays can be memory-mapped)."""
    meta = np.array(json.dumps({"format": FORMAT, "run_identity": ident,
                                "checksum": checksum(result)}))

    def write(p):
        with open(p, "wb") as f:
            np.savez(f, meta=meta, **result)
    write_atomic(batch_path(out, list(result["run"])), write)


def load_batch(path: Path, ident):
    """The batch's arrays (all in memory), or None if unreadable, damaged or of another run
    identity (checked by :func:`verify`)."""
    if verify(path, ident) is None:
        return None
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k != "meta"}


def verify(path: Path, ident, block=16 * 2**20):
    """The run ids of a sound batch file of this run identity, else None.  The checksum is
    taken over memory-mapped arrays, ``block`` bytes at a time: memory does not grow with
    the batch."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            keys = sorted(k for k in z.files if k != "meta")
            ids = [int(i) for i in z["run"]]
        if meta.get("format") != FORMAT or meta.get("run_identity") != ident:
            return None
        h = hashlib.sha256()
        for k in keys:
            h.update(k.encode())
            m = mapped(path, k)
            raw = m.reshape(-1).view(np.uint8) if m.size else np.empty(0, np.uint8)
            for a in range(0, raw.size, block):
                h.update(raw[a:a + block])
            del m, raw  # unmapped: its pages leave this process
    except Exception:
        return None
    return ids if h.hexdigest() == meta.get("checksum") else None


def scan(out: Path, ident):
    """{path: run ids} of the sound batch files in ``out/runs`` (each verified)."""
    found = {}
    for f in sorted((out / "runs").glob("batch_*.npz")):
        ids = verify(f, ident)
        if ids is not None:
            found[f] = ids
    return found


def complete(out: Path, sc, selected, missing):
    """``selected`` (as ``select`` returns it) if no run of ``sc`` is ``missing``, else
    OutputError, one line: how many runs the folder holds and how to complete them (what
    reads results whole, ``record``, ``report``, ``export``, refuses a part of them)."""
    if missing:
        raise OutputError(f"{out}: the batch files hold {sc.analysis.runs - len(missing)} of "
                          f"{sc.analysis.runs} runs; complete them with `insbench run "
                          f"{Path(out) / 'scenario.yaml'} --out {out}`")
    return selected


def select(found, runs):
    """Batch files covering each run id in ``0..runs-1`` at most once, and the ids none covers.

    Files are taken by the number of wanted runs they hold, most first (ties: the lower
    first id), skipping any that overlaps one already taken.  Returns ([(path, ids)] in run
    order, each ids list cut to the wanted runs, sorted missing ids)."""
    wanted = set(range(runs))
    taken, covered = [], set()
    order = sorted(found.items(), key=lambda kv: (-len(wanted.intersection(kv[1])), kv[1][0]))
    for path, ids in order:
        use = [i for i in ids if i in wanted]
        if use and not covered.intersection(ids):
            taken.append((path, use))
            covered.update(ids)
    taken.sort(key=lambda t: t[1][0])
    return taken, sorted(wanted - covered)


@functools.lru_cache(maxsize=256)
def _members(path, mtime_ns, size):
    """{member: (dtype, shape, fortran order, data offset), or None if compressed} of a batch
    file as it is on disk (keyed by its modification time and size: a batch file is replaced
    whole, by a rename), each array's header read once."""
    with zipfile.ZipFile(path) as z:
        infos = z.infolist()
    out = {}
    with open(path, "rb") as f:
        for info in infos:
            if info.compress_type != zipfile.ZIP_STORED:
                out[info.filename] = None
                continue
            f.seek(info.header_offset)
            local = f.read(30)
            name_len = int.from_bytes(local[26:28], "little")
            extra_len = int.from_bytes(local[28:30], "little")
            f.seek(info.header_offset + 30 + name_len + extra_len)
            fmt = np.lib.format
            version = fmt.read_magic(f)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, fortran, dtype = read(f)
            out[info.filename] = (dtype, shape, fortran, f.tell())
    return out


def mapped(path: Path, key):
    """One array of a batch file, memory-mapped read-only (np.savez stores members
    uncompressed): slicing it reads only the pages it touches."""
    st = os.stat(path)
    members = _members(str(path), st.st_mtime_ns, st.st_size)
    if f"{key}.npy" not in members:
        raise KeyError(f"{path}: no array {key!r}")
    if members[f"{key}.npy"] is None:
        raise ValueError(f"{path}: {key} is compressed")
    dtype, shape, fortran, offset = members[f"{key}.npy"]
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape,
                     order="F" if fortran else "C")


def run_ranges(ids):
    """'0-31, 40-47' for the run ids ``ids``."""
    ids = sorted(ids)
    out, start = [], None
    for a, b in zip(ids, ids[1:] + [None]):
        start = a if start is None else start
        if b != a + 1:
            out.append(f"{start}" if start == a else f"{start}-{a}")
            start = None
    return ", ".join(out)


# ------------------------------------------------------------------ checks before any work

def check_output_dir(out):
    """Refuse, before any work, an output directory that cannot be created or written:
    ``out`` must be a directory or not exist, and its nearest existing ancestor a writable
    directory in which a folder can be made (``_probe``).  Raises OutputError (one line);
    leaves nothing behind."""
    out = Path(out)
    try:
        path = out.resolve()
    except (OSError, RuntimeError) as e:
        raise OutputError(f"{out}: cannot resolve the output directory ({e})") from None
    if path.exists() and not path.is_dir():
        raise OutputError(f"{out}: exists and is not a directory")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{out}: cannot create the output directory: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{out}: cannot create the output directory: {parent} is not writable")
    _probe(out, parent)


def _probe(out, parent):
    """Make and remove an empty folder in ``parent``: what ``os.access`` cannot tell (a
    read-only or virtual file system such as /proc, where even root cannot create files)
    refused before any work, and nothing left behind."""
    import tempfile
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".insbench-probe-", dir=parent))
    except OSError as e:
        raise OutputError(f"{out}: cannot create the output directory in {parent}: "
                          f"{e.strerror or e}") from None
