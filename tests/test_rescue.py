"""The paper's scenario end to end, checked against the JSON contract (docs/json.md) with
geometry recomputed here from the JSON alone."""

import numpy as np
import pytest

from mtlc import monitor
from mtlc.model import Formula, Op


def in_region(pieces, p, tol=1e-6):
    return any(np.all(np.asarray(P["A"]) @ p <= np.asarray(P["b"]) + tol) for P in pieces)


def tree_to_formula(t) -> Formula:
    op = Op(t["op"])
    if op is Op.IN:
        return Formula(op, region=t["region"], vehicle=t.get("vehicle"))
    args = tuple(tree_to_formula(a) for a in t.get("args", []))
    lo, hi = t.get("interval", [0, None])
    return Formula(op, args, lo=lo, hi=hi)


@pytest.fixture(scope="module")
def result(rescue_result):
    res, data, out = rescue_result
    assert res.exit_code == 0, res.output
    return data


def positions(v):
    return np.array([r["position"] for r in v["trajectory"]])


def test_solve_succeeds_and_plots(rescue_result):
    res, data, out = rescue_result
    assert res.exit_code == 0, res.output
    assert (out / "r.png").stat().st_size > 10_000
    assert "checks pass" in res.output and "q2" in res.output
    assert data["status"] == "solved" and all(c["ok"] for c in data["checks"])


def test_contract_fields(result):
    assert result["dt"] == pytest.approx(0.2)
    assert result["workspace"] == {"min": [0, 0, 0], "max": [10, 10, 3]}
    assert result["obstacles"] == ["O"]
    assert len(result["regions"]["O"]) >= 2  # the wall with the window cut out: its pieces
    names = [[s["name"] for s in v["subtasks"]] for v in result["vehicles"]]
    assert names == [["AA'", "AC", "CF", "FF'", "FH1", "H1H1'"],
                     ["BB'", "BD", "D", "DG", "GG'", "GH2", "H2H2'"]]
    steps = [len(v["trajectory"]) for v in result["vehicles"]]
    assert steps[0] == steps[1]  # one entry per mission step for every vehicle
    for v in result["vehicles"]:
        for k, row in enumerate(v["trajectory"]):
            assert row["step"] == k and row["t"] == pytest.approx(k * 0.2)


def test_inside_workspace_and_never_in_the_wall(result):
    lo, hi = np.array(result["workspace"]["min"]), np.array(result["workspace"]["max"])
    for v in result["vehicles"]:
        P = positions(v)
        assert np.all(P >= lo - 1e-6) and np.all(P <= hi + 1e-6)
        assert not any(in_region(result["regions"]["O"], p) for p in P)


def test_separation_and_window_one_at_a_time(result):
    q1, q2 = (positions(v) for v in result["vehicles"])
    assert np.min(np.max(np.abs(q1 - q2), axis=1)) >= result["min_separation"] - 1e-6
    E = result["regions"]["E"]
    for a, b in zip(q1, q2):
        assert not (in_region(E, a) and in_region(E, b))


def test_state_continuity_at_every_hand_off(result):
    for v in result["vehicles"]:
        traj = v["trajectory"]
        for st in v["subtasks"][1:]:
            row = traj[st["start_step"]]
            assert row["subtask"] == st["name"]
            prev = traj[st["start_step"] - 1]
            assert prev["subtask"] != st["name"]
    # no jumps anywhere, hand-offs included: a step moves at most max speed * dt (+ margin)
    for v in result["vehicles"]:
        P = positions(v)
        assert np.max(np.linalg.norm(np.diff(P, axis=0), axis=1)) <= 0.75 * 0.2 * 1.1
        S = np.array([r["state"] for r in v["trajectory"]])
        for st in v["subtasks"][1:]:  # at rest at every hand-off (docs/composition.md)
            assert np.allclose(S[st["start_step"], 3:], 0, atol=1e-6)


def test_every_subtask_formula_holds_on_its_window(result):
    regions = {n: [(np.array(P["A"]), np.array(P["b"])) for P in ps]
               for n, ps in result["regions"].items()}
    all_pos = {v["name"]: positions(v) for v in result["vehicles"]}
    for v in result["vehicles"]:
        for st in v["subtasks"]:
            a, b = st["start_step"], st["end_step"]
            others = {n: p[a:b + 1] for n, p in all_pos.items() if n != v["name"]}
            tr = monitor.Trace(all_pos[v["name"]][a:b + 1], regions, others)
            assert monitor.holds(tree_to_formula(st["tree"]), tr), (v["name"], st["name"])
            assert st["status"] in ("optimal", "feasible") and st["verified"]


def test_q2_waits_at_D_while_q1_is_in_C(result):
    q1, q2 = result["vehicles"]
    d = next(s for s in q2["subtasks"] if s["name"] == "D")
    C, D = result["regions"]["C"], result["regions"]["D"]
    assert in_region(C, positions(q1)[d["start_step"]])  # q1 is at C when q2 reaches D
    assert all(in_region(D, p) for p in positions(q2)[d["start_step"]:d["end_step"] + 1])


def test_infeasible_rescue_subtask_exits_3(tmp_path):
    from typer.testing import CliRunner

    from conftest import MISSIONS
    from mtlc.cli import app

    text = (MISSIONS / "rescue.mtl").read_text().replace(
        "eventually [0, 5 s] in C and", "eventually [0, 1 s] in C and")
    bad = tmp_path / "bad.mtl"
    bad.write_text(text)
    res = CliRunner().invoke(app, ["solve", str(bad), "-q", "--json", str(tmp_path / "p.json")])
    assert res.exit_code == 3, res.output
    assert "q1/AC (steer) is infeasible" in res.output
    assert "eventually [0, 1 s] in C" in res.output and "takes at least" in res.output
    import json
    partial = json.loads((tmp_path / "p.json").read_text())
    assert partial["status"] == "no_plan"
    # AC starts at rest in A (AA' keeps to it): out of reach before anything is solved
    assert [s["name"] for s in partial["vehicles"][0]["subtasks"]] == []
    res = CliRunner().invoke(app, ["check", str(bad)])  # and `mtlc check` says so too
    assert res.exit_code == 3, res.output
    assert "q1/AC (steer) is infeasible" in res.output and "from A, where q1/AA'" in res.output
