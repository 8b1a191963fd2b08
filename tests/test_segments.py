"""Safe between samples: the straight segment between consecutive samples, and the plan's own
motion inside each step, stay out of every obstacle (docs/encoding.md, "Between samples")."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mtlc.checker import load
from mtlc.cli import app
from mtlc.geometry import Polytope
from mtlc.milp import chord_deviation
from mtlc.verify import segment_penetration

from conftest import MISSIONS

runner = CliRunner()
SURVEY = MISSIONS.parent / "tests" / "fixtures" / "export" / "survey.mtl"
LANE = MISSIONS.parent / "tests" / "fixtures" / "segments" / "lane.mtl"


def test_segment_penetration_is_exact():
    box = Polytope.box([0, 0], [1, 1])
    # through the middle: half a unit deep at the centre
    assert segment_penetration(box.A, box.b, np.array([-1.0, 0.5]), np.array([2.0, 0.5])) \
        == pytest.approx(0.5)
    # cutting a corner: both ends outside, the middle (0.9, 0.9) 0.1 inside both faces
    d = segment_penetration(box.A, box.b, np.array([0.7, 1.1]), np.array([1.1, 0.7]))
    assert d == pytest.approx(0.1, abs=1e-12)
    # passing by: negative, the distance it keeps
    assert segment_penetration(box.A, box.b, np.array([-1.0, 1.5]), np.array([2.0, 1.5])) \
        == pytest.approx(-0.5)
    # the samples alone would never see the corner cut
    for p in ([0.7, 1.1], [1.1, 0.7]):
        assert np.min(box.b - box.A @ np.array(p)) < 0


def test_chord_bound_from_the_mode_limits():
    m = load(MISSIONS / "rescue.mtl")
    steer = m.vehicles[0].modes["steer"]
    d = chord_deviation(steer, m.dt)
    # horizontal: g * 15 deg of tilt (the linear model's a = g theta); vertical: the thrust
    # range [0, 2 m g] around m g, so |a_z| <= g; times dt^2 / 8
    assert d[0] == pytest.approx(9.81 * np.radians(15) * 0.2 ** 2 / 8, rel=1e-6)
    assert d[2] == pytest.approx(9.81 * 0.2 ** 2 / 8, rel=1e-6)
    di = load(MISSIONS / "reach_avoid.mtl").vehicles[0].modes["move"]
    assert chord_deviation(di, 0.5) == pytest.approx([0.5 * 0.25 / 8] * 2)


def _straight_cuts(doc) -> float:
    """The deepest any straight segment between consecutive samples goes into an obstacle,
    from a result file alone."""
    worst = -np.inf
    for v in doc["vehicles"]:
        P = np.array([r["position"] for r in v["trajectory"]])
        for o in doc["obstacles"]:
            for piece in doc["regions"][o]:
                A, b = np.array(piece["A"]), np.array(piece["b"])
                for p, q in zip(P, P[1:]):
                    worst = max(worst, segment_penetration(A, b, p, q))
    return worst


@pytest.mark.parametrize("name", ["hop", "swap", "reach_avoid"])
def test_no_segment_enters_an_obstacle(name, tmp_path):
    """Every mission in missions/: these, the rescue below, narrow_passage in
    test_solve.py's robustness test and stlpy's six in test_stlpy.py (both assert every
    monitor check, the between-samples one included)."""
    path = tmp_path / "r.json"
    res = runner.invoke(app, ["solve", str(MISSIONS / f"{name}.mtl"), "-q", "--solver", "highs",
                              "--json", str(path)])
    assert res.exit_code == 0, res.output
    doc = json.loads(path.read_text())
    assert _straight_cuts(doc) <= 1e-5
    checks = {c["name"]: c for c in doc["checks"]}
    for v in doc["vehicles"]:
        if doc["obstacles"]:
            c = checks[f"{v['name']}: clear of obstacles between samples"]
            assert c["ok"] and c["required"]


def test_the_rescue_no_longer_cuts_the_window(rescue_result):
    """The plan the issue flew cut the window's edge by 22 mm between q1's samples 182 and
    183; now every segment, and the motion inside each step, clears O."""
    res, doc, _ = rescue_result
    assert res.exit_code == 0, res.output
    assert _straight_cuts(doc) < 0
    checks = {c["name"]: c for c in doc["checks"]}
    for v in ("q1", "q2"):
        c = checks[f"{v}: clear of obstacles between samples"]
        assert c["ok"] and c["required"], c
        inside = checks[f"{v}: inside required regions between samples"]
        assert inside["ok"] and inside["required"], inside


def test_samples_only_is_reported_not_hidden(tmp_path):
    path = tmp_path / "r.json"
    res = runner.invoke(app, ["solve", str(SURVEY), "-q", "--segments", "samples",
                              "--json", str(path)])
    assert res.exit_code == 0, res.output
    assert "planned at the samples only" in res.output and "into pillar" in res.output
    doc = json.loads(path.read_text())
    c = next(c for c in doc["checks"] if "between samples" in c["name"])
    assert not c["ok"] and not c["required"]
    assert _straight_cuts(doc) > 0.01  # the effort-optimal plan does cut the pillar's corner


def test_the_control_points_bound_the_motion_inside_a_step():
    """Each face's polynomial along a step, from its Bernstein coefficients, is the mode's
    own ZOH motion (to rounding; with drag, to the cut series' tail), and so stays within
    them."""
    from math import comb

    from mtlc.dynamics import zoh
    from mtlc.milp import face_control_points

    from mtlc.checker import check
    from mtlc.errors import Source
    from mtlc.parser import parse

    m = load(MISSIONS / "rescue.mtl")
    text = (MISSIONS / "rescue.mtl").read_text().replace("max_torque 0.1 N*m",
                                                          "max_torque 0.1 N*m  drag 0.1")
    dragged = check(parse(text, "d.mtl"), Source("d.mtl", text))  # M not nilpotent: a cut series
    rng = np.random.default_rng(1)
    for model in [m.vehicles[0].modes[name].dynamics for name in ("steer", "takeoff")] + [
            dragged.vehicles[0].modes["steer"].dynamics]:
        for a in (np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0.6, -0.8, 0])):
            ws = face_control_points(model, m.dt, a)
            assert ws is not None
            for _ in range(5):
                x = model.x_trim + rng.normal(0, 0.2, model.n)
                du = rng.normal(0, 0.3, model.m)
                z = np.r_[x, du, 1.0]
                p0 = a @ x[list(model.position)]
                p1 = a @ model.step(x, du)[list(model.position)]
                beta = [p0] + [w @ z for w in ws] + [p1]
                D = len(beta) - 1
                for s in np.linspace(0, 1, 11):
                    Ad, Bd, cd = zoh(model.A, model.B, model.c, m.dt * s)
                    exact = a @ (Ad @ x + Bd @ du + cd)[list(model.position)]
                    poly = sum(comb(D, i) * s ** i * (1 - s) ** (D - i) * b
                               for i, b in enumerate(beta))
                    assert poly == pytest.approx(exact, abs=1e-9)
                    assert min(beta) - 1e-9 <= exact <= max(beta) + 1e-9
    assert face_control_points(load(MISSIONS / "stlpy" / "reach_avoid.mtl")
                               .vehicles[0].modes["move"].dynamics, 1.0, [1.0, 0]) == []


@pytest.mark.parametrize("fixture,vehicle,region", [("lane", "q", "lane"), ("corner", "r", "ell")])
def test_a_required_region_holds_between_samples(tmp_path, fixture, vehicle, region):
    """lane: a quadrotor touches the lane's side at a checkpoint, and planned at the samples
    only its motion bulges out of the lane between two of them. corner: an L-shaped corridor
    (a union of two boxes), whose corner the samples-only chord cuts. Planned safe, both stay
    inside (checked, and required)."""
    runs = {}
    for segments in ("samples", "safe"):
        path = tmp_path / f"{segments}.json"
        res = runner.invoke(app, ["solve", str(LANE.with_name(f"{fixture}.mtl")), "-q",
                                  "--segments", segments, "--json", str(path)])
        assert res.exit_code == 0, res.output
        doc = json.loads(path.read_text())
        runs[segments] = next(c for c in doc["checks"] if c["name"]
                              == f"{vehicle}: inside required regions between samples")
    assert not runs["samples"]["ok"] and not runs["samples"]["required"]
    assert f"leaves {region}" in runs["samples"]["detail"]
    assert runs["safe"]["ok"] and runs["safe"]["required"]


def test_a_robust_plan_held_between_samples_measures_more_than_its_rho(tmp_path):
    """Held between samples, a robust plan's samples keep rho plus the chord's allowance
    from the gate's edges, so the monitor measures more than the MILP's rho: a floor, not an
    equality (CBC proved this rho optimal and mtlc used to call the plan a bug)."""
    path = tmp_path / "r.json"
    res = runner.invoke(app, ["solve", str(LANE.with_name("gate.mtl")), "-q", "--solver", "cbc",
                              "--json", str(path)])
    assert res.exit_code == 0, res.output
    go = json.loads(path.read_text())["vehicles"][0]["subtasks"][1]
    assert go["status"] == "optimal"
    assert go["spec_robustness"] > go["milp_robustness"] + 1e-3
    checks = {c["name"]: c for c in json.loads(path.read_text())["checks"]}
    assert checks["q: clear of obstacles between samples"]["ok"]


EDGE = """
workspace [0, 10] x [0, 10]
timestep 1 s
region pad  = box [4, 6] x [4, 6]
region zone = box [5, 10] x [0, 10]
region home = box [0, 1] x [4, 6]
model di = double_integrator { max_accel 0.5 m/s^2  max_speed 1 m/s }
vehicle r : di {
    start (8, 5)
    task there : move { eventually [0, 6 s] in pad }
    task back  : move { eventually [0, 10 s] in home and always not in zone }
}
"""


@pytest.mark.parametrize("avoid", ["not in zone", "not (in zone or in far)"])
def test_a_handoff_clears_what_the_next_sub_task_keeps_out_by_its_chord(tmp_path, avoid):
    """`there` would end on zone's face (the nearest of pad outside it, which `back`'s
    step 0 asks for), but `back` holds its first segment out of zone by epsilon plus its
    mode's chord deviation: the hand-off must clear zone by as much, or `back` has no plan
    (it had none, "cannot be met")."""
    path = tmp_path / "edge.mtl"
    path.write_text(EDGE.replace("always not in zone", f"always {avoid}").replace(
        "region home", "region far  = box [0, 1] x [9, 10]\nregion home"))
    out = tmp_path / "edge.json"
    result = runner.invoke(app, ["solve", str(path), "-q", "--json", str(out)])
    assert result.exit_code == 0, result.output
    m = load(path)
    chord = chord_deviation(m.vehicles[0].modes["move"], m.dt)
    assert chord[0] > 0.01  # the fixture tests something: a real deviation to clear by
    plan = json.loads(out.read_text())
    handoff = next(p["position"] for p in plan["vehicles"][0]["trajectory"]
                   if p["step"] == plan["vehicles"][0]["subtasks"][0]["end_step"])
    assert handoff[0] <= 5 - m.settings.epsilon - chord[0] + 1e-6
