"""Resumable runs: every finished task of a chart kept on disk until the outputs are written.

A run's cache is the hidden directory ``OUT/.NAME.partial/`` beside its outputs. It holds one
file per finished task, named by the task's key: a SHA-256 over the environment that decides
the bits (ujstab, numpy, scipy and Python versions, :func:`ujstab.backends.environment`), the
computational part of the resolved config ([model] or [physical], [sweep], [solver]: name,
title and [plot] do not change a task's numbers) and the task's rows (and columns, for parts
of a row). The file is the task's arrays (multipliers, zones, steps, orbit flags and the
forced response), its rows laid end to end, as ``.npz`` (no pickles), followed by the
SHA-256 of those bytes. An entry is used only when its name, its recorded key, its checksum
and its array shapes all check out; anything else is deleted and recomputed, never trusted.

Entries are written under a temporary name and renamed, so a run killed at any instant
(SIGKILL included) leaves only whole entries. Without ``resume`` an existing cache is thrown
away first; with it, the entries that check out are kept. After the outputs are written the
cache is removed.
"""

import hashlib
import io
import json
import os
import shutil
from pathlib import Path

import numpy as np

from .backends import environment

_DIGEST = hashlib.sha256().digest_size
_ARRAYS = ("rho", "zone", "steps", "converged")
_RESPONSE = ("twist1", "twist2", "torque1", "response")  # the forced response (theory §11)
_ORBIT = "orbit"  # about = "orbit" only
_STATE = "state"  # a two-shaft orbit's initial states, (rows, nx, 2n): the start of the
# continuation along α (docs/theory.md §11.6)
_CHAIN = ("twist", "torque")  # a chain's every shaft and joint (theory §13.7), (rows, nx, k)
_RUN_FILE = "run.json"


def cache_dir(out_dir, name):
    """Where the cache of the outputs named ``name`` in ``out_dir`` lives."""
    return Path(out_dir) / f".{name}.partial"


def _computation(config):
    """The parts of a resolved config that decide a task's numbers."""
    table = config.to_toml()
    return {k: v for k, v in table.items() if k not in ("name", "title", "plot")}


def task_key(plan, index):
    """The SHA-256 hex key of task ``index`` of ``plan`` (see the module docstring)."""
    text = json.dumps({"environment": environment(), "config": _computation(plan.config),
                       "omega": [float(w) for w in plan.omegas],
                       "rows": [list(r) for r in plan.chunks[index]]},
                      sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def encode(key, output):
    """The bytes of a cache entry: the task's arrays as .npz, then their SHA-256.

    ``output`` is a task's list of rows (multipliers, zones, steps, converged, response) with
    response a dict of arrays or None (see :func:`ujstab.sweep.compute_response_row`). Each
    array holds the task's rows laid end to end along Ω (rows may differ in length: parts of
    a row, :func:`ujstab.sweep.row_span`)."""
    arrays = {name: np.concatenate([row[k] for row in output])
              for k, name in enumerate(_ARRAYS)}
    responses = [row[4] for row in output]
    if any(r is not None for r in responses):
        names = _RESPONSE + tuple(n for n in (_ORBIT, _STATE) if n in responses[0]) \
            + (_CHAIN if _CHAIN[0] in responses[0] else ())
        arrays.update({name: np.concatenate([r[name] for r in responses]) for name in names})
    buffer = io.BytesIO()
    np.savez(buffer, key=np.array(key), **arrays)
    payload = buffer.getvalue()
    return payload + hashlib.sha256(payload).digest()


def _valid_response(arrays, shape):
    floats = [arrays[name] for name in _RESPONSE[:3]]
    return (all(a.shape == shape and a.dtype == np.float64 for a in floats)
            and all(arrays[name].shape == shape and arrays[name].dtype.kind == "U"
                    for name in _RESPONSE[3:] + ((_ORBIT,) if _ORBIT in arrays else ())))


def decode(data, key, rows, columns):
    """The task output stored in ``data``, or None if anything about it does not check out.

    rows : how many rows the task has; columns : the points of each (one number for all, or
    one per row)."""
    payload, digest = data[:-_DIGEST], data[-_DIGEST:]
    if len(data) <= _DIGEST or hashlib.sha256(payload).digest() != digest:
        return None
    try:
        with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
            names = set(npz.files)
            if names not in ({"key", *_ARRAYS}, {"key", *_ARRAYS, *_RESPONSE},
                             {"key", *_ARRAYS, *_RESPONSE, _ORBIT, _STATE},
                             {"key", *_ARRAYS, *_RESPONSE, *_CHAIN},
                             {"key", *_ARRAYS, *_RESPONSE, _ORBIT, *_CHAIN}) \
                    or str(npz["key"]) != key:
                return None
            arrays = {name: npz[name] for name in names - {"key"}}
    except (ValueError, OSError, KeyError, EOFError):
        return None
    rho, zone, steps, converged = (arrays[name] for name in _ARRAYS)
    widths = [columns] * rows if np.ndim(columns) == 0 else list(columns)
    if len(widths) != rows:
        return None
    shape = (sum(widths),)
    if rho.ndim != 2 or rho.shape[:1] != shape or rho.dtype != np.complex128 \
            or any(a.shape != shape for a in (zone, steps, converged)) \
            or zone.dtype.kind != "U" or steps.dtype.kind not in "iu" \
            or converged.dtype != np.bool_:
        return None
    if _RESPONSE[0] in arrays and not _valid_response(arrays, shape):
        return None
    if any(n in arrays and not (arrays[n].ndim == 2 and arrays[n].shape[:1] == shape
                                and arrays[n].dtype == np.float64) for n in _CHAIN + (_STATE,)):
        return None
    names = [n for n in _RESPONSE + (_ORBIT, _STATE) + _CHAIN if n in arrays]
    ends = np.cumsum([0] + widths)
    return [(rho[a:b], zone[a:b], steps[a:b], converged[a:b],
             {n: arrays[n][a:b] for n in names} if names else None)
            for a, b in zip(ends[:-1], ends[1:])]


class TaskCache:
    """The task cache of one run in ``directory`` (see the module docstring).

    ``open(resume)`` prepares it; then ``lookup`` and ``store`` per task; ``remove`` at the
    end. ``reused`` and ``rejected`` count the entries taken and thrown away by ``lookup``.
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        self.reused = 0
        self.rejected = 0

    def open(self, resume, description=""):
        """Start the cache: without ``resume`` any earlier one is removed first."""
        if not resume:
            self.remove()
        self.directory.mkdir(parents=True, exist_ok=True)
        for leftover in self.directory.glob(".*.tmp*"):  # from a run killed while writing
            leftover.unlink(missing_ok=True)
        info = {"environment": environment(), "run": description}
        (self.directory / _RUN_FILE).write_text(json.dumps(info, indent=1) + "\n")
        return self

    def _path(self, key):
        return self.directory / f"{key}.task"

    def lookup(self, plan, index):
        """The cached output of task ``index`` of ``plan``, or None (absent or rejected)."""
        key = task_key(plan, index)
        path = self._path(key)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError:
            data = b""
        output = decode(data, key, len(plan.chunks[index]), plan.widths(index))
        if output is None:
            self.rejected += 1
            path.unlink(missing_ok=True)
            return None
        self.reused += 1
        return output

    def store(self, plan, index, output):
        """Write the output of task ``index`` of ``plan`` (whole, or not at all)."""
        key = task_key(plan, index)
        final = self._path(key)
        temp = self.directory / f".{key}.tmp{os.getpid()}"
        temp.write_bytes(encode(key, output))
        os.replace(temp, final)

    def entries(self):
        """How many entry files the cache holds now."""
        return sum(1 for _ in self.directory.glob("*.task")) if self.directory.exists() else 0

    def remove(self):
        shutil.rmtree(self.directory, ignore_errors=True)
