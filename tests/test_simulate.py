"""The closed loop: the nonlinear plant alone, the SE(3) controller on simple references, and
plans flown with and without disturbances (docs/simulation.md)."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from mtlc import plant, tracking
from mtlc.cli import app
from mtlc.simulate import Disturbances, simulate

from conftest import MISSIONS

runner = CliRunner()
J = [0.0023, 0.0, 0.0, 0.0, 0.0023, 0.0, 0.0, 0.0, 0.004]


def body(**kw) -> plant.Body:
    args = dict(mass=0.5, inertia=J, gravity=9.81, drag=(0.0, 0.0, 0.0), min_thrust=0.0,
                max_thrust=math.inf, max_torque=(math.inf,) * 3, floor=-math.inf)
    return plant.Body(**(args | kw))


def run(b, s, f, M, seconds, rate=200.0, force=(0.0, 0.0, 0.0)):
    out = [s]
    for _ in range(int(round(seconds * rate))):
        s = plant.rk4_step(b, s, f, M, force, 1 / rate)
        out.append(s)
    return out


# ---------------------------------------------------------------- the plant alone

def test_free_fall_follows_g_t2_over_2():
    b = body()
    traj = run(b, plant.rest((1, 2, 100)), 0.0, (0, 0, 0), 3.0)
    for i in (100, 400, 600):
        t = i / 200
        assert traj[i][2] == pytest.approx(100 - 9.81 * t * t / 2, abs=1e-9)
        assert traj[i][5] == pytest.approx(-9.81 * t, abs=1e-9)
        assert traj[i][:2] == (1.0, 2.0) or traj[i][:2] == [1.0, 2.0]


def test_constant_torque_gives_tau_t_over_I_of_rate():
    b = body()
    tau = 0.01
    traj = run(b, plant.rest((0, 0, 10)), 0.5 * 9.81, (tau, 0.0, 0.0), 1.0)
    for i in (50, 200):
        assert traj[i][15] == pytest.approx(tau * (i / 200) / 0.0023, rel=1e-9)
        assert traj[i][16] == pytest.approx(0.0, abs=1e-12)
    # and the body has rolled by tau t^2 / (2 I)
    R = np.array(traj[200][6:15]).reshape(3, 3)
    roll = math.atan2(R[2, 1], R[2, 2])
    assert roll == pytest.approx(tau * 1.0 / (2 * 0.0023), rel=1e-6)


def test_energy_without_input_or_drag_is_conserved():
    b = body(inertia=[0.0023, 0.0, 0.0, 0.0, 0.0031, 0.0, 0.0, 0.0, 0.0045])
    s = list(plant.rest((0, 0, 50), roll=0.3, pitch=-0.2, v=(1.0, -0.5, 2.0)))
    s[15:18] = [2.0, -1.0, 3.0]  # tumbling about no principal axis
    traj = run(b, s, 0.0, (0, 0, 0), 5.0)
    e0 = plant.energy(b, traj[0])
    worst = max(abs(plant.energy(b, x) - e0) for x in traj)
    assert worst < 1e-7 * abs(e0)
    R = np.array(traj[-1][6:15]).reshape(3, 3)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-10)


def test_thrust_and_torque_saturate():
    b = body(max_thrust=9.81, max_torque=(0.1, 0.1, 0.05))
    f, M, hit = plant.saturate(b, 12.0, (0.2, -0.05, -1.0))
    assert f == 9.81 and M == (0.1, -0.05, -0.05) and hit
    assert plant.saturate(b, 4.0, (0.0, 0.0, 0.0))[2] is False


# ---------------------------------------------------------------- the controller

def _track(reference, start, seconds, rate=200.0):
    """Fly the controller on ``reference(t) -> (p, v, a)`` from state ``start``; errors."""
    b = body(max_thrust=9.81, max_torque=(0.1, 0.1, 0.1))
    g = tracking.gains(b, math.radians(15))
    s, errors = start, []
    for i in range(int(seconds * rate)):
        p, v, a = reference(i / rate)
        errors.append(math.dist(s[:3], p))
        f, M = tracking.control(b, g, s, p, v, a, (0.0, 0.0, 0.0))
        f, M, _ = plant.saturate(b, f, M)
        s = plant.rk4_step(b, s, f, M, (0, 0, 0), 1 / rate)
    return np.array(errors), g


def test_gains_come_from_the_torque_limit_and_the_tilt():
    b = body(max_torque=(0.1, 0.1, 0.1))
    g = tracking.gains(b, math.radians(15))
    assert g.w_attitude == pytest.approx(math.sqrt(0.1 / (0.0023 * math.radians(15))))
    assert g.w_position == pytest.approx(g.w_attitude / tracking.LOOP_RATIO)
    assert g.kx == pytest.approx(0.5 * g.w_position ** 2) and g.kv == pytest.approx(2 * 0.5 * g.w_position)


def test_converges_from_an_offset_at_hover():
    hold = lambda t: ((1.0, 1.0, 1.0), (0, 0, 0), (0, 0, 0))  # noqa: E731
    errors, g = _track(hold, plant.rest((1.3, 0.8, 1.2)), 8.0)
    assert errors[0] == pytest.approx(math.dist((1.3, 0.8, 1.2), (1, 1, 1)))
    # critically damped at w_n: (1 + w t) e^{-w t} of the offset, plus the attitude lag
    t5 = int(5.0 * 200)
    assert errors[t5] < 0.41 * (1 + g.w_position * 5) * math.exp(-g.w_position * 5) + 1e-3
    assert errors[-1] < 1e-4


def test_converges_on_a_straight_line():
    line = lambda t: ((0.5 * t, 0.2 * t, 1.0), (0.5, 0.2, 0.0), (0, 0, 0))  # noqa: E731
    errors, _ = _track(line, plant.rest((0.0, -0.2, 0.8)), 10.0)
    assert errors[-1] < 1e-4 and errors[0] > 0.25


# ---------------------------------------------------------------- plans flown

@pytest.fixture(scope="module")
def hop(tmp_path_factory):
    path = tmp_path_factory.mktemp("hop") / "hop.json"
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "-q", "--json", str(path)])
    assert res.exit_code == 0, res.output
    return json.loads(path.read_text())


def _steps_dv(doc):
    """The largest jump of the plan's acceleration at a step (the inputs change there)."""
    from mtlc.export.flight import Flight

    f = Flight.from_result(doc, doc["vehicles"][0])
    worst = 0.0
    for k in range(1, f.steps):
        left = f.state_at(k - 1, f.dt * (1 - 1e-9))[2]
        right = f.state_at(k, 0.0)[2]
        worst = max(worst, float(np.linalg.norm(right - left)))
    return worst


def test_a_gentle_plan_is_tracked_within_the_derived_bound(hop):
    sim = simulate(hop)
    v = sim["vehicles"][0]
    g = v["gains"]
    # A jump da of the reference's acceleration is followed after the attitude loop's lag
    # 1 / w_R: a velocity error da / w_R, which the critically damped position loop turns
    # into at most (da / w_R) / (e w_n) of position; twice that for the jumps' overlap.
    bound = 2 * _steps_dv(hop) / (g["attitude_rad_s"] * g["position_rad_s"] * math.e)
    assert 0 < v["max_error"] <= bound, (v["max_error"], bound)
    assert all(st["verified"] for st in v["subtasks"])
    assert v["saturated_seconds"] == 0


def test_the_simulation_is_not_a_replay(rescue_result):
    _, doc, _ = rescue_result
    calm = simulate(doc)
    windy = simulate(doc, Disturbances(wind=(2.0, 0.0, 0.0)))
    heavy = simulate(doc, Disturbances(mass_error=20.0))  # the controller keeps the planned mass
    for name, sim in (("wind", windy), ("mass", heavy)):
        for a, b in zip(calm["vehicles"], sim["vehicles"]):
            assert b["max_error"] > 2 * a["max_error"], (name, a["max_error"], b["max_error"])
    # every sub-task reported covered holds on the flown path
    for sim in (calm, windy, heavy):
        for v in sim["vehicles"]:
            assert all(st["verified"] for st in v["subtasks"] if st["covered"])


def test_covered_subtasks_of_the_rescue_hold_when_flown():
    """With a 3 cm clearance the rescue's margins cover most of its flown error; each covered
    sub-task then holds on the flown path, formula and obstacles (not vacuous: some are)."""
    from mtlc.checker import load
    from mtlc.compose import plan_mission
    from mtlc.report import plan_to_json
    from mtlc.verify import verify_plan

    plan = plan_mission(load(MISSIONS / "rescue.mtl"), clearance=0.03)
    doc = plan_to_json(plan, verify_plan(plan))
    subs = [st for v in simulate(doc, Disturbances(wind=(0.5, 0.5, 0.0)))["vehicles"]
            for st in v["subtasks"]]
    covered = [st for st in subs if st["covered"]]
    assert len(covered) >= 10, [(st["name"], st["covering_error"]) for st in subs]
    assert all(st["verified"] and st["robustness"] >= -1e-5 for st in covered)


def test_disturbances_are_seeded(hop):
    gusty = [simulate(hop, Disturbances(gust=0.5, noise=0.005, seed=3)) for _ in range(2)]
    assert gusty[0]["vehicles"][0]["trajectory"] == gusty[1]["vehicles"][0]["trajectory"]
    other = simulate(hop, Disturbances(gust=0.5, noise=0.005, seed=4))
    assert other["vehicles"][0]["trajectory"] != gusty[0]["vehicles"][0]["trajectory"]
    calm = simulate(hop)
    assert other["vehicles"][0]["max_error"] > 5 * calm["vehicles"][0]["max_error"]


def test_simulate_command_writes_the_simulation(rescue_result, tmp_path):
    _, doc, out = rescue_result
    res = runner.invoke(app, ["simulate", str(out / "r.json"), "--wind", "1,0,0",
                              "--json", str(tmp_path / "s.json")])
    assert res.exit_code == 0, res.output
    assert "covered" in res.output and "flown q1-q2" in res.output
    sim = json.loads((tmp_path / "s.json").read_text())["simulation"]
    assert sim["rate_hz"] >= 200 and sim["disturbances"]["wind"] == [1.0, 0.0, 0.0]
    assert "SE(3)" in sim["controller"]["name"]
    steps = len(doc["vehicles"][0]["trajectory"])
    for v in sim["vehicles"]:
        assert len(v["trajectory"]) == steps  # at the plan's rate, the whole mission
        assert v["trajectory"][-1]["t"] == pytest.approx(doc["vehicles"][0]["trajectory"][-1]["t"])
        row = v["trajectory"][10]
        assert set(row) == {"t", "position", "velocity", "attitude", "thrust", "torque"}
        for st in v["subtasks"]:
            assert {"name", "max_error", "verified", "robustness", "covered"} <= set(st)
    # a flown path that fails says how to plan one that holds
    failing = not all(st["verified"] for v in sim["vehicles"] for st in v["subtasks"])
    assert failing and "--clearance auto" in res.output


def test_linear_vehicles_are_not_pretended_to_fly(tmp_path):
    path = tmp_path / "ra.json"
    res = runner.invoke(app, ["solve", str(MISSIONS / "reach_avoid.mtl"), "-q", "--json", str(path)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["simulate", str(path)])
    assert res.exit_code == 2 and "no nonlinear model" in res.output and "exact" in res.output
    assert "Traceback" not in res.output


def test_bad_disturbance_options_exit_2(hop, tmp_path):
    path = tmp_path / "h.json"
    path.write_text(json.dumps(hop))
    for args in (["--wind", "2,0"], ["--gust", "-1"], ["--mass-error", "-100"]):
        res = runner.invoke(app, ["simulate", str(path), *args])
        assert res.exit_code == 2, (args, res.output)


def test_clearance_auto_covers_every_subtask(tmp_path):
    path = tmp_path / "auto.json"
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "-q", "--clearance", "auto",
                              "--json", str(path)])
    assert res.exit_code == 0, res.output
    assert "every sub-task covered" in res.output
    assert "hint: the tracking error" not in res.output  # it is what the hint would ask for
    doc = json.loads(path.read_text())
    auto = doc["clearance_auto"]
    assert auto["covered"] and len(auto["rounds"]) >= 2
    assert auto["rounds"][0]["clearances"] == [] and auto["rounds"][0]["uncovered"]
    subs = doc["simulation"]["vehicles"][0]["subtasks"]
    assert all(st["covered"] and st["verified"] for st in subs)
    asked = {c["subtask"]: c["clearance"] for c in auto["rounds"][-1]["clearances"]}
    for st, planned in zip(subs, doc["vehicles"][0]["subtasks"]):
        assert planned["clearance"] == pytest.approx(asked[st["name"]])
        assert st["planned_robustness"] >= st["covering_error"]


def test_clearance_auto_says_which_subtask_cannot_keep_its_margin():
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "-q", "--clearance", "auto",
                              "--wind", "6,0,0"])
    assert res.exit_code == 3, res.output
    assert "q/up" in res.output and "can keep at most" in res.output
    assert "Traceback" not in res.output
