"""The ``ujstab`` command group, the executable's entry point.

``ujstab``, ``ujstab --help`` and ``ujstab --version`` are answered from here without loading
the commands: they live in ujstab/cli.py (and cli_verify.py), which import numpy and the
numerical modules, and are loaded only when a command runs. The command listing of
``ujstab --help`` therefore comes from :data:`SHORT_HELP`; tests/test_cli_finish.py checks that
it names every command with the first line of the command's own help.
"""

import click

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
