"""Option groups that several commands share (no computation, no other CLI module).

``ujstab.cli`` and ``ujstab.cli_verify`` both import this, so neither needs the other at import
time for its decorators.
"""

import click

from .api import CHART_DPI, CHART_FORMATS


def chart_options(fn):
    """--format and --dpi: every command that draws a chart takes them."""
    fn = click.option("--dpi", type=float, default=CHART_DPI, show_default=True,
                      help="Dots per inch of the chart (sets the size of a PNG; 10 to 1200).")(fn)
    return click.option("--format", "fmt", type=click.Choice(CHART_FORMATS), default="png",
                        show_default=True, help="File format of the chart.")(fn)


def point_options(fn):
    """--omega or --rpm, and --alpha or --alpha-deg: one operating point."""
    fn = click.option("--alpha-deg", "alpha_deg", type=float, default=None,
                      help="Joint angle α [°] instead of --alpha.")(fn)
    fn = click.option("--alpha", type=float, default=None,
                      help="Joint angle α [rad] (or --alpha-deg).")(fn)
    fn = click.option("--rpm", type=float, default=None,
                      help="Input speed Ω0 [rpm] instead of --omega; needs a [physical] "
                           "CONFIG.")(fn)
    return click.option("--omega", type=float, default=None,
                        help="Dimensionless input speed Ω (or --rpm).")(fn)
