"""The ``ujstab`` console script (and ``python -m ujstab``).

Kept free of heavy imports so that Ctrl-C and SIGTERM are handled from the first instant:
numpy, scipy and matplotlib take a few tenths of a second to import, and an interrupt then
must still give one line and exit code 130, not a traceback. SIGTERM becomes
:class:`Terminated`, so every clean-up (output sets, worker pools) runs as for Ctrl-C.

Only the console script and ``python -m ujstab`` import this module (``import ujstab`` does
not). Running as the program, it takes the signals over as it is imported: a signal between
this import and the ``try`` of :func:`main` (the console script still has a line to run)
ends the process with the same one line and exit code. Before this module runs, during the
interpreter's own start-up, Python's handler is in charge (docs/theory.md §14.3).
"""

# The signals are taken over before anything else, with the interpreter's own _signal module
# (loaded already): importing signal.py first would take milliseconds (it builds enums), in
# which a Ctrl-C would still show a traceback.
import _signal  # noqa: I001
import sys

EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM
_SAY = {_signal.SIGINT: ("interrupted", EXIT_INTERRUPTED),
        _signal.SIGTERM: ("terminated (SIGTERM)", EXIT_TERMINATED)}


def _before_main(signum, frame):
    """A signal before :func:`main` runs: nothing has started, so say it and end now."""
    what, code = _SAY[signum]
    _write(what)
    import os

    os._exit(code)


def _write(what):
    try:
        sys.stderr.write(f"ujstab: {what}\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):  # no stderr left: the exit code says it
        pass


def _take_signals():
    # only as the program itself (bin/ujstab, python -m ujstab): another importer (a test
    # runner, a documentation tool) keeps its own signals
    script = getattr(sys, "argv", [""])[0] or ""
    name = script.replace("\\", "/").rsplit("/", 1)[-1]
    if name not in ("ujstab", "ujstab.exe", "ujstab-script.py") and script != __file__:
        return
    for signum in _SAY:
        if _signal.getsignal(signum) != _signal.SIG_IGN:  # ignored (nohup, &): stay so
            _signal.signal(signum, _before_main)


try:
    _take_signals()
except ValueError:  # pragma: no cover (imported outside the main thread: leave them)
    pass

import signal  # noqa: E402


class Terminated(BaseException):
    """SIGTERM arrived: unwind like KeyboardInterrupt (outputs discarded, workers stopped)."""


def _terminate(signum, frame):
    raise Terminated()


interrupted = False
"""True once Ctrl-C came while :func:`main` runs. A KeyboardInterrupt raised inside a C
extension's initialization can come out as another error (numpy: "ImportError:
initialization failed"); the command group then reports the interrupt, not that error."""


def _interrupt(signum, frame):
    global interrupted
    interrupted = True
    raise KeyboardInterrupt


def main():
    try:
        if signal.getsignal(signal.SIGINT) is _before_main:  # else ignored: stay so
            signal.signal(signal.SIGINT, _interrupt)
        signal.signal(signal.SIGTERM, _terminate)
        from .cli_group import main as cli

        cli(prog_name="ujstab")
    except KeyboardInterrupt:
        leave("interrupted", EXIT_INTERRUPTED)
    except Terminated:
        leave("terminated (SIGTERM)", EXIT_TERMINATED)


def leave(what, code):
    """Say ``what`` in one line on stderr and exit with ``code``, ignoring further signals."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _write(what)
    sys.exit(code)


if __name__ == "__main__":
    main()
