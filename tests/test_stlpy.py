"""stlpy 0.3.0's six MILP benchmarks (missions/stlpy/, written by
benchmarks/stlpy_missions.py from stlpy's own scenario objects): mtlc's proven-optimal
robustness equals the optimum of stlpy's own MILP (../shared/peers/stlpy-scenarios.md)."""

import pytest

from mtlc.checker import load
from mtlc.compose import plan_mission
from mtlc.solver import Status
from mtlc.verify import verify_plan

from conftest import MISSIONS

STLPY_OPTIMUM = {"reach_avoid": 0.5, "either_or": 0.5, "narrow_passage": 0.4,
                 "random_multitarget": 0.5, "door_puzzle": 0.4, "stepping_stones": 0.052717}


@pytest.mark.parametrize("name", sorted(STLPY_OPTIMUM))
def test_stlpy_scenario_reaches_stlpys_optimal_robustness(name):
    plan = plan_mission(load(MISSIONS / "stlpy" / f"{name}.mtl"), solver="highs")
    checks = verify_plan(plan)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    (sp,) = plan.vehicles[0].subpaths
    assert sp.result.status is Status.OPTIMAL
    assert sp.milp_robustness == pytest.approx(STLPY_OPTIMUM[name], abs=1e-4)
    assert sp.spec_robustness == pytest.approx(STLPY_OPTIMUM[name], abs=1e-4)


@pytest.mark.parametrize("name, seed, sizes", [
    ("random_multitarget", 0, [("obstacle1", 2)] + [(f"target{g}_{j}", 1)
                                                    for g in range(1, 6) for j in (1, 2)]),
    ("stepping_stones", 1, [(f"stone{i}", 1) for i in range(1, 16)])])
def test_random_scenarios_have_stlpys_own_draws(name, seed, sizes):
    """stlpy draws x, y = uniform(0, 9) per rectangle after np.random.seed(seed), in this
    order; the committed missions hold exactly those rectangles (and every state bounded
    both ways, as in stlpy's examples)."""
    import numpy as np

    m = load(MISSIONS / "stlpy" / f"{name}.mtl")
    np.random.seed(seed)
    for region, size in sizes:
        x, y = np.random.uniform(0, 9), np.random.uniform(0, 9)
        (P,) = m.regions[region].pieces
        box = sorted(float(b) * float(a.sum()) for a, b in zip(P.A, P.b))
        assert box == pytest.approx(sorted([x, y, x + size, y + size]), abs=1e-12)
    G, h = m.vehicles[0].modes["move"].phases[0]
    assert len(h) == 8
