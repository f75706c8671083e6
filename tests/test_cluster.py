"""The Dask backend against real clusters on 127.0.0.1: a distributed.LocalCluster of 2 worker
processes, and a scheduler and a worker started as `dask scheduler` / `dask worker`
subprocesses. Outputs must be byte-identical to a local run, also when a worker is killed
mid-study; a lost scheduler ends the run with one line and a resumable cache.

Every process started here is stopped in a finalizer, whatever the test's outcome."""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_runs import files, run
from distributed import Client, LocalCluster

from ujstab import cli

SWEEP = """name = "tiny"
[model]
zeta = 0.01
[sweep]
omega = [0.3, 5.0, 30]
alpha = [0.1, 1.0, 8]
"""
STUDY = """name = "vz"
[sweep]
omega = [0.3, 5.0, 24]
alpha = [0.1, 1.0, 8]
[vary]
zeta = [0.0, 0.01]
"""
BIN = Path(sys.executable).parent

PROGRESS = re.compile(r"^(\w+: )?\d+/\d+ points \(")  # compare names the chart


def error_lines(output):
    """The output's lines without the mesh-accuracy warning (a note, not an error) and the
    plain progress lines (stderr is not a terminal here)."""
    return [line for line in output.strip().splitlines()
            if not line.startswith("ujstab: warning:") and not PROGRESS.match(line)]


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, worker_dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """The configs and their local (reference) outputs."""
    root = tmp_path_factory.mktemp("cluster")
    (root / "tiny.toml").write_text(SWEEP)
    (root / "vz.toml").write_text(STUDY)
    assert run("sweep", root / "tiny.toml", "--out", root / "local", "--jobs", 1).exit_code == 0
    return root


@pytest.fixture(scope="module")
def local_study(inputs):
    """The study's local (reference) outputs."""
    assert run("study", inputs / "vz.toml", "--out", inputs / "local_study",
               "--jobs", 1).exit_code == 0
    return inputs / "local_study"


def test_sweep_on_a_local_cluster_is_byte_identical(cluster, inputs, tmp_path, monkeypatch):
    """Same bytes as the local run, and the progress reports count the cluster's tasks."""
    reports = []

    class Recorder:
        tty = False

        def __call__(self, done, total):
            reports.append((done, total))

    monkeypatch.setattr(cli, "_Progress", Recorder)
    result = run("sweep", inputs / "tiny.toml", "--out", tmp_path,
                 "--scheduler", cluster.scheduler_address)
    assert result.exit_code == 0, result.output
    assert "Dask cluster" in result.output and "2 workers" in result.output
    assert files(tmp_path) == files(inputs / "local")
    points = 30 * 8  # tiny.toml: 4 tasks of 2 rows x 30 Ω
    assert reports == [(60 * k, points) for k in range(1, 5)]


@pytest.mark.parametrize("option, env, config, expected", [
    (None, None, None, None),
    (None, None, "tcp://c:3", "tcp://c:3"),
    (None, "tcp://e:2", "tcp://c:3", "tcp://e:2"),
    ("tcp://o:1", "tcp://e:2", "tcp://c:3", "tcp://o:1"),
    ("local", "tcp://e:2", "tcp://c:3", None),
])
def test_scheduler_comes_from_option_then_environment_then_config(monkeypatch, option, env,
                                                                   config, expected):
    from ujstab.backends import DaskBackend, LocalBackend
    from ujstab.cli_study import backend_for
    from ujstab.config import ComputeSpec

    if env is None:
        monkeypatch.delenv("UJSTAB_SCHEDULER", raising=False)
    else:
        monkeypatch.setenv("UJSTAB_SCHEDULER", env)
    backend = backend_for(option, None, ComputeSpec(config), "c.toml")
    if expected is None:
        assert isinstance(backend, LocalBackend) and backend.jobs == 2
    else:
        assert isinstance(backend, DaskBackend) and backend.address == expected


@pytest.mark.heavy
def test_study_survives_a_killed_worker(cluster, inputs, local_study, tmp_path, monkeypatch):
    """SIGKILL one busy worker after the first task is back: the scheduler reruns its tasks
    on the other (and the restarted) worker, and the outputs do not change."""
    client = Client(cluster.scheduler_address, set_as_default=False)
    killed = []

    class KillOnce:
        tty = False

        def __call__(self, done, total):
            if killed:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            pids = client.run(os.getpid, workers=busy[:1])
            for pid in pids.values():
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

    monkeypatch.setattr(cli, "_Progress", KillOnce)
    try:
        result = run("study", inputs / "vz.toml", "--out", tmp_path,
                     "--scheduler", cluster.scheduler_address)
    finally:
        client.close()
    assert result.exit_code == 0, result.output
    assert killed, "no worker was busy to be killed"
    assert files(tmp_path) == files(local_study)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def processes():
    """Start processes in their own session; kill every one of them afterwards."""
    started = []

    def start(*args):
        proc = subprocess.Popen([str(a) for a in args], start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)


@pytest.mark.heavy
def test_subprocess_scheduler_worker_then_lost_scheduler(inputs, tmp_path, processes,
                                                         monkeypatch):
    """`dask scheduler` + `dask worker` on free ports, reached through $UJSTAB_SCHEDULER: same
    bytes as the local run. Then the scheduler is killed mid-run: one line, exit 1, and the
    kept tasks let `--resume` finish locally with the same bytes."""
    info = tmp_path / "scheduler.json"
    scheduler = processes(BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port",
                          _free_port(), "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                          "--scheduler-file", info)
    processes(BIN / "dask", "worker", "--scheduler-file", info, "--host", "127.0.0.1",
              "--nworkers", 1, "--nthreads", 1, "--no-dashboard", "--dashboard-address",
              "127.0.0.1:0", "--death-timeout", 30)
    deadline = time.monotonic() + 60
    while not info.exists():
        assert time.monotonic() < deadline and scheduler.poll() is None, "no scheduler"
        time.sleep(0.05)
    address = json.loads(info.read_text())["address"]
    with Client(address, set_as_default=False, timeout=30) as client:
        client.wait_for_workers(1, timeout=60)

    env = {"UJSTAB_SCHEDULER": address}
    result = run("sweep", inputs / "tiny.toml", "--out", tmp_path / "remote", env=env)
    assert result.exit_code == 0, result.output
    assert address in result.output
    assert files(tmp_path / "remote") == files(inputs / "local")

    class KillScheduler:
        tty = False
        calls = 0

        def __call__(self, done, total):
            KillScheduler.calls += 1
            if KillScheduler.calls == 1:
                os.killpg(scheduler.pid, signal.SIGKILL)

    monkeypatch.setattr(cli, "_Progress", KillScheduler)
    out = tmp_path / "lost"
    result = run("sweep", inputs / "tiny.toml", "--out", out, env=env)
    assert result.exit_code == 1, result.output
    lines = error_lines(result.output)
    assert len(lines) == 1 and "lost the Dask scheduler" in lines[0] and "--resume" in lines[0]
    assert "Traceback" not in result.output
    assert not (out / "tiny.png").exists()
    monkeypatch.undo()
    result = run("sweep", inputs / "tiny.toml", "--out", out, "--resume", "--scheduler",
                 "local")
    assert result.exit_code == 0, result.output
    assert files(out) == files(inputs / "local")


def test_unreachable_scheduler_is_one_line(inputs, tmp_path):
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        result = run("sweep", inputs / "tiny.toml", "--out", tmp_path, "--scheduler",
                     f"tcp://127.0.0.1:{_free_port()}")
    assert result.exit_code == 1
    lines = error_lines(result.output)
    assert len(lines) == 1 and "cannot reach the Dask scheduler" in lines[0], result.output
    assert list(tmp_path.iterdir()) == []


def test_without_dask_the_scheduler_option_says_what_to_install(inputs, tmp_path,
                                                                 monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed → ImportError
    start = time.perf_counter()
    result = run("sweep", inputs / "tiny.toml", "--out", tmp_path / "o", "--scheduler",
                 "tcp://127.0.0.1:8786")
    assert time.perf_counter() - start < 5  # at once, before any work
    assert result.exit_code == 2
    lines = error_lines(result.output)
    assert len(lines) == 1 and "pip install 'ujstab[dask]'" in lines[0], result.output
    assert "--scheduler" in lines[0]
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []


@pytest.mark.parametrize("where", ["option", "env", "config"])
def test_bad_scheduler_address_names_its_source(inputs, tmp_path, where):
    conf = inputs / "tiny.toml"
    args, env, needle = [], None, "option '--scheduler'"
    if where == "option":
        args = ["--scheduler", "localhost"]
    elif where == "env":
        env, needle = {"UJSTAB_SCHEDULER": "tcp://h:99999"}, "UJSTAB_SCHEDULER"
    else:
        conf = tmp_path / "c.toml"
        conf.write_text(SWEEP + '[compute]\nscheduler = "h:1"\n')
        needle = "compute.scheduler"
    result = run("sweep", conf, "--out", tmp_path / "o", *args, env=env)
    assert result.exit_code == 2
    lines = error_lines(result.output)
    assert len(lines) == 1 and needle in lines[0] and "tcp://host:port" in lines[0]


def test_a_worker_with_other_versions_refuses_to_compute():
    from ujstab.backends import EnvironmentMismatchError, _call_checked, environment

    other = dict(environment(), numpy="0.0")
    with pytest.raises(EnvironmentMismatchError, match="numpy"):
        _call_checked(other, int, ("1",))
    assert _call_checked(environment(), int, ("1",)) == 1
