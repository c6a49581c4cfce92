import os
from pathlib import Path
import socket
import subprocess
import sys

import pytest
import yaml

from insbench import scenario, units as u
from insbench.truth.motions import table4_motions  # noqa: F401  (used by the tests)

LAT = 36.0 * u.DEG  # the paper's latitude


@pytest.fixture
def lat():
    return LAT


def tiny_scenario(tmp_path, runs=6, nav_h=12.0, rate=100.0, batch=1, align_h=0.25):
    """Table 4 row 3 shortened (and written to ``tmp_path/tiny.yaml``): (Scenario, path)."""
    root = Path(__file__).resolve().parent.parent
    sc = scenario.load(root / "scenarios/table4/row3_turn90_every_2h.yaml")
    sc = sc.model_copy(update={
        "imu": sc.imu.model_copy(update={"rate_hz": rate}),
        "navigation": sc.navigation.model_copy(update={"duration_h": nav_h}),
        "alignment": sc.alignment.model_copy(update={"duration_h": align_h}),
        "analysis": sc.analysis.model_copy(update={"runs": runs, "batch_runs": batch}),
    })
    path = Path(tmp_path) / "tiny.yaml"
    path.write_text(yaml.safe_dump(sc.model_dump(mode="json")))
    return sc, path


def dask_processes(root):
    """An external dask scheduler on a free loopback port and one worker under its nanny, as
    processes: (address, scheduler Popen, nanny Popen).  The caller kills both."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    address = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet)
    nanny = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                              "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], **quiet)
    return address, sched, nanny
