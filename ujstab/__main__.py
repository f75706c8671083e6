"""The ``ujstab`` console script (and ``python -m ujstab``).

Kept free of heavy imports so that Ctrl-C and SIGTERM are handled from the first instant:
numpy, scipy and matplotlib take a few tenths of a second to import, and an interrupt then
must still give one line and exit code 130, not a traceback. SIGTERM becomes
:class:`Terminated`, so every clean-up (output sets, worker pools) runs as for Ctrl-C.

Only the console script and ``python -m ujstab`` import this module (``import ujstab`` does
not). Running as the program, the package takes the signals over in the first statements of
ujstab/__init__.py, which the script imports first: a signal between then and the ``try`` of
:func:`main` ends the process with the same one line and exit code. Before that, during the
interpreter's own start-up, Python's handler is in charge (docs/theory.md §14.3).
"""

# The package (ujstab/__init__.py), which the console script imports first, took the signals
# over already; ``python -m ujstab`` names this file in argv[0] only now, so it asks again.
import sys

from . import _before_main, _take_signals, _write

EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM

try:
    _take_signals(__file__)
except ValueError:  # pragma: no cover (imported outside the main thread: leave them)
    pass

import signal  # noqa: E402


class Terminated(BaseException):
    """SIGTERM arrived: unwind like KeyboardInterrupt (outputs discarded, workers stopped)."""

    signum = signal.SIGTERM


terminated = False
"""True once SIGTERM came while :func:`main` runs (as :data:`interrupted` for Ctrl-C)."""


def _terminate(signum, frame):
    global terminated
    terminated = True
    raise Terminated()


interrupted = False
"""True once Ctrl-C came while :func:`main` runs. A KeyboardInterrupt raised inside a C
extension's initialization can come out as another error (numpy: "ImportError:
initialization failed"); the command group then reports the interrupt, not that error."""


def _interrupt(signum, frame):
    global interrupted
    interrupted = True
    raise KeyboardInterrupt


def _unraisable(hook, main_thread):
    """``sys.unraisablehook`` that sends a signal's exception on instead of printing it.

    Python cannot raise out of a weakref callback, a ``__del__`` or a garbage-collector
    callback: an exception there is "ignored" (printed, and the run goes on). importlib's
    module-lock callback runs at nearly every import, so a Ctrl-C during an import was lost
    this way (the sweep ran to its end with exit 0: 1 in 600 tries at 40–400 ms). The signal
    is sent again to ``main_thread`` (a thread id) a millisecond later, from a helper thread:
    by then the callback is over, and a real signal also wakes a main thread blocked in a wait.
    Should it land in such a callback again, it goes round again. Other unraisable
    exceptions go to ``hook``.
    """
    import _thread

    def resend(signum):
        import time

        time.sleep(1e-3)
        signal.pthread_kill(main_thread, signum)

    def unraisable(info):  # a signal's exception names its signal (Terminated: SIGTERM)
        kind = info.exc_type if isinstance(info.exc_type, type) else type(None)
        if issubclass(kind, (KeyboardInterrupt, Terminated)):
            _thread.start_new_thread(resend, (getattr(kind, "signum", signal.SIGINT),))
        else:
            hook(info)

    return unraisable


def main():
    try:
        import _thread

        sys.unraisablehook = _unraisable(sys.unraisablehook, _thread.get_ident())
        if signal.getsignal(signal.SIGINT) is _before_main:  # else ignored: stay so
            signal.signal(signal.SIGINT, _interrupt)
        signal.signal(signal.SIGTERM, _terminate)
        from .cli_group import main as cli

        cli(prog_name="ujstab")
    except KeyboardInterrupt:
        leave("interrupted", EXIT_INTERRUPTED)
    except Terminated:
        leave("terminated (SIGTERM)", EXIT_TERMINATED)
    except SystemExit as exc:  # the command group's end; a signal's is said already
        if exc.code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
            end(exc.code)
        raise


def leave(what, code):
    """Say ``what`` in one line on stderr and :func:`end` with ``code``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _write(what)
    end(code)


def end(code):
    """Exit with ``code`` after a signal, ignoring further signals, without the rest of the
    interpreter's finalization (``os._exit`` after the ``atexit`` functions and a flush of the
    standard streams).

    Every clean-up of ujstab's own (output sets, locks, worker pools) has run on the way here.
    A signal that cut an import or a pool's start-up short can leave a thread or a
    half-initialized extension module behind that crashes finalization ("Fatal Python error:
    PyThreadState_Get", SIGABRT, after the one line: seen in 5 of 600 tries). The ``atexit``
    functions still run: multiprocessing's unlinks the pool's semaphores, without which
    joblib's resource tracker prints a "leaked semlock objects" warning after the one line.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    import atexit
    import os

    try:
        atexit._run_exitfuncs()
    except BaseException:  # pragma: no cover (a library's exit function failed: exit anyway)
        pass
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # closed or gone: nothing to flush
            pass
    os._exit(code)


if __name__ == "__main__":
    main()
