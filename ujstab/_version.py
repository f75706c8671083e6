"""The version of ujstab: from the installed package's metadata, else from the source tree.

Looked up on first use (importlib.metadata takes a while to import; ``ujstab --help`` need not).
"""

import functools
import re
from pathlib import Path


@functools.cache
def version():
    """The version string, e.g. "0.2.0" ("0.2.0+source" when run from an uninstalled tree)."""
    from importlib import metadata

    try:
        return metadata.version("ujstab")
    except metadata.PackageNotFoundError:
        pass
    # Not installed (e.g. run from a clone with PYTHONPATH): the version pyproject.toml declares.
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    try:
        found = re.search(r'^version\s*=\s*"([^"]+)"', pyproject.read_text(encoding="utf-8"),
                          re.MULTILINE)
    except (OSError, UnicodeDecodeError):
        found = None
    return f"{found.group(1)}+source" if found else "0+unknown"
