"""click parameter types shared by the command modules (ujstab/cli.py, ujstab/cli_verify.py)."""

import click

from . import ranges
from .errors import ConfigError


class Ranged(click.ParamType):
    """A number checked against the accepted range of ujstab/ranges.py (the config's too)."""

    def __init__(self, parameter):
        self.parameter = parameter
        self.integer = ranges.RANGES[parameter].integer
        self.name = "integer" if self.integer else "float"

    def convert(self, value, param, ctx):
        if isinstance(value, str):
            try:
                value = int(value) if self.integer else float(value)
            except ValueError:
                self.fail(f"{value!r} is not a {'whole number' if self.integer else 'number'}",
                          param, ctx)
        try:
            return ranges.check(self.parameter, value)
        except ConfigError as exc:
            self.fail(exc.message, param, ctx)
