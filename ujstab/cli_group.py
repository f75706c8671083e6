"""The ``ujstab`` command group, the executable's entry point.

``ujstab``, ``ujstab --help`` and ``ujstab --version`` are answered from here without loading
the commands: they live in ujstab/cli.py (and cli_verify.py), which import numpy and the
numerical modules, and are loaded only when a command runs. The command listing of
``ujstab --help`` therefore comes from :data:`SHORT_HELP`; tests/test_cli_finish.py checks that
it names every command with the first line of the command's own help.

The group also decides how every command ends (:meth:`LazyGroup.main`): one line on stderr
(begun as :data:`PREFIX` says) and an exit code, never a traceback. The console script is
ujstab/__main__.py, which turns SIGTERM into an exception before anything else is imported.
"""

import os
import sys

import click

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
"""Exit codes: 2 bad input (nothing computed), 1 a failed run (computation, workers, writing
the outputs, another run holding the name), 130 Ctrl-C (143 for SIGTERM, ujstab/__main__.py)."""

PREFIX = "ujstab: "
"""How every message line on stderr begins, then what it is: ``ujstab: error: …`` (exit 2 or
1), ``ujstab: warning: …``, ``ujstab: note: …``, and the last line of a run stopped by a signal,
``ujstab: interrupted…`` (130) or ``ujstab: terminated (SIGTERM)…`` (143). Progress lines
(``120/800 points …``, ``mesh 1/3: …``, ``resuming: …``) are plain. ujstab/__main__.py writes
the same signal lines when a signal comes before this module is loaded."""
ERROR, WARNING, NOTE = PREFIX + "error: ", PREFIX + "warning: ", PREFIX + "note: "


def say(prefix, text):
    """Write one message line on stderr: ``prefix`` (:data:`WARNING`, :data:`NOTE`, …) and
    ``text``."""
    click.echo(f"{prefix}{text}", err=True)

SHORT_HELP = {
    "compare": "Compare kinematic and exact-orbit verdicts on one grid.",
    "converge": "Compute a chart on several meshes and compare the verdicts.",
    "frequencies": "Natural frequencies and the resonance speeds of Eq. 26.",
    "init": "Write a commented template config that runs as it is.",
    "point": "Floquet multipliers and the verdict at one operating point.",
    "simulate": "Integrate the exact equations in time at one point.",
    "study": "Chart a base config for each value of one or two model keys.",
    "sweep": "Compute a stability chart over the grid of a config.",
    "verify": "Check one point against the exact nonlinear equations.",
}
"""Each command's one-line help, as ``ujstab --help`` lists it. A new command in ujstab/cli.py
gets its line here too (the same text as its ``short_help``)."""


class LazyGroup(click.Group):
    """A click group whose commands are registered by ujstab.cli, imported on first use."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        """Run a command; every way it can end becomes one line and an exit code.

        click's own usage errors (a bad option value, a missing argument, a file where a
        directory belongs) lose their usage block; ujstab's errors are sorted into bad input
        (2) and failed runs (1); Ctrl-C gives 130; RuntimeWarnings never reach the user (the
        results are checked for finiteness instead). ``UJSTAB_DEBUG=1`` shows tracebacks.
        """
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        import warnings

        from .errors import (
            OutputError,
            OutputLockedError,
            ResourceError,
            UjstabError,
            WorkerError,
        )

        code = EXIT_OK
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                result = super().main(args, prog_name, complete_var, False, **extra)
            code = result if isinstance(result, int) else EXIT_OK
        except click.UsageError as exc:
            where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            code = _fail(f"{_one_line(exc.format_message())}{where}", EXIT_BAD_INPUT)
        except click.ClickException as exc:
            code = _fail(_one_line(exc.format_message()), exc.exit_code,
                         prefix=getattr(exc, "prefix", ERROR))
        except (click.Abort, KeyboardInterrupt):
            code = _fail("interrupted", EXIT_INTERRUPTED, prefix=PREFIX)
        except (OutputError, OutputLockedError, WorkerError, ResourceError) as exc:
            code = _fail(_one_line(exc), EXIT_FAILED)
        except UjstabError as exc:
            code = _fail(_one_line(exc), EXIT_BAD_INPUT)
        except MemoryError:
            code = _fail("out of memory; use a smaller grid or fewer elements", EXIT_FAILED)
        except OSError as exc:
            code = _fail(_one_line(f"{exc.filename or ''} {exc.strerror or exc}"), EXIT_FAILED)
        except Exception as exc:  # a bug: still one line, unless debugging
            if _interrupted():  # Ctrl-C came out as another error (ujstab/__main__.py)
                code = _fail("interrupted", EXIT_INTERRUPTED, prefix=PREFIX)
            elif _terminated():  # … or SIGTERM did
                code = _fail("terminated (SIGTERM)", EXIT_TERMINATED, prefix=PREFIX)
            elif os.environ.get("UJSTAB_DEBUG", "") not in ("", "0"):
                raise
            else:
                code = _fail(f"internal error ({type(exc).__name__}: {_one_line(exc)}); "
                             "please report it (UJSTAB_DEBUG=1 shows the traceback)",
                             EXIT_FAILED)
        finally:
            sweep = sys.modules.get("ujstab.sweep")  # workers exist only if it was loaded
            if sweep is not None:
                sweep.shutdown_workers()
        sys.exit(code)

    def _load(self):
        from . import cli  # noqa: F401  (importing it registers the commands on this group)

    def list_commands(self, ctx):
        return sorted(set(SHORT_HELP) | set(self.commands))

    def get_command(self, ctx, name):
        if name not in self.commands:
            self._load()
        return self.commands.get(name)

    def format_commands(self, ctx, formatter):
        """The listing of ``ujstab --help``, from :data:`SHORT_HELP` (nothing is loaded)."""
        limit = formatter.width - 6 - max(len(name) for name in self.list_commands(ctx))
        rows = [(name, SHORT_HELP[name] if name in SHORT_HELP
                 else self.commands[name].get_short_help_str(limit))
                for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ujstab")
def main():
    """Parametric torsional stability of two shafts linked by a U-joint.

    Floquet analysis of the linearized driveline model (docs/theory.md): natural frequencies,
    single operating points and stability charts over speed and joint angle, for two shafts
    or a chain of them.

    Example: ujstab frequencies
    """


def _interrupted():
    """Whether Ctrl-C came during this run of the console script (ujstab/__main__.py)."""
    return getattr(sys.modules.get("ujstab.__main__"), "interrupted", False)


def _terminated():
    """Whether SIGTERM came during this run of the console script (ujstab/__main__.py)."""
    return getattr(sys.modules.get("ujstab.__main__"), "terminated", False)


def _one_line(text):
    return " ".join(str(text).split()) or "unknown error"


def _fail(message, code, prefix=ERROR):
    say(prefix, message)
    return code
