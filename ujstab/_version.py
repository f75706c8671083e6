"""The version of ujstab: from the installed package's metadata, else from the source tree."""

import re
from importlib import metadata
from pathlib import Path


def _version():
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


__version__ = _version()
