"""All-or-nothing output sets and their lock (ujstab/outputs.py, issue 11 §1)."""

import json
import os
import signal
import subprocess
import sys

import pytest

from ujstab import outputs
from ujstab.errors import OutputError, OutputLockedError
from ujstab.outputs import OutputLock, OutputSet

FILES = ("run.png", "run_grid.csv", "run_zones.csv", "run.toml")


def write_set(directory, text, files=FILES):
    with OutputSet(directory, "run") as out:
        for name in files:
            out.path(name).write_text(f"{text} {name}")
    return out


def contents(directory):
    """{name: text} of the visible files, and the hidden entries left over."""
    visible = {p.name: p.read_text() for p in directory.iterdir()
               if not p.name.startswith(".") and p.is_file()}
    hidden = sorted(p.name for p in directory.iterdir() if p.name.startswith("."))
    return visible, hidden


def test_commit_replaces_the_whole_set(tmp_path):
    write_set(tmp_path, "old")
    out = write_set(tmp_path, "new")
    visible, hidden = contents(tmp_path)
    assert visible == {n: f"new {n}" for n in FILES} and hidden == []
    assert out.written == [tmp_path / n for n in FILES]


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError, SystemExit])
def test_any_exception_keeps_the_old_set(tmp_path, exc):
    write_set(tmp_path, "old")
    with pytest.raises(exc):
        with OutputSet(tmp_path, "run") as out:
            out.path(FILES[0]).write_text("half")
            raise exc()
    assert contents(tmp_path) == ({n: f"old {n}" for n in FILES}, [])


def test_a_directory_in_the_way_rolls_back_everything(tmp_path):
    write_set(tmp_path, "old", FILES[:2])
    (tmp_path / FILES[2]).mkdir()
    with pytest.raises(OutputError, match="in the way"):
        write_set(tmp_path, "new")
    visible, hidden = contents(tmp_path)
    assert visible == {n: f"old {n}" for n in FILES[:2]} and hidden == []
    assert (tmp_path / FILES[2]).is_dir() and not (tmp_path / FILES[3]).exists()


def test_a_rename_failing_half_way_rolls_back(tmp_path, monkeypatch):
    write_set(tmp_path, "old")
    real, calls = os.replace, []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 5:  # after two files were swapped in, in the middle of the third
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", flaky)
    with pytest.raises(OutputError, match="old files are unchanged"):
        write_set(tmp_path, "new")
    monkeypatch.setattr(outputs.os, "replace", real)
    assert contents(tmp_path) == ({n: f"old {n}" for n in FILES}, [])


def test_a_signal_during_the_commit_waits_until_the_set_is_complete(tmp_path, monkeypatch):
    write_set(tmp_path, "old")
    real = os.replace

    def interrupted(src, dst):  # Ctrl-C right at the first rename
        os.kill(os.getpid(), signal.SIGINT)
        real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_set(tmp_path, "new")
    monkeypatch.setattr(outputs.os, "replace", real)
    assert contents(tmp_path) == ({n: f"new {n}" for n in FILES}, [])


def test_a_run_killed_mid_commit_is_rolled_back_by_the_next(tmp_path):
    write_set(tmp_path, "old")
    # What a SIGKILL after two of four swaps leaves: the stage with its journal, two old files
    # moved aside, two new ones in place.
    stage = tmp_path / ".run.stage.dead"
    (stage / "new").mkdir(parents=True)
    (stage / "old").mkdir()
    for name in FILES[:2]:
        os.replace(tmp_path / name, stage / "old" / name)
        (tmp_path / name).write_text(f"new {name}")
    for name in FILES[2:]:
        (stage / "new" / name).write_text(f"new {name}")
    (stage / "journal.json").write_text(json.dumps(
        {"files": [[n, True] for n in FILES], "committed": False}))
    assert outputs.recover(tmp_path, "run") == 1
    assert contents(tmp_path) == ({n: f"old {n}" for n in FILES}, [])


def test_a_second_writer_of_the_same_name_is_refused(tmp_path):
    with OutputSet(tmp_path, "run"):
        with pytest.raises(OutputLockedError, match=rf"PID {os.getpid()}.*'run'"):
            with OutputSet(tmp_path, "run"):
                pass
        with OutputSet(tmp_path, "other") as other:  # another name is independent
            other.path("other.csv").write_text("x")
    with OutputSet(tmp_path, "run"):  # released
        pass
    assert contents(tmp_path) == ({"other.csv": "x"}, [])


def test_a_lock_left_by_a_dead_process_does_not_block(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    (tmp_path / ".run.lock").write_text(dead.stdout)  # the file stays, its flock died
    with OutputLock(tmp_path, "run") as lock:
        assert lock.held
    assert not (tmp_path / ".run.lock").exists()


def write_tree_set(directory, text, members=("a", "b")):
    """A set of one summary file and a folder "run" of member folders (like a study)."""
    with OutputSet(directory, "run") as out:
        tree = out.tree("run")
        for member in members:
            (tree / member).mkdir()
            (tree / member / "chart.png").write_text(f"{text} {member}")
        out.path("run_study.csv").write_text(f"{text} summary")
    return out


def tree_contents(directory):
    return {str(p.relative_to(directory)): p.read_text() for p in sorted(directory.rglob("*"))
            if p.is_file()}, sorted(p.name for p in directory.iterdir() if p.name[0] == ".")


def test_a_tree_replaces_the_whole_old_directory(tmp_path):
    write_tree_set(tmp_path, "old", ("a", "b"))
    out = write_tree_set(tmp_path, "new", ("b", "c"))
    assert tree_contents(tmp_path) == ({"run/b/chart.png": "new b", "run/c/chart.png": "new c",
                                        "run_study.csv": "new summary"}, [])
    assert out.written == [tmp_path / "run", tmp_path / "run_study.csv"]


def test_a_failure_after_the_tree_is_swapped_in_restores_the_old_tree(tmp_path, monkeypatch):
    write_tree_set(tmp_path, "old", ("a", "b"))
    before = tree_contents(tmp_path)
    real = os.replace

    def flaky(src, dst):  # the summary's move into place fails, after the folder's succeeded
        if dst == tmp_path / "run_study.csv" and src.parent.name == "new":
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", flaky)
    with pytest.raises(OutputError, match="old files are unchanged"):
        write_tree_set(tmp_path, "new", ("b", "c"))
    monkeypatch.setattr(outputs.os, "replace", real)
    assert tree_contents(tmp_path) == before


def test_a_run_killed_after_its_tree_moved_is_rolled_back_by_the_next(tmp_path):
    write_tree_set(tmp_path, "old", ("a",))
    before = tree_contents(tmp_path)
    stage = tmp_path / ".run.stage.dead"  # SIGKILL after the folder was swapped in
    (stage / "new").mkdir(parents=True)
    (stage / "old").mkdir()
    os.replace(tmp_path / "run", stage / "old" / "run")
    (tmp_path / "run" / "z").mkdir(parents=True)
    (tmp_path / "run" / "z" / "chart.png").write_text("new z")
    (stage / "new" / "run_study.csv").write_text("new summary")
    (stage / "journal.json").write_text(json.dumps(
        {"files": [["run", True, True], ["run_study.csv", True, False]], "committed": False}))
    assert outputs.recover(tmp_path, "run") == 1
    assert tree_contents(tmp_path) == before


def test_a_file_where_the_tree_goes_is_refused(tmp_path):
    (tmp_path / "run").write_text("in the way")
    with pytest.raises(OutputError, match="other than a directory"):
        write_tree_set(tmp_path, "new")
    assert tree_contents(tmp_path) == ({"run": "in the way"}, [])
