"""The benchmark's mission generator writes missions the checker accepts."""

import sys

import pytest

from conftest import ROOT
from mtlc.checker import check, load
from mtlc.errors import Source
from mtlc.parser import parse

sys.path.insert(0, str(ROOT / "benchmarks"))
from generate import rescue  # noqa: E402


def load_text(text):
    return check(parse(text, "g.mtl"), Source("g.mtl", text))


@pytest.mark.parametrize("vehicles,steps,pillars", [(1, 50, 0), (3, 20, 2), (8, 50, 8), (1, 80, 4), (1, 30, 0)])
def test_generated_missions_check(vehicles, steps, pillars):
    m = load_text(rescue(vehicles, steps, pillars))
    assert len(m.vehicles) == vehicles
    assert abs(m.dt - 10.0 / steps) < 1e-12
    assert m.vehicles[0].tasks[2].horizon == steps  # a 10 s window
    if pillars:
        assert "P" in m.obstacles and len(m.regions["P"].pieces) == pillars * ((vehicles + 1) // 2)


def test_two_vehicles_are_the_rescue_mission():
    """Same modes and windows as missions/rescue.mtl, sub-task by sub-task."""
    g = load_text(rescue(2))
    r = load(ROOT / "missions" / "rescue.mtl")
    for gv, rv in zip(g.vehicles, r.vehicles):
        assert [(t.mode, t.horizon) for t in gv.tasks] == [(t.mode, t.horizon) for t in rv.tasks]
        assert (gv.x0 == rv.x0).all()
