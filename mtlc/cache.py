"""What a run may keep for the next one, in the user's cache directory.

Three things are kept, all pure functions of their inputs: Lark's parser tables for the
grammar (mtlc.parser); the per-mode bounds :class:`mtlc.memo.Memo` asks for first in
every solve, :func:`mtlc.reach.max_step` and :func:`mtlc.milp.chord_deviation` (a few
dozen LPs of a dozen variables each, which cost little; what costs is importing
scipy.optimize to solve them, 0.3-0.5 s, most of it scipy parsing its own docstrings);
and the matrix exponentials of the modes' zero-order holds (:func:`kept_expm`: scipy.linalg
takes ~0.2 s to import).

A bound is kept under a digest of the function's source text and of every array it reads,
so an edit to the function or to the mode is a different key; the file is JSON (never
unpickled), replaced whole on each write with what it held merged in (a concurrent run
may lose an entry, never the file), and a file that does not parse is read as empty. The folder must belong to the
user and be closed to others, or nothing is kept (Lark's tables are unpickled).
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

# A file past this many bounds starts again (one per mode and mission). Every store reads
# and rewrites the whole file: at 4096 entries it was 2.9 MB, and a run that stored a few
# hundred bounds (the suite's property tests over random models) spent minutes on it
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

    FILE = "mode-bounds.json"

    def __init__(self):
        # read once, when made: the pipelined composer's threads share one
        folder = user_cache_dir()
        self._path = None if folder is None else os.path.join(folder, self.FILE)
        self._lock = threading.Lock()
        self._data: dict = self._read()

    def _read(self) -> dict:
        if self._path is None:
            return {}
        try:
            with open(self._path, encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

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
        with self._lock:
            # what other stores (another run, the matrix exponentials') kept since
            self._data = {**self._read(), **self._data}
            if len(self._data) >= _ENTRIES:
                self._data.clear()
            # (Python's json writes inf and NaN as Infinity and NaN, and reads them back)
            self._data[key] = (None if value is None
                               else np.asarray(value, float).ravel().tolist())
            tmp = None
            try:
                fd, tmp = tempfile.mkstemp(prefix=".mode-bounds-",
                                           dir=os.path.dirname(self._path))
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    json.dump(self._data, fh)
                os.replace(tmp, self._path)
            except OSError:
                if tmp is not None and os.path.exists(tmp):
                    os.remove(tmp)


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
