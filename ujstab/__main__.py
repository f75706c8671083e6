"""The ``ujstab`` console script (and ``python -m ujstab``).

Kept free of heavy imports so that Ctrl-C and SIGTERM are handled from the first instant:
numpy, scipy and matplotlib take a few tenths of a second to import, and an interrupt then
must still give one line and exit code 130, not a traceback. SIGTERM becomes
:class:`Terminated`, so every clean-up (output sets, worker pools) runs as for Ctrl-C.
"""

import signal
import sys

EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(BaseException):
    """SIGTERM arrived: unwind like KeyboardInterrupt (outputs discarded, workers stopped)."""


def _terminate(signum, frame):
    raise Terminated()


def main():
    signal.signal(signal.SIGTERM, _terminate)
    try:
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
    try:
        sys.stderr.write(f"ujstab: {what}\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    sys.exit(code)


if __name__ == "__main__":
    main()
