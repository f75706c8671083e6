"""The mutation list of `make mutants` stays valid: every entry still matches the code.

(The mutation run itself takes minutes and is not part of `make test`; see README,
"Contributing".) If this fails after a code change, update the entry's ``old``/``new`` in
tools/mutants.toml so that it plants the same bug in the new code.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import mutants  # noqa: E402


def test_every_mutation_matches_the_code_exactly_once():
    tests, mutations = mutants.load()
    assert len(mutations) >= 12
    assert all(Path(mutants.ROOT / t).is_file() for t in tests)
    mutants.check(mutations)  # exits 2 on a stale entry


def test_a_stale_entry_stops_the_runner(tmp_path, capsys):
    (tmp_path / "a.py").write_text("x = 1\n")
    stale = [{"name": "gone", "file": "a.py", "old": "x = 2", "new": "x = 3"}]
    with pytest.raises(SystemExit) as stop:
        mutants.check(stale, root=tmp_path)
    assert stop.value.code == 2
    assert "gone: old text found 0 times in a.py" in capsys.readouterr().err
