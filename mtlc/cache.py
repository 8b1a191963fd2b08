"""What a run may keep for the next one, in the user's cache directory.

Three things are kept, all pure functions of their inputs: Lark's parser tables for the
grammar (mtlc.parser); the per-mode bounds :class:`mtlc.memo.Memo` asks for first in
every solve, :func:`mtlc.reach.max_step` and :func:`mtlc.milp.chord_deviation` (a few
dozen LPs of a dozen variables each, which cost little; what costs is importing
scipy.optimize to solve them, 0.3-0.5 s, most of it scipy parsing its own docstrings);
and the matrix exponentials of the modes' zero-order holds (:func:`kept_expm`: scipy.linalg
takes ~0.2 s to import).

A bound is kept under a digest of the function's source text and of every array it reads,
so an edit to the function or to the mode is a different key. The file is JSON lines
(never unpickled), one ``[key, value]`` per line, read once a process; a store appends
its line in one write, so runs side by side add to it without reading it again, and a
line that does not parse (one cut short) is skipped. Past twice :data:`_ENTRIES` lines
the file is rewritten with the most recently used entries (a line another run appends
meanwhile may be lost, never the file): an entry read while it is older than the newest
:data:`_ENTRIES` lines is appended again, once, so what runs keep reading stays however
many other modes come and go. The folder must belong to the user and be
closed to others, or nothing is kept (Lark's tables are unpickled).
``MTLC_NO_CACHE=1`` turns both off.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import os
import tempfile
import threading

import numpy as np

# The entries a file keeps when it is compacted (one per mode and mission; a run reads the
# whole file when it starts: a quadrotor mode's exponential is ~5 kB)
_ENTRIES = 256


@functools.lru_cache(maxsize=None)
def _source(fn) -> str | None:
    """The function's name and source text, read once a process; None without a source
    to tell an edited function by."""
    try:
        return f"{fn.__module__}.{fn.__qualname__}\n{inspect.getsource(fn)}"
    except (OSError, TypeError):
        return None


def user_cache_dir() -> str | None:
    """``$XDG_CACHE_HOME/mtlc`` (``~/.cache/mtlc``), made if need be; None where it cannot
    be made, is not the user's own, or others may write to it."""
    if os.environ.get("MTLC_NO_CACHE"):
        return None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = os.path.join(base, "mtlc")
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        st = os.stat(folder)
    except OSError:
        return None
    if st.st_uid != os.getuid() or st.st_mode & 0o022 or not os.access(folder, os.W_OK):
        return None
    return folder


class Bounds:
    """The kept per-mode bounds: ``get(fn, arrays)`` is ``fn``'s answer for those inputs
    if a run kept one, ``put(fn, arrays, value)`` keeps it. Arrays of floats only (inf
    round-trip); a value of None is kept too."""

    FILE = "mode-bounds.jsonl"
    _OLD_FILE = "mode-bounds.json"  # one JSON object, rewritten whole on every store

    def __init__(self):
        # read once, when made: the pipelined composer's threads share one
        folder = user_cache_dir()
        self._path = None if folder is None else os.path.join(folder, self.FILE)
        self._lock = threading.Lock()
        self._lines = 0
        self._pos: dict = {}  # key -> the line it was last written at
        self._data: dict = self._read()

    def _read(self) -> dict:
        """The file's entries, and its line count in ``_lines``. What this process read of
        the same file before is kept (:data:`_READ`), and only the lines appended since are
        parsed: a process makes a store per solve, and a full file takes ~40 ms to parse."""
        if self._path is None:
            return {}
        try:
            with open(self._path, "rb") as fh:
                st = os.fstat(fh.fileno())
                with _READ_LOCK:
                    known = _READ.get(self._path)
                if known is not None and known[0] == st.st_ino and known[1] <= st.st_size:
                    _ino, offset, lines, data, pos = known
                    data, pos = dict(data), dict(pos)
                    fh.seek(offset)
                else:
                    offset, lines, data, pos = 0, 0, {}, {}
                tail = fh.read()
        except OSError:
            return {}
        whole = tail[:tail.rfind(b"\n") + 1]  # (a line being written is read next time)
        for line in whole.splitlines():
            lines += 1
            try:
                entry = json.loads(line)
            except ValueError:  # (UnicodeDecodeError is one)
                continue
            if isinstance(entry, list) and len(entry) == 2 and isinstance(entry[0], str):
                data[entry[0]] = entry[1]
                pos[entry[0]] = lines - 1
        with _READ_LOCK:
            _READ[self._path] = (st.st_ino, offset + len(whole), lines, data, pos)
        self._lines = lines
        self._pos.update(pos)
        return dict(data)

    @staticmethod
    def key(fn, arrays) -> str | None:
        source = _source(fn)
        if source is None:
            return None
        h = hashlib.sha256(source.encode())
        for a in arrays:
            if isinstance(a, (int, float)):
                a = np.array([a], float)
            a = np.ascontiguousarray(a, dtype=float)
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
        return h.hexdigest()

    def get(self, fn, arrays):
        """(found, value): value an array or None."""
        key = self.key(fn, arrays)
        with self._lock:
            value = self._data.get(key, KeyError) if key is not None else KeyError
        if value is KeyError:
            return False, None
        if self._pos.get(key, self._lines) < self._lines - _ENTRIES:
            self._store(key, value)  # (in use, and the next compaction would drop it)
        if value is None:
            return True, None
        try:
            return True, np.array(value, float)
        except (TypeError, ValueError):
            return False, None

    def put(self, fn, arrays, value) -> None:
        key = self.key(fn, arrays)
        if key is None or self._path is None:
            return
        # (Python's json writes inf and NaN as Infinity and NaN, and reads them back)
        self._store(key, None if value is None else np.asarray(value, float).ravel().tolist())

    def _store(self, key: str, value) -> None:
        """Keep ``value`` (a list of floats, or None) under ``key``: a line appended to the
        file, or the file compacted with it."""
        if self._path is None:
            return
        line = json.dumps([key, value]) + "\n"
        with self._lock:
            self._data[key] = value
            try:
                if self._lines == 0:
                    self._forget_old_file()
                if self._lines >= 2 * _ENTRIES:
                    self._compact(key)
                else:
                    # one write of a whole line, at the end whatever others appended
                    fd = os.open(self._path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o600)
                    try:
                        os.write(fd, line.encode("utf-8"))
                    finally:
                        os.close(fd)
                    self._pos[key] = self._lines
                    self._lines += 1
            except OSError:
                pass

    def _compact(self, key: str) -> None:
        """Rewrite the file with the :data:`_ENTRIES` entries written last (what other
        runs appended since this one read it is merged in first), ``key``'s the newest."""
        merged = {**self._read(), **self._data}
        self._pos[key] = self._lines
        order = sorted(merged, key=lambda k: self._pos.get(k, self._lines))
        self._data = {k: merged[k] for k in order[-_ENTRIES:]}
        self._pos = {k: i for i, k in enumerate(self._data)}
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=".mode-bounds-", dir=os.path.dirname(self._path))
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                for k, v in self._data.items():
                    fh.write(json.dumps([k, v]) + "\n")
            os.replace(tmp, self._path)
            self._lines = len(self._data)
        except OSError:
            if tmp is not None and os.path.exists(tmp):
                os.remove(tmp)

    def _forget_old_file(self) -> None:
        old = os.path.join(os.path.dirname(self._path), self._OLD_FILE)
        if os.path.exists(old):
            os.remove(old)


# path -> (inode, bytes read, lines, entries, the line of each) of what this process has
# read of a file
_READ: dict = {}
_READ_LOCK = threading.Lock()

_STORES: dict = {}  # cache folder -> the process's store for it (a test may move the folder)
_STORES_LOCK = threading.Lock()


def kept_expm(M: np.ndarray) -> np.ndarray:
    """scipy.linalg.expm(M), kept for the next run (module docstring)."""
    M = np.asarray(M, float)
    folder = user_cache_dir()
    with _STORES_LOCK:
        store = _STORES.get(folder)
        if store is None:
            store = _STORES[folder] = Bounds()
    found, E = store.get(kept_expm, [M])
    if found and E is not None and E.size == M.size:
        return E.reshape(M.shape)
    from scipy.linalg import expm

    E = expm(M)
    store.put(kept_expm, [M], E)
    return E
