"""All-or-nothing sets of output files, and a lock per output name.

A run (a sweep, the frequency tables, a simulation) writes several files that belong together:
a chart, its grid, its zones, its resolved config. A reader must never find a mix of old and
new ones. :class:`OutputSet` gives that guarantee:

    with OutputSet("outputs", "fig2") as out:       # takes the lock .fig2.lock first
        result = compute()                          # a second run of "fig2" is refused here
        write_chart(out.path("fig2.png"))           # files go to a private staging directory
        write_grid(out.path("fig2_grid.csv"))
    out.written                                     # the final paths, after a commit

A set may also hold whole directories (``out.tree("fig2_members")``): the directory is built
in the staging area and replaces the old one as a single entry of the set, so a parameter
study's member folders and its summary files change together. ``out.commit()`` commits
before the ``with`` block ends (the lock is kept until it ends), for a caller that must know
the outputs are in place before it cleans up something else (the task cache).

How. Files are written into a staging directory ``.NAME.stage.XXXX/`` inside the target
directory (same file system, so renames are atomic). The commit first checks that nothing
but regular files (or symlinks) stands where the outputs go, writes a journal of the planned
moves, then moves each existing output aside into the staging directory and the new one into
place. SIGINT and SIGTERM are held back during the commit and the clean-up (a few renames),
so they take effect only afterwards; any error during the commit rolls every file back to the
old one. A process that dies where no signal can be blocked (SIGKILL, power loss) leaves its
staging directory with its journal: the next run that takes the same lock finds it and
finishes the roll-back (:func:`recover`), so the set is old again and nothing piles up.

Locking. :class:`OutputLock` is an ``flock`` on ``.NAME.lock`` in the target directory, with
the holder's PID written into it for the message. The kernel drops the lock when its holder
dies, so a stale lock never blocks; the file is removed on release. A second run of the same
name in the same directory raises :class:`OutputLockedError` at once, before it computes.

Resumable runs can keep their cache beside the set (e.g. ``.NAME.partial/``) under the same
lock: hold an :class:`OutputLock` (or an open :class:`OutputSet`, whose ``lock`` it is) while
reading and writing it.

Nothing here knows what the files contain.
"""

import errno
import fcntl
import json
import os
import shutil
import signal
import stat
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError, OutputLockedError

_JOURNAL = "journal.json"
_NEW, _OLD = "new", "old"
_DEFERRED = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def deferred_signals():
    """Hold back SIGINT and SIGTERM for the body; any that arrive are re-raised after it.

    The Python-level handlers are swapped (a mask would not do: with worker threads alive,
    the kernel hands the signal to another thread and Python still interrupts the main one).
    Only possible in the main thread; elsewhere the body runs unprotected.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending = []

    def hold(signum, frame):
        pending.append(signum)

    previous = {s: signal.signal(s, hold) for s in _DEFERRED}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)


def _stage_prefix(name):
    return f".{name}.stage."


class OutputLock:
    """Exclusive right to write the outputs named ``name`` into ``directory``.

    ``acquire()`` raises :class:`OutputLockedError` naming the holder's PID if another live
    process holds it. Re-entrant use in one process is not supported. Also a context manager.
    """

    def __init__(self, directory, name):
        self.directory = Path(directory)
        self.name = name
        self.path = self.directory / f".{name}.lock"
        self._fd = None

    def acquire(self):
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                raise OutputLockedError(
                    f"{self.directory}: another ujstab run{self._holder()} is writing the "
                    f"outputs named '{self.name}' here; wait for it to finish or use another "
                    "--out directory or name") from None
            # The file may have been unlinked by a releasing holder between open and flock:
            # then we locked a dead inode and must start again.
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def _holder(self):
        try:
            pid = int(self.path.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return ""
        return f" (PID {pid})"

    def release(self):
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # still locked: nobody else can be using it
        finally:
            os.close(self._fd)
            self._fd = None

    @property
    def held(self):
        return self._fd is not None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


def recover(directory, name):
    """Undo what dead runs of ``name`` left in ``directory``: roll back half-done commits and
    remove their staging directories. Call only while holding the name's :class:`OutputLock`.
    Returns the number of staging directories removed."""
    directory = Path(directory)
    removed = 0
    for stage in sorted(directory.glob(_stage_prefix(name) + "*")):
        if not stage.is_dir() or stage.is_symlink():
            continue
        journal = stage / _JOURNAL
        if journal.exists():
            try:
                plan = json.loads(journal.read_text())
            except (OSError, ValueError):
                plan = None
            if plan is not None and not plan.get("committed"):
                _roll_back(directory, stage, plan["files"])
        shutil.rmtree(stage, ignore_errors=True)
        removed += 1
    return removed


def _roll_back(directory, stage, files):
    """Restore each planned entry to its old state, whichever step of its move was reached.

    files : list of [filename, had_old] or [filename, had_old, is_tree] (a directory entry).
    Per entry the commit did (1) final → old/ when there was an old one, then (2) new/ → final.
    """
    for filename, had_old, *tree in files:
        final, new, old = directory / filename, stage / _NEW / filename, stage / _OLD / filename
        step2 = not os.path.lexists(new) and os.path.lexists(final)
        if had_old:
            if os.path.lexists(old):  # step 1 done: the old entry is safe in old/
                if tree and tree[0] and step2:  # a directory cannot be renamed over another
                    os.replace(final, new)
                os.replace(old, final)
        elif step2:
            if tree and tree[0] and not final.is_symlink():
                shutil.rmtree(final)
            else:
                final.unlink()


class OutputSet:
    """A set of files that appears in ``directory`` complete, or not at all.

    directory : where the files go (created if missing).
    name : names the lock (``.NAME.lock``) and the staging directory; usually the basename
        shared by the set's files.

    ``path(filename)`` gives the staging path to write ``filename`` to. Leaving the ``with``
    block normally commits every file at once (:attr:`written` then lists the final paths, in
    the order of the ``path`` calls); leaving it by any exception, KeyboardInterrupt included,
    discards them, and the old files stay as they were. Errors of the commit itself (e.g. a
    directory standing where a file goes) raise :class:`OutputError` after the roll-back.
    """

    def __init__(self, directory, name="outputs"):
        self.directory = Path(directory)
        self.name = name
        self.lock = OutputLock(self.directory, name)
        self.written = []
        self._files = []
        self._trees = set()
        self._committed = False
        self._stage = None
        self._keep_stage = False  # a failed roll-back: the stage holds the old files

    def __enter__(self):
        self.directory.mkdir(parents=True, exist_ok=True)
        self.lock.acquire()
        try:
            recover(self.directory, self.name)
            self._stage = Path(tempfile.mkdtemp(prefix=_stage_prefix(self.name),
                                                dir=self.directory))
            (self._stage / _NEW).mkdir()
            (self._stage / _OLD).mkdir()
        except BaseException:
            self._cleanup()
            raise
        return self

    def path(self, filename):
        """Where to write ``filename`` (a plain basename) of the set."""
        if self._stage is None:
            raise RuntimeError("OutputSet.path() is only valid inside the with block")
        if Path(filename).name != filename or filename in ("", ".", ".."):
            raise ValueError(f"an output file name must be a plain basename, got {filename!r}")
        if filename not in self._files:
            self._files.append(filename)
        return self._stage / _NEW / filename

    def tree(self, dirname):
        """A directory ``dirname`` (a plain basename) of the set, created empty in the staging
        area: fill it with files and subdirectories. At the commit it replaces the whole old
        directory of that name, whatever that held."""
        path = self.path(dirname)
        path.mkdir()
        self._trees.add(dirname)
        return path

    def commit(self):
        """Put the set in place now (see the class docstring); leaving the ``with`` block
        afterwards only releases the lock. Raises :class:`OutputError` after a roll-back."""
        if self._stage is None:
            raise RuntimeError("OutputSet.commit() is only valid inside the with block")
        if not self._committed:
            with deferred_signals():
                self._commit()
                self._committed = True
        return self.written

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                self.commit()
        finally:
            with deferred_signals():
                self._cleanup()
        return False

    def _commit(self):
        finals = [self.directory / f for f in self._files]
        for filename, final in zip(self._files, finals):
            if not os.path.lexists(self._stage / _NEW / filename):
                raise OutputError(f"{final}: was announced but never written")
            try:
                mode = os.lstat(final).st_mode
            except FileNotFoundError:
                continue
            if filename in self._trees:
                if not stat.S_ISDIR(mode):
                    raise OutputError(f"{final}: something other than a directory is in the "
                                      "way; move it, then run again")
            elif not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
                raise OutputError(f"{final}: something other than a file is in the way; "
                                  "move it, then run again")
        plan = [[f, os.path.lexists(final), f in self._trees]
                for f, final in zip(self._files, finals)]
        journal = self._stage / _JOURNAL
        _write_synced(journal, {"files": plan, "committed": False})
        try:
            for filename, had_old, _ in plan:
                final = self.directory / filename
                if had_old:
                    os.replace(final, self._stage / _OLD / filename)
                os.replace(self._stage / _NEW / filename, final)
        except OSError as exc:
            try:
                _roll_back(self.directory, self._stage, plan)
            except OSError as again:
                self._keep_stage = True  # recover() finishes the roll-back next time
                raise OutputError(f"{self.directory}: writing the outputs failed ({exc}) and "
                                  f"so did restoring the old ones ({again}); the old files "
                                  f"are kept in {self._stage}") from None
            raise OutputError(f"{self.directory}: cannot put the outputs in place "
                              f"({exc.strerror or exc}); the old files are unchanged") from None
        _write_synced(journal, {"files": plan, "committed": True})
        self.written = finals

    def _cleanup(self):
        try:
            if self._stage is not None and not self._keep_stage:
                shutil.rmtree(self._stage, ignore_errors=True)
                self._stage = None
        finally:
            self.lock.release()


def _write_synced(path, data):
    temp = path.with_suffix(".tmp")
    with open(temp, "w") as fh:
        json.dump(data, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(temp, path)
