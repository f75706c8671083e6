"""Running charts on the command line: local or Dask backends, the resumable task cache,
interrupts, and the `study` command. ``ujstab.cli`` registers the command and uses
:func:`execute` for `sweep` and `compare` too.

Exit codes: 2 bad input, 1 a failed run (a lost scheduler, a dead worker, a write error),
130 interrupted by Ctrl-C, 143 terminated by SIGTERM. After 1, 130 or 143 the finished tasks
are kept and the same command with ``--resume`` continues.
"""

import logging
import os
import signal
from contextlib import contextmanager

import click

from .backends import (
    DASK_EXTRA,
    BackendError,
    DaskBackend,
    LocalBackend,
    check_scheduler_address,
    dask_available,
    run_plans,
)
from .cache import TaskCache, cache_dir
from .cli_group import ERROR, NOTE, PREFIX, _interrupted, say
from .cli_options import chart_options

SCHEDULER_ENV = "UJSTAB_SCHEDULER"


SIGNAL_PREFIX = PREFIX
"""How the line of a run stopped by a signal begins, at whatever moment the signal came (the
same as ujstab/__main__.py's "ujstab: interrupted"); errors begin with "ujstab: error: "
(ujstab/cli_group.py: PREFIX)."""


class RunError(click.ClickException):
    """A run that stopped: one line on stderr, beginning with ``prefix``, and the given exit
    code."""

    def __init__(self, message, exit_code=1, prefix=ERROR):
        super().__init__(message)
        self.exit_code = exit_code
        self.prefix = prefix


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (raised from the signal handler, so every cleanup path runs)."""

    signum = signal.SIGTERM  # (ujstab/__main__.py sends it again if Python swallowed it)


def compute_options(fn):
    """--scheduler and --resume: shared by the commands that compute charts."""
    fn = click.option("--resume", is_flag=True,
                      help="Reuse the tasks that an interrupted run of the same command left "
                           "in OUT/.NAME.partial/ and compute only the missing ones (same "
                           "results, bit for bit).")(fn)
    fn = click.option("--scheduler", default=None, metavar="ADDRESS",
                      help="Run the tasks on the Dask cluster whose scheduler is at ADDRESS "
                           "(tcp://host:port); 'local' = on this machine. Default: "
                           f"${SCHEDULER_ENV}, else [compute] scheduler, else local. Needs "
                           f"{DASK_EXTRA}.")(fn)
    return fn


def backend_for(option, jobs, compute, config_path):
    """The backend (not yet connected) from --scheduler, $UJSTAB_SCHEDULER or [compute]
    scheduler, in that order; bad input raises the CLI's one-line error before any work."""
    from .cli import InputError

    if option is not None:
        value, source = option, "option '--scheduler'"
    elif os.environ.get(SCHEDULER_ENV):
        value, source = os.environ[SCHEDULER_ENV], f"environment variable {SCHEDULER_ENV}"
    elif compute.scheduler is not None:
        value, source = compute.scheduler, f"{config_path}: key 'compute.scheduler'"
    else:
        value = None
    if value is None or value == "local":
        return LocalBackend(2 if jobs is None else jobs)
    problem = check_scheduler_address(value)
    if problem:
        raise InputError(f"{source}: {problem}")
    if not dask_available():
        raise InputError(f"{source}: running on a Dask cluster needs dask.distributed, which "
                         f"is not installed: {DASK_EXTRA}")
    if jobs is not None:
        say(NOTE, f"--jobs {jobs} applies to local runs; the tasks run on the cluster's workers")
    # distributed logs lost connections with tracebacks; the run reports them in one line
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    return DaskBackend(value)


_sigterm_seen = False  # SIGTERM came during execute's run (its exception may be replaced)


def _signal_seen():
    """The one line and exit code of a signal that came during :func:`execute`'s run, or
    None. An exception raised by a signal can be replaced by another one on the way out:
    SIGTERM while joblib starts its pool's manager thread comes out as "RuntimeError: cannot
    join thread before it is started" from the pool's shutdown (4 in 24 tries)."""
    if _sigterm_seen:
        return "terminated (SIGTERM)", 143
    if _interrupted():
        return "interrupted", 130
    return None


@contextmanager
def _sigterm_raises():
    """Turn SIGTERM into :class:`Terminated` while running (main thread only)."""
    global _sigterm_seen
    _sigterm_seen = False

    def handler(signum, frame):
        global _sigterm_seen
        _sigterm_seen = True
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def execute(plans, backend, out, resume, progress, write):
    """Run ``plans`` on ``backend`` with the task cache OUT/.NAME.partial/ of the open
    :class:`ujstab.outputs.OutputSet` ``out`` (whose lock guards the cache), ``write(results)``
    the results into ``out`` and commit it. The cache is removed only after the commit
    succeeded, in the same signal-free stretch, so a write or commit that fails (or a signal
    before it) keeps every finished task for --resume. Returns (results, what ``write``
    returned, where the tasks ran)."""
    from .errors import OutputError
    from .outputs import deferred_signals

    out_dir = out.directory
    cache = TaskCache(cache_dir(out_dir, out.name))
    tasks = sum(len(p.chunks) for p in plans)
    where = backend.describe()
    committed = []

    def started(reused, total, points):
        _started(cache, reused, total, resume)
        if hasattr(progress, "cached"):
            progress.cached(points)

    try:
        with _sigterm_raises():
            with backend:  # connect first: an unreachable cluster leaves nothing behind
                cache.open(resume, description=f"{out.name}: {tasks} tasks")
                where = backend.describe()
                if isinstance(backend, DaskBackend) and backend.workers()[0] == 0:
                    say(NOTE, f"the cluster at {backend.address} has no workers yet; the "
                              "tasks wait for them")
                results = run_plans(plans, backend, progress, cache, started=started)
            written = write(results)
            with deferred_signals():  # a signal now takes effect once both are done
                out.commit()
                committed.append(True)
                cache.remove()
    except Terminated:
        _newline(progress)
        raise RunError(f"terminated (SIGTERM); {_kept(cache, tasks, committed)}", 143,
                       prefix=SIGNAL_PREFIX) from None
    except KeyboardInterrupt:
        _newline(progress)
        raise RunError(f"interrupted; {_kept(cache, tasks, committed)}", 130,
                       prefix=SIGNAL_PREFIX) from None
    except BackendError as exc:
        _newline(progress)
        raise RunError(f"{exc}; {_kept(cache, tasks)}", 1) from None
    except OutputError as exc:
        raise RunError(f"{exc}; {_kept(cache, tasks)}", 1) from None
    except OSError as exc:
        raise RunError(f"cannot write the outputs into {out_dir}: {exc}; "
                       f"{_kept(cache, tasks)}", 1) from None
    except Exception:
        seen = _signal_seen()
        if seen is None:
            raise
        _newline(progress)
        raise RunError(f"{seen[0]}; {_kept(cache, tasks, committed)}", seen[1],
                       prefix=SIGNAL_PREFIX) from None
    return results, written, where


def _started(cache, reused, total, resume):
    if cache.rejected:
        say(NOTE, f"{cache.rejected} cache entr{'ies' if cache.rejected > 1 else 'y'} in "
                  f"{cache.directory} did not check out and will be recomputed")
    if resume:
        click.echo(f"resuming: {reused} of {total} tasks from {cache.directory}"
                   if reused else f"resume: no finished tasks in {cache.directory}; "
                   "computing everything", err=True)


def _kept(cache, tasks, committed=()):
    if committed:
        return "it came after the outputs were complete and in place"
    done = cache.entries()
    if done == 0:
        if not cache.directory.exists() or not any(cache.directory.glob("*.task")):
            cache.remove()
        return "no task had finished"
    return (f"{done} of {tasks} tasks are kept in {cache.directory}: run the same command "
            "with --resume to continue")


def _newline(progress):
    if progress is not None and getattr(progress, "tty", False):
        click.echo("", err=True)


@click.command(short_help="Chart a base config for each value of one or two model keys.")
@click.argument("study_file", metavar="STUDY", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="outputs",
              show_default=True, help="Directory for NAME_study.* and the charts' folder NAME/.")
@click.option("--jobs", type=int, default=None,
              help="Parallel worker processes on this machine; -1 for all cores "
                   "[default: 2]. Results do not depend on it.")
@click.option("--grid", default=None, metavar="NXxNY",
              help="Override every chart's number of Ω and y points, e.g. 60x30 for a preview.")
@compute_options
@chart_options
def study(study_file, out_dir, jobs, grid, scheduler, resume, fmt, dpi):
    """Chart a base config for each value of one or two model keys.

    A parameter study. STUDY is a config with a [vary] table (one or two keys of the model
    table and their values) and either base = "configs/x.toml" or the base's tables inline;
    its own tables replace the base's keys (e.g. a coarser [sweep]). All charts' tasks run
    through one pool (or one Dask cluster). Writes OUT/NAME/KEY=VALUE/ with each chart's
    usual files, OUT/NAME_study.csv (per value: unstable share, lowest unstable Ω and, for
    charts over α, each main tongue's lowest unstable α), OUT/NAME_study.png (small
    multiples on shared axes; .svg or .pdf with --format) and OUT/NAME_study.toml (the
    resolved study).

    Example: ujstab study configs/study_damping.toml
    """
    from . import cli
    from .errors import UjstabError
    from .report import write_sweep_outputs
    from .study import load_study
    from .study_report import probe_labels, write_study_outputs
    from .sweep import check_grid, plan_sweep

    try:
        spec = load_study(study_file)
    except UjstabError as exc:
        raise cli.InputError(str(exc)) from None
    fmt, dpi = cli._chart_format(fmt, dpi)
    try:
        jobs = None if jobs is None else cli.api.jobs_count(jobs)
    except cli.ArgumentError as exc:
        raise cli._option_error(exc) from None
    if grid is not None:
        spec = spec.with_grid(*cli._parse_grid(grid))
    try:
        probes = probe_labels(spec)
    except ValueError as exc:
        raise cli.InputError(f"{study_file}: key 'probes': {exc}") from None
    for variant in spec.variants:
        try:
            variant.config.model.model()
            check_grid(variant.config)
        except UjstabError as exc:
            raise cli.InputError(f"{study_file}: key 'vary' ({variant.label}): {exc}") from None
    cli._check_writable(out_dir)
    backend = backend_for(scheduler, jobs, spec.compute, study_file)
    plans = [plan_sweep(v.config) for v in spec.variants]

    from .outputs import OutputSet

    # The study's name is locked before computing; its task cache OUT/.NAME.partial/ is read
    # and written under that lock. Its outputs are one set (ujstab/outputs.py): NAME_study.*
    # and the folder NAME/ of every chart, built in the staging area and swapped in whole, so
    # a reader finds the new study or the old one, never a mix.
    with OutputSet(out_dir, spec.name) as out:
        def write(results):
            members = out.tree(spec.name)
            for variant, result in zip(spec.variants, results):
                write_sweep_outputs(variant.config, result, members / variant.label, fmt, dpi)
            return write_study_outputs(spec, results, probes, out, fmt, dpi)

        results, rows, where = execute(plans, backend, out, resume, cli._Progress(), write)
    written = out.written[1:]  # NAME_study.csv first; out.written[0] is the folder NAME/
    points = sum(r.shape[0] * r.shape[1] for r in results)
    shares = ", ".join(f"{100 * r['unstable_share']:.1f}" for r in rows)
    click.echo(f"{spec.name}: {len(results)} charts, {points} points, unstable {shares} %, "
               f"{results[0].seconds:.1f} s {where} → {written[0]}")
