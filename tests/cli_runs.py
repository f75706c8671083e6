"""CLI runs compared byte for byte (test_resume, test_study, test_cluster)."""

from pathlib import Path

from click.testing import CliRunner

from ujstab.cli import main

DPI = ("--dpi", 20)


def run(*args, env=None):
    """Invoke the CLI; charts at 20 dpi (drawing dominates these tests' time, and every run
    compared byte for byte is drawn alike)."""
    return CliRunner().invoke(main, [str(a) for a in (*args, *DPI)], env=env)


def files(directory):
    """{relative path: bytes} of every file under ``directory``."""
    root = Path(directory)
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}
