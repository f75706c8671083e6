"""Shared helpers for the tests."""

import pytest

from ujstab.config import parse_config


@pytest.fixture
def make_config():
    """Build a validated Config from a dict (the TOML layout), without a file."""

    def build(**tables):
        return parse_config(tables)

    return build
