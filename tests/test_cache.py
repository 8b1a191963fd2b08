"""What a run keeps for the next (mtlc.cache): the per-mode bounds, exactly as computed."""

import json
import os

import numpy as np
import pytest

from mtlc import reach
from mtlc.cache import Bounds, user_cache_dir
from mtlc.checker import load
from mtlc.memo import Memo

from conftest import MISSIONS


@pytest.fixture(scope="module")
def rescue():
    return load(MISSIONS / "rescue.mtl")


@pytest.fixture
def cache_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("MTLC_NO_CACHE", raising=False)
    return tmp_path / "mtlc"


def _modes(mission):
    return {id(v.modes[t.mode]): v.modes[t.mode] for v in mission.vehicles for t in v.tasks}


def test_a_later_run_reads_the_bounds_an_earlier_one_computed(rescue, cache_home, monkeypatch):
    modes = list(_modes(rescue).values())
    first = Memo()
    steps = [first.max_step(m.dynamics, m) for m in modes]
    chords = [first.chord(m, rescue.dt) for m in modes]
    assert (cache_home / Bounds.FILE).exists()
    assert oct(os.stat(cache_home).st_mode & 0o777) == "0o700"

    def no_lp(*a, **k):
        raise AssertionError("an LP was solved for a kept bound")

    with pytest.raises(AssertionError):  # (the patch below is where the bounds' LPs go)
        with monkeypatch.context() as mp:
            mp.setattr("scipy.optimize.linprog", no_lp)
            reach.max_step(modes[0].dynamics, modes[0])

    monkeypatch.setattr("scipy.optimize.linprog", no_lp)  # what both bounds solve with
    later = Memo()
    for m, s, c in zip(modes, steps, chords):
        np.testing.assert_array_equal(later.max_step(m.dynamics, m), s)
        np.testing.assert_array_equal(later.chord(m, rescue.dt), c)


def test_an_edited_mode_or_function_is_another_key(rescue):
    mode = next(iter(_modes(rescue).values()))
    arrays = [mode.du_lo, mode.du_hi]
    k = Bounds.key(reach.max_step, arrays)
    assert k == Bounds.key(reach.max_step, [a.copy() for a in arrays])
    assert k != Bounds.key(reach.max_step, [mode.du_lo, mode.du_hi * 2])
    assert k != Bounds.key(reach.backward_tighten, arrays)


def test_values_round_trip_and_a_damaged_file_is_empty(cache_home):
    b = Bounds()
    b.put(reach.max_step, [np.ones(2)], np.array([0.1, np.inf]))
    b.put(reach.max_step, [np.zeros(2)], None)
    again = Bounds()
    found, v = again.get(reach.max_step, [np.ones(2)])
    assert found and v[0] == 0.1 and v[1] == np.inf
    assert again.get(reach.max_step, [np.zeros(2)]) == (True, None)
    assert again.get(reach.max_step, [np.full(2, 3.0)]) == (False, None)
    (cache_home / Bounds.FILE).write_text("{not json")
    assert Bounds().get(reach.max_step, [np.ones(2)]) == (False, None)
    (cache_home / Bounds.FILE).write_text(json.dumps({"x": 1}))
    assert Bounds().get(reach.max_step, [np.ones(2)]) == (False, None)


def test_nothing_is_kept_when_asked_not_to_or_where_others_may_write(cache_home, monkeypatch):
    monkeypatch.setenv("MTLC_NO_CACHE", "1")
    assert user_cache_dir() is None
    Bounds().put(reach.max_step, [np.ones(2)], np.ones(2))
    assert not cache_home.exists()
    monkeypatch.delenv("MTLC_NO_CACHE")
    assert user_cache_dir() == str(cache_home)
    os.chmod(cache_home, 0o777)
    assert user_cache_dir() is None


def test_the_zero_order_holds_are_kept_exactly_and_with_the_bounds(cache_home, monkeypatch):
    """A later run gets each mode's matrix exponential back bit for bit, without scipy;
    a second store writing the file (the Memo's bounds) keeps what the first one kept."""
    import mtlc.cache
    from mtlc.cache import kept_expm
    from mtlc.dynamics import zoh

    A = np.array([[0.0, 1.0], [-2.0, -0.3]])
    B = np.array([[0.0], [1.0]])
    c = np.array([0.0, -9.81])
    first = zoh(A, B, c, 0.2)
    Bounds().put(reach.max_step, [np.ones(2)], np.ones(2))  # another store, writing after
    monkeypatch.setattr(mtlc.cache, "_STORES", {})  # as a new run: read from the file

    def no_scipy(M):
        raise AssertionError("scipy's expm for a kept exponential")

    monkeypatch.setattr("scipy.linalg.expm", no_scipy)
    for got, want in zip(zoh(A, B, c, 0.2), first):
        np.testing.assert_array_equal(got, want)
    assert Bounds().get(reach.max_step, [np.ones(2)]) == (True, pytest.approx(np.ones(2)))
    with pytest.raises(AssertionError):  # another dt is another key
        kept_expm(np.zeros((2, 2)) + 0.1)


def test_runs_side_by_side_each_add_a_line_and_a_torn_one_is_skipped(cache_home):
    """Two stores made before either wrote (two runs at once) both keep their bound: each
    appends a line, neither rewrites what the other wrote; a line cut short is skipped."""
    a, b = Bounds(), Bounds()
    a.put(reach.max_step, [np.ones(2)], np.ones(2))
    b.put(reach.max_step, [np.zeros(2)], np.zeros(2))
    with open(cache_home / Bounds.FILE, "a") as fh:
        fh.write('["abc", [1.0, 2')
    later = Bounds()
    assert later.get(reach.max_step, [np.ones(2)])[0]
    assert later.get(reach.max_step, [np.zeros(2)])[0]
    assert len((cache_home / Bounds.FILE).read_text().splitlines()) == 3


def test_a_long_file_is_compacted_to_the_newest_entries(cache_home, monkeypatch):
    import mtlc.cache

    monkeypatch.setattr(mtlc.cache, "_ENTRIES", 4)
    b = Bounds()
    for i in range(9):
        b.put(reach.max_step, [np.full(1, float(i))], np.full(1, float(i)))
    lines = (cache_home / Bounds.FILE).read_text().splitlines()
    assert len(lines) <= 8
    later = Bounds()
    assert later.get(reach.max_step, [np.full(1, 8.0)]) == (True, pytest.approx([8.0]))
    assert later.get(reach.max_step, [np.full(1, 0.0)]) == (False, None)


def test_an_entry_runs_keep_reading_outlives_compactions(cache_home, monkeypatch):
    """Compaction keeps the entries written last, and an entry read while it is old enough
    to be dropped is written again: one mode used by every run stays, however many others
    come and go."""
    import mtlc.cache

    monkeypatch.setattr(mtlc.cache, "_ENTRIES", 4)
    Bounds().put(reach.max_step, [np.zeros(1)], np.zeros(1))  # the mode every run reads
    for i in range(1, 30):
        run = Bounds()  # a new run: it reads the kept mode, and keeps one of its own
        assert run.get(reach.max_step, [np.zeros(1)]) == (True, pytest.approx([0.0]))
        run.put(reach.max_step, [np.full(1, float(i))], np.full(1, float(i)))
    lines = (cache_home / Bounds.FILE).read_text().splitlines()
    assert len(lines) <= 8
    assert Bounds().get(reach.max_step, [np.full(1, 29.0)])[0]
    assert not Bounds().get(reach.max_step, [np.full(1, 1.0)])[0]  # used once, long ago


def test_the_old_whole_file_store_is_removed(cache_home):
    cache_home.mkdir(mode=0o700)
    (cache_home / "mode-bounds.json").write_text("{}")
    Bounds().put(reach.max_step, [np.ones(2)], np.ones(2))
    assert not (cache_home / "mode-bounds.json").exists()


def test_a_later_store_in_the_process_reads_what_was_appended_since(cache_home):
    """A process keeps what it read of the file and parses only the lines appended since
    (by itself or another run); a file rewritten in place is read again from its start."""
    first = Bounds()
    first.put(reach.max_step, [np.ones(2)], np.ones(2))
    other = Bounds.key(reach.max_step, [np.zeros(2)])
    with open(cache_home / Bounds.FILE, "a") as fh:  # another run's line
        fh.write(json.dumps([other, [3.0, 4.0]]) + "\n")
    later = Bounds()
    assert later.get(reach.max_step, [np.ones(2)])[0]
    assert later.get(reach.max_step, [np.zeros(2)]) == (True, pytest.approx([3.0, 4.0]))
    (cache_home / Bounds.FILE).write_text(json.dumps([other, [5.0]]) + "\n")
    again = Bounds()
    assert again.get(reach.max_step, [np.ones(2)]) == (False, None)
    assert again.get(reach.max_step, [np.zeros(2)]) == (True, pytest.approx([5.0]))
