"""Resumable runs: the task cache OUT/.NAME.partial/ (ujstab/cache.py).

A sweep is stopped by Ctrl-C, SIGTERM, SIGKILL or a killed worker process after its first
task is cached; `--resume` then computes only the missing tasks, and the outputs are byte for
byte those of an uninterrupted run. Entries that do not check out are recomputed; without
--resume an existing cache is not used at all."""

import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from cli_runs import DPI, files, run

from ujstab.backends import LocalBackend, run_plans
from ujstab.cache import TaskCache, cache_dir, decode, encode, task_key
from ujstab.config import parse_config
from ujstab.sweep import compute_task, plan_sweep

SWEEP = """name = "slow"
[model]
zeta = 0.01
[sweep]
omega = [0.3, 5.0, 60]
alpha = [0.2, 1.0, 12]
"""
EXE = Path(sys.executable).parent / "ujstab"

@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The config and the outputs of an uninterrupted run."""
    root = tmp_path_factory.mktemp("resume")
    (root / "slow.toml").write_text(SWEEP)
    result = run("sweep", root / "slow.toml", "--out", root / "ref", "--jobs", 1)
    assert result.exit_code == 0, result.output
    return root


def _children(pid):
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _interrupted_run(config, out, jobs, stop):
    """Start `ujstab sweep` in a subprocess, call ``stop(proc)`` once its first task is in the
    cache, and return (exit code, stderr). The process is killed if anything goes wrong."""
    proc = subprocess.Popen([str(EXE), "sweep", str(config), "--out", str(out), "--jobs",
                             str(jobs), *map(str, DPI)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        cache = cache_dir(out, "slow")
        while not any(cache.glob("*.task")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no task was cached within 60 s"
            time.sleep(0.005)
        stop(proc)
        _, err = proc.communicate(timeout=30)
        return proc.returncode, err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        for child in _children(proc.pid):  # pragma: no cover - only after a failure
            os.kill(child, signal.SIGKILL)


def _kill_a_worker(proc):
    workers = [c for c in _children(proc.pid)
               if b"loky" in Path(f"/proc/{c}/cmdline").read_bytes()
               and b"resource_tracker" not in Path(f"/proc/{c}/cmdline").read_bytes()]
    assert workers, "no loky worker found"
    os.kill(workers[0], signal.SIGKILL)


STOPS = {
    "ctrl-c": (1, lambda p: p.send_signal(signal.SIGINT), 130),
    "sigterm": (1, lambda p: p.send_signal(signal.SIGTERM), 143),
    "sigkill": (1, lambda p: p.send_signal(signal.SIGKILL), -signal.SIGKILL),
    "killed worker": (2, _kill_a_worker, 1),
}


# SIGKILL of the main process is the hardest case (no handler runs); the others are heavy.
@pytest.mark.parametrize("how", [h if h == "sigkill" else pytest.param(h, marks=pytest.mark.heavy)
                                 for h in sorted(STOPS)])
def test_interrupted_sweep_resumes_to_the_same_bytes(reference, tmp_path, how):
    jobs, stop, code = STOPS[how]
    out = tmp_path / "out"
    returncode, err = _interrupted_run(reference / "slow.toml", out, jobs, stop)
    assert returncode == code, err
    if code > 0:  # the process could say something: one line, no traceback
        lines = [line for line in err.strip().splitlines()  # the mesh note is not an error,
                 if not line.startswith("ujstab: warning:")  # nor are plain progress lines
                 and not re.match(r"^\d+/\d+ points \(", line)]
        assert len(lines) == 1 and "--resume" in lines[0] and "Traceback" not in err, err
        assert lines[0].startswith("ujstab: interrupted" if code == 130 else
                                   "ujstab: terminated" if code == 143 else "ujstab: error: "), err
    assert not (out / "slow.png").exists() and not (out / "slow_grid.csv").exists()
    kept = len(list(cache_dir(out, "slow").glob("*.task")))
    assert 1 <= kept < 6, "the run was not interrupted half-way"

    result = run("sweep", reference / "slow.toml", "--out", out, "--jobs", 1, "--resume")
    assert result.exit_code == 0, result.output
    assert f"resuming: {kept} of 6 tasks" in result.output
    assert files(out) == files(reference / "ref")
    assert not cache_dir(out, "slow").exists(), "the cache must go after a complete run"


def _cached_plan():
    conf = parse_config({"name": "c", "sweep": {"omega": [0.5, 3.0, 6],
                                                 "alpha": [0.1, 0.5, 4]}})
    plan = plan_sweep(conf)
    return plan, compute_task(*plan.args(0))


def test_resumed_progress_is_told_the_cached_points(tmp_path):
    plan, output = _cached_plan()
    cache = TaskCache(tmp_path / "cache").open(resume=False)
    cache.store(plan, 0, output)
    told, reports = [], []
    run_plans([plan], LocalBackend(1), lambda done, total: reports.append(done), cache,
              started=lambda *counts: told.append(counts))
    assert told == [(1, len(plan.chunks), plan.points(0))]
    assert reports[0] == plan.points(0) and reports[-1] == plan.points(0) * len(plan.chunks)


def test_entries_round_trip_and_bad_ones_are_rejected(tmp_path):
    plan, output = _cached_plan()
    key = task_key(plan, 0)
    data = encode(key, output)
    back = decode(data, key, 2, 6)
    for (a, b) in zip(output, back):
        assert a[4] is not None and sorted(a[4]) == sorted(b[4])  # the forced response
        for x, y in zip([*a[:4], *a[4].values()], [*b[:4], *(b[4][k] for k in a[4])]):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 1
    assert decode(bytes(flipped), key, 2, 6) is None  # checksum
    assert decode(data[:-40] + data[-32:], key, 2, 6) is None  # truncated
    assert decode(data, task_key(plan, 1), 2, 6) is None  # another task's entry
    assert decode(data, key, 3, 6) is None  # wrong shape
    assert decode(b"", key, 2, 6) is None
    # an orbit task's rows also carry the orbit flags and the orbits' initial states (the
    # start of the continuation along α); an entry without the states (older code) is not
    # used. A chain's rows carry no response
    states = np.random.default_rng(3).normal(size=(2, 6, 4))
    orbit = [(*row[:4], {**row[4], "orbit": np.array(["converged"] * 6, "<U9"),
                         "state": states[k]}) for k, row in enumerate(output)]
    back = decode(encode(key, orbit), key, 2, 6)
    assert [list(r[4]["orbit"]) for r in back] == [["converged"] * 6] * 2
    assert all(r[4]["state"].tobytes() == s.tobytes() for r, s in zip(back, states))
    stateless = [(*row[:4], {k: v for k, v in row[4].items() if k != "state"}) for row in orbit]
    assert decode(encode(key, stateless), key, 2, 6) is None
    bare = [(*row[:4], None) for row in output]
    assert [r[4] for r in decode(encode(key, bare), key, 2, 6)] == [None, None]
    # rows of unequal length (parts of a row in an orbit task): each comes back whole
    parts = [tuple(x[:2] for x in output[0][:4]) + ({k: v[:2] for k, v in
                                                     output[0][4].items()},), output[1]]
    back = decode(encode(key, parts), key, 2, [2, 6])
    assert [len(r[0]) for r in back] == [2, 6]
    assert [r[0].tobytes() for r in back] == [r[0].tobytes() for r in parts]
    assert back[0][4]["twist1"].tobytes() == parts[0][4]["twist1"].tobytes()
    assert decode(encode(key, parts), key, 2, 6) is None  # not the widths it was stored with

    cache = TaskCache(tmp_path / ".c.partial").open(resume=False)
    cache.store(plan, 0, output)
    path = next(cache.directory.glob("*.task"))
    path.write_bytes(path.read_bytes()[:-1] + b"\0")
    assert cache.lookup(plan, 0) is None and cache.rejected == 1 and not path.exists()


def test_a_key_changes_with_everything_that_decides_the_numbers():
    plan, _ = _cached_plan()
    keys = {task_key(plan, 0), task_key(plan, 1)}
    for tables in ({"model": {"zeta": 0.001}}, {"solver": {"resolution": 2.0}},
                   {"sweep": {"omega": [0.5, 3.0, 7], "alpha": [0.1, 0.5, 4]}}):
        data = {"name": "c", "sweep": {"omega": [0.5, 3.0, 6], "alpha": [0.1, 0.5, 4]}}
        data.update(tables)
        keys.add(task_key(plan_sweep(parse_config(data)), 0))
    titled = parse_config({"name": "other", "title": "t", "plot": {"orders": [1]},
                           "sweep": {"omega": [0.5, 3.0, 6], "alpha": [0.1, 0.5, 4]}})
    assert len(keys) == 5
    assert task_key(plan_sweep(titled), 0) == task_key(plan, 0)  # presentation only


def test_without_resume_a_cache_is_ignored_and_replaced(reference, tmp_path):
    """A cache entry of wrong (but well-formed) numbers: a run without --resume must not read
    it; one with --resume does (so the test can fail)."""
    conf = parse_config(tomllib.loads(SWEEP))
    plan = plan_sweep(conf)
    for resume in (False, True):
        out = tmp_path / str(resume)
        cache = TaskCache(cache_dir(out, "slow")).open(resume=False)
        cache.store(plan, 0, [(rho * 0.5, *rest) for rho, *rest
                              in compute_task(*plan.args(0))])
        args = ("--resume",) if resume else ()
        result = run("sweep", reference / "slow.toml", "--out", out, "--jobs", 1, *args)
        assert result.exit_code == 0, result.output
        same = files(out) == files(reference / "ref")
        assert same is (not resume)


def test_corrupt_entries_are_recomputed_on_resume(reference, tmp_path):
    conf = parse_config(tomllib.loads(SWEEP))
    plan = plan_sweep(conf)
    out = tmp_path / "out"
    cache = TaskCache(cache_dir(out, "slow")).open(resume=False)
    for i in (0, 1):
        cache.store(plan, i, compute_task(*plan.args(i)))
    entries = sorted(cache.directory.glob("*.task"))
    data = bytearray(entries[0].read_bytes())
    data[100] ^= 0xFF
    entries[0].write_bytes(bytes(data))
    result = run("sweep", reference / "slow.toml", "--out", out, "--jobs", 1, "--resume")
    assert result.exit_code == 0, result.output
    assert "resuming: 1 of 6 tasks" in result.output and "did not check out" in result.output
    assert files(out) == files(reference / "ref")
