"""Shared helpers for the tests."""

import signal

import pytest

from ujstab.config import parse_config


@pytest.fixture
def make_config():
    """Build a validated Config from a dict (the TOML layout), without a file."""

    def build(**tables):
        return parse_config(tables)

    return build


def pytest_configure(config):
    # A shell starts its background jobs (`nohup make test &`, CI runners) with SIGINT ignored,
    # and Python then never raises KeyboardInterrupt, in this process or in the ujstab processes
    # the tests start. The Ctrl-C tests stand for a user at a terminal, where SIGINT has its
    # default action: give this process Python's usual handler, which its children do not
    # inherit (exec resets a caught signal to the default, but keeps an ignored one ignored).
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    config.addinivalue_line(
        "markers", "heavy: fault injection against real clusters and processes; left out of "
                   "make test unless selected (make test-heavy runs pytest -m heavy)")


def pytest_collection_modifyitems(config, items):
    """Without an explicit -m, leave the heavy tests out (they cost minutes, not seconds)."""
    if config.option.markexpr:
        return
    kept = [item for item in items if item.get_closest_marker("heavy") is None]
    if len(kept) != len(items):
        config.hook.pytest_deselected(items=[i for i in items if i not in kept])
        items[:] = kept
