"""Where the tasks of a chart run: local processes (joblib/loky) or a Dask cluster.

A chart is a list of tasks (:func:`ujstab.sweep.plan_sweep`); :func:`run_plans` sends the
tasks of one or more charts through one backend (one pool or one cluster), optionally skipping
and filling a :class:`ujstab.cache.TaskCache`, and assembles the results. Both backends run
the very same task function on the very same arguments, so the results are bit-identical
wherever they ran.

The Dask backend connects a ``distributed.Client`` to an existing scheduler and submits one
future per task; the scheduler reruns the tasks of a worker that dies (up to
``distributed.scheduler.allowed-failures`` times). dask is an optional dependency:
``pip install 'ujstab[dask]'``.
"""

import contextlib
import functools
import importlib.metadata
import re
import time
import uuid

from .errors import UjstabError

DASK_EXTRA = "pip install 'ujstab[dask]'"
SCHEDULER_PATTERN = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.\-]+):(\d{1,5})$")
"""A scheduler address: tcp://host:port or tls://host:port (IPv6 hosts in brackets)."""


class BackendError(UjstabError):
    """The tasks could not be run (no cluster, a lost scheduler, dead workers)."""


class DaskMissingError(BackendError):
    """--scheduler was asked for, but dask.distributed is not installed."""


class SchedulerError(BackendError):
    """The Dask scheduler cannot be reached, or went away during the run."""


class WorkerLostError(BackendError):
    """A worker process died and its task could not be completed."""


class TaskFailedError(BackendError):
    """A task raised an error on a Dask worker."""


class EnvironmentMismatchError(BackendError):
    """A worker runs other versions of ujstab, numpy or scipy than the client."""


def check_scheduler_address(address):
    """None if ``address`` looks like tcp://host:port, else what is wrong (one phrase)."""
    if not isinstance(address, str):
        return f"must be a string like tcp://host:8786, got {address!r}"
    match = SCHEDULER_PATTERN.match(address)
    if match is None or not 0 < int(match.group(3)) < 65536:
        return f"must look like tcp://host:port (e.g. tcp://10.0.0.5:8786), got {address!r}"
    return None


def dask_available():
    """True when dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


@functools.lru_cache(maxsize=1)
def environment():
    """Versions that decide the bits of a result: ujstab, numpy, scipy (and Python)."""
    import platform

    import numpy
    import scipy

    try:
        ujstab = importlib.metadata.version("ujstab")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - source checkout
        ujstab = "unknown"
    return {"ujstab": ujstab, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "python": platform.python_version()}


def _call_checked(expected, fn, args):
    """Run on a Dask worker: refuse to compute in another environment than the client's."""
    found = environment()
    if found != expected:
        differ = ", ".join(f"{k} {found.get(k)} (client: {v})" for k, v in expected.items()
                           if found.get(k) != v)
        raise EnvironmentMismatchError(f"a worker runs {differ}; results would not be "
                                       "bit-identical: install the same versions on the workers")
    return fn(*args)


def _indexed(index, fn, args):
    return index, fn(*args)


class LocalBackend:
    """``jobs`` local worker processes (joblib's loky), or this process when ``jobs == 1``."""

    def __init__(self, jobs=2):
        self.jobs = jobs

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def describe(self):
        """Where the tasks ran, as the summary line ends: "with 2 jobs"."""
        return f"with {self.jobs} job{'s' if self.jobs > 1 else ''}"

    def slots(self):
        """How many tasks run at once."""
        return self.jobs

    def run(self, fn, arglists):
        """Yield (index, fn(*arglists[index])) as the tasks finish, in any order; tasks are
        handed out in the order given."""
        if self.jobs == 1:
            for index, args in enumerate(arglists):
                yield index, fn(*args)
            return
        import joblib
        from joblib.externals.loky.process_executor import TerminatedWorkerError

        outputs = joblib.Parallel(n_jobs=self.jobs, return_as="generator_unordered")(
            joblib.delayed(_indexed)(index, fn, args) for index, args in enumerate(arglists))
        try:
            yield from outputs
        except TerminatedWorkerError as exc:
            raise WorkerLostError(f"a local worker process died ({_signal_text(exc)})") \
                from None
        finally:
            outputs.close()  # on an interrupt: cancel what is left and stop the workers


def _signal_text(exc):
    match = re.search(r"(SIGKILL|SIGTERM|SIGSEGV|SIGBUS|SIGABRT|exit code -?\d+|"
                      r"\(memory leak\)|Out of memory)", str(exc))
    return f"killed: {match.group(1)}" if match else "killed or crashed"


class DaskBackend:
    """Tasks as futures on the dask.distributed scheduler at ``address`` (tcp://host:port).

    ``timeout`` [s] bounds the connection attempt (default: dask's
    ``distributed.comm.timeouts.connect``). The client connects on ``__enter__`` and closes on
    ``__exit__``; the cluster itself is left running.
    """

    def __init__(self, address, timeout=None):
        if not dask_available():
            raise DaskMissingError("running on a Dask cluster needs dask.distributed, which "
                                   f"is not installed: {DASK_EXTRA}")
        self.address = address
        self.timeout = timeout
        self.client = None

    def __enter__(self):
        import distributed

        try:
            extra = {} if self.timeout is None else {"timeout": self.timeout}
            self.client = distributed.Client(self.address, set_as_default=False, **extra)
        except (OSError, TimeoutError) as exc:
            raise SchedulerError(f"cannot reach the Dask scheduler at {self.address} "
                                 f"({_first_line(exc)})") from None
        return self

    def __exit__(self, *exc):
        client, self.client = self.client, None
        if client is not None:
            # a lost scheduler must not hide the error that ended the run
            with contextlib.suppress(Exception):
                client.close(timeout=2)
        return False

    def workers(self):
        """(number of workers, total threads) of the cluster now."""
        threads = self.client.nthreads()
        return len(threads), sum(threads.values())

    def slots(self):
        """How many tasks run at once: the cluster's threads (at least 1)."""
        try:
            return max(1, self.workers()[1])
        except Exception:  # noqa: BLE001 - only the time left depends on it
            return 1

    def describe(self):
        """Where the tasks ran, as the summary line ends: "on the Dask cluster at …"."""
        try:
            workers, threads = self.workers()
        except Exception:  # noqa: BLE001 - the summary must not fail on a vanished cluster
            return f"on the Dask cluster at {self.address}"
        return (f"on the Dask cluster at {self.address} ({workers} worker"
                f"{'s' if workers != 1 else ''}, {threads} thread{'s' if threads != 1 else ''})")

    def run(self, fn, arglists):
        """Yield (index, fn(*arglists[index])) as the futures finish, in any order; earlier
        tasks get a higher priority."""
        import distributed
        from distributed.client import FutureCancelledError
        from distributed.scheduler import KilledWorker

        expected = environment()
        run_id = uuid.uuid4().hex[:12]
        index_of, pending = {}, set()
        try:
            futures = []
            for index, args in enumerate(arglists):
                future = self.client.submit(_call_checked, expected, fn, args, pure=False,
                                            key=f"ujstab-{run_id}-{index}",
                                            priority=len(arglists) - index)
                index_of[future.key] = index
                pending.add(future)
                futures.append(future)
            for future in distributed.as_completed(futures, loop=self.client.loop):
                try:
                    result = future.result()
                except KilledWorker as exc:
                    raise WorkerLostError("a task killed every Dask worker that ran it "
                                          f"({_first_line(exc)})") from None
                except (FutureCancelledError, OSError, TimeoutError) as exc:
                    raise self._lost(exc) from None
                except BackendError:
                    raise
                except Exception as exc:  # raised on a worker: say so in one line
                    hint = " (is ujstab installed on the workers?)" \
                        if isinstance(exc, ImportError) else ""
                    raise TaskFailedError(f"a task failed on the Dask cluster: "
                                          f"{_first_line(exc)}{hint}") from None
                pending.discard(future)
                yield index_of[future.key], result
        except (OSError, TimeoutError) as exc:
            raise self._lost(exc) from None
        finally:
            if pending and self.client is not None:
                with contextlib.suppress(Exception):  # best effort on the way out
                    self.client.cancel(list(pending))

    def _lost(self, exc):
        return SchedulerError(f"lost the Dask scheduler at {self.address} ({_first_line(exc)})")


def _first_line(exc):
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def make_backend(scheduler=None, jobs=2, timeout=None):
    """A :class:`DaskBackend` on ``scheduler`` if given, else a :class:`LocalBackend`."""
    return LocalBackend(jobs) if scheduler is None else DaskBackend(scheduler, timeout)


class _Clock:
    """The time left of a run: each task's predicted cost (in dispatch order), rescaled by the
    measured times of the tasks back, played out on the backend's slots. The first ``slots``
    tasks start at once; each further one when a task comes back. A running task is credited
    with the time it has run; one running longer than predicted is given a quarter of that
    time again (it is costlier than predicted, by an unknown amount).

    ``kinds`` (one per task, e.g. "kinematic" and "orbit": costs predicted by different
    rules) rescale each kind by the measured times of its own tasks, once one is back; until
    then by those of all tasks back."""

    def __init__(self, backend, costs, clock=time.perf_counter, kinds=None):
        self.costs = costs
        self.kinds = [None] * len(costs) if kinds is None else list(kinds)
        self.by_kind = {}  # kind → [predicted, measured] of its tasks back
        self.slots = max(1, backend.slots())
        self.clock = clock
        self.running = {}  # task → when it started
        self.back_ = set()
        self.queue = 0  # the next task to start
        self.predicted = self.measured = 0.0  # of the tasks back so far
        self._fill(clock())

    def _fill(self, now):
        while len(self.running) < self.slots and self.queue < len(self.costs):
            if self.queue not in self.back_:
                self.running[self.queue] = now
            self.queue += 1

    def back(self, index, seconds):
        """Task ``index`` came back after running ``seconds`` [s] where it ran."""
        self.running.pop(index, None)
        self.back_.add(index)
        self.predicted += self.costs[index]
        self.measured += seconds
        kind = self.by_kind.setdefault(self.kinds[index], [0.0, 0.0])
        kind[0] += self.costs[index]
        kind[1] += seconds
        self._fill(self.clock())

    def _scale(self, index):
        """Measured over predicted time, for task ``index``."""
        predicted, measured = self.by_kind.get(self.kinds[index], (0.0, 0.0))
        if predicted > 0:
            return measured / predicted
        return self.measured / self.predicted

    def left(self):
        """Seconds left (None before a task with a cost is back)."""
        if self.predicted <= 0:
            return None
        now = self.clock()
        free = [max(self._scale(i) * self.costs[i] - (now - t), (now - t) / 4)
                for i, t in self.running.items()]
        free += [0.0] * (self.slots - len(free))
        for k in range(self.queue, len(self.costs)):
            if k not in self.back_:
                slot = free.index(min(free))  # the next task goes to the first slot free
                free[slot] += self._scale(k) * self.costs[k]
        return max(free)


def run_plans(plans, backend, progress=None, cache=None, started=None):
    """Run the tasks of every :class:`ujstab.sweep.SweepPlan` of ``plans`` through ``backend``
    (all through one pool or cluster) and return their :class:`ujstab.sweep.SweepResult` s.

    progress : optional ``progress(points_done, points_total)``, called as tasks finish. If it
        has a method ``stage(text)``, that is called with a line of text before and after
        the continuation along α of orbit charts (docs/theory.md §11.6), which runs once all
        tasks are back. If it
        has a method ``left(seconds)``, that is called just before with the time left [s]
        (None while unknown): the predicted costs of the tasks not yet back
        (:meth:`ujstab.sweep.SweepPlan.cost`), rescaled by the measured times of those back
        (of the same :attr:`ujstab.sweep.SweepPlan.kind`), played out on the backend's slots
        (:class:`_Clock`). If it has a method ``part(plan, done, total)``, that is called
        before too, with the index of the plan of the task just back and that plan's points
        done and in all (a run of several charts can report them apart).
    cache : optional :class:`ujstab.cache.TaskCache`; tasks found in it are not recomputed,
        every task computed is written to it as soon as it is back.
    started : optional ``started(tasks_from_cache, tasks_total, points_from_cache)``, called
        before computing (a progress display counts only the other points as work done now).
    """
    from .sweep import (
        alpha_step_tasks,
        assemble,
        compute_alpha_steps,
        timed_task,
        whole_rows,
        with_alpha_steps,
    )

    start = time.perf_counter()
    outputs = [[None] * len(plan.chunks) for plan in plans]
    totals = [sum(plan.points(i) for i in range(len(plan.chunks))) for plan in plans]
    total = sum(totals)
    todo, done, done_by_plan = [], 0, [0] * len(plans)
    for p, plan in enumerate(plans):
        for i in plan.dispatch_order:
            found = None if cache is None else cache.lookup(plan, i)
            if found is None:
                todo.append((p, i))
            else:
                outputs[p][i] = found
                done += plan.points(i)
                done_by_plan[p] += plan.points(i)
    if started is not None:
        started(sum(len(p.chunks) for p in plans) - len(todo), sum(len(p.chunks) for p in plans),
                done)
    if progress is not None and done:
        progress(done, total)
    clock = _Clock(backend, [plans[p].cost(i) for p, i in todo],
                   kinds=[plans[p].kind for p, _ in todo])
    for k, (seconds, output) in backend.run(timed_task, [plans[p].args(i) for p, i in todo]):
        p, i = todo[k]
        outputs[p][i] = output
        if cache is not None:
            cache.store(plans[p], i, output)
        done += plans[p].points(i)
        done_by_plan[p] += plans[p].points(i)
        clock.back(k, seconds)
        if progress is not None:
            if hasattr(progress, "left"):
                progress.left(clock.left())
            if hasattr(progress, "part"):
                progress.part(p, done_by_plan[p], totals[p])
            progress(done, total)
    rows = [whole_rows(plan, out) for plan, out in zip(plans, outputs)]
    # orbit charts: the points still without an orbit continued along α from the whole
    # chart's rows (docs/theory.md §11.6), their columns dealt over the backend's slots
    passes = [(p, args) for p, plan in enumerate(plans)
              for args in alpha_step_tasks(plan, rows[p], backend.slots())]
    reached = [[] for _ in plans]
    if passes:  # kinematic charts and charts with an orbit everywhere have none
        waiting = sum(int((status == "failed").sum()) for _, args in passes
                      for _, _, status, _ in args[-1])
        if hasattr(progress, "stage"):
            progress.stage(f"{waiting} point{'s' * (waiting != 1)} without an orbit: "
                           "continuing along α")
        begun = time.perf_counter()
        for k, found in backend.run(compute_alpha_steps, [args for _, args in passes]):
            reached[passes[k][0]].append(found)
        if hasattr(progress, "stage"):
            count = sum(len(found) for chart in reached for found in chart)
            progress.stage(f"continuation along α: reached {count} of {waiting} in "
                           f"{time.perf_counter() - begun:.0f} s")
    rows = [with_alpha_steps(r, found) if found else r for r, found in zip(rows, reached)]
    seconds = time.perf_counter() - start
    return [assemble(plan, r, seconds) for plan, r in zip(plans, rows)]
