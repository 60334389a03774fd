"""``twr sweep --scheduler`` against a real cluster on this machine: ``dask scheduler`` and
``dask worker`` started as separate processes on 127.0.0.1, as on two machines."""

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
TWR = [sys.executable, "-m", "twr"]
# Short MuJoCo runs (0.5 s simulated, about 0.15 s of wall time each): a sweep of them
# lasts long enough to lose a worker in the middle, and these tests stay near a minute.
SWEEP = ["sweep", "paper-1", "--box", "4", "4", "--vary", "robot.speed=0:1", "--duration", "0.5"]
_TIMING = ("wall_time_s", "realtime_factor")
_START_S = 60.0  # a scheduler or worker that has not started by then is a failure


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """Ends a process started here and its children (its own session)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(10)


class Cluster:
    """A scheduler and workers, each its own process group, all killed at the end."""

    def __init__(self, tmp: Path) -> None:
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.tmp = tmp
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self._start(
            [BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
             "--dashboard-address", ":0"]
        )  # fmt: skip
        self._wait(lambda: socket.create_connection(("127.0.0.1", self.port), 1).close())

    def _start(self, args: list) -> subprocess.Popen:
        log = (self.tmp / f"proc-{len(self.procs)}.log").open("w")
        proc = subprocess.Popen(
            [str(a) for a in args], stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
        self.procs.append(proc)
        return proc

    def _wait(self, probe) -> None:
        deadline = time.monotonic() + _START_S
        while True:
            try:
                probe()
                return
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def add_worker(self) -> subprocess.Popen:
        proc = self._start(
            [BIN / "dask", "worker", self.address, "--nthreads", "1", "--nworkers", "1",
             "--dashboard-address", ":0", "--name", f"w{len(self.workers)}"]
        )  # fmt: skip
        self.workers.append(proc)
        return proc

    def wait_workers(self, count: int) -> None:
        from distributed import Client

        with Client(self.address, timeout="10s") as client:
            client.wait_for_workers(count, timeout=_START_S)

    def close(self) -> None:
        for proc in reversed(self.procs):
            _stop(proc)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.close()


def _rows(out: Path) -> list[dict]:
    with (out / "sweep.csv").open() as f:
        return [{k: v for k, v in r.items() if k not in _TIMING} for r in csv.DictReader(f)]


def _twr(*args, timeout=120.0) -> subprocess.CompletedProcess:
    return subprocess.run([*TWR, *args], capture_output=True, text=True, timeout=timeout)


def test_a_scheduler_s_workers_give_the_local_cluster_s_rows(cluster, tmp_path):
    cluster.add_worker()
    cluster.wait_workers(1)
    remote = _twr(*SWEEP, "--n", "12", "--out", tmp_path / "remote", "--scheduler", cluster.address)
    assert remote.returncode == 0, remote.stderr
    local = _twr(*SWEEP, "--n", "12", "--out", tmp_path / "local")
    assert local.returncode == 0, local.stderr
    rows = _rows(tmp_path / "remote")
    assert [r["run"] for r in rows] == [str(i) for i in range(12)]
    assert all(r["engine"] for r in rows)  # runs, not error rows
    assert rows == _rows(tmp_path / "local")  # CSV text: floats as repr, bit for bit
    assert f"on {cluster.address}" in remote.stdout


def test_a_worker_killed_mid_sweep_loses_no_run_and_duplicates_none(cluster, tmp_path):
    # Two workers; once rows arrive, one is killed with its nanny (SIGKILL to its group).
    # The scheduler runs its tasks on the other: every run comes back exactly once, with
    # the row the undisturbed local sweep gives.
    n = 40
    doomed = cluster.add_worker()
    cluster.add_worker()
    cluster.wait_workers(2)
    out = tmp_path / "remote"
    proc = subprocess.Popen(
        [*TWR, *SWEEP, "--n", str(n), "--out", out, "--scheduler", cluster.address],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + _START_S
        while time.monotonic() < deadline and proc.poll() is None:
            csv_path = out / "sweep.csv"
            if csv_path.exists() and csv_path.read_text().count("\n") > 5:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before a worker could be killed"
        os.killpg(doomed.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    rows = _rows(out)
    assert [r["run"] for r in rows] == [str(i) for i in range(n)]  # each once, in order
    assert all(r["engine"] for r in rows), [r["error"] for r in rows if r["error"]]
    local = _twr(*SWEEP, "--n", str(n), "--out", tmp_path / "local")
    assert local.returncode == 0, local.stderr
    assert rows == _rows(tmp_path / "local")


def test_an_unreachable_scheduler_is_one_line_and_nothing_written(tmp_path):
    # The client gives up connecting after CONNECT_TIMEOUT_S; _twr's timeout only guards
    # against a hang.
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    proc = _twr(*SWEEP, "--n", "2", "--out", tmp_path / "out", "--scheduler", address)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twr: error: --scheduler: cannot reach")
    assert address in lines[0]
    assert not (tmp_path / "out").exists()  # nothing written


@pytest.mark.parametrize(
    "args,field",
    [
        (["--workers", "0"], "--workers"),
        (["--run-timeout", "-1"], "--run-timeout"),
        (["--vary", "sensors.latency_ms=0:2", "--plant", "kinematic"], "--vary sensors"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args, field, tmp_path):
    proc = _twr(*SWEEP, "--n", "2", "--out", tmp_path / "out", *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"twr: error: {field}"), proc.stderr
    assert not (tmp_path / "out").exists()
