"""`mtlc export` to flight stacks: every file read back by a reader that is not ours where one
exists (pymavlink for MAVLink waypoints, rosbags for the bag, numpy's polynomials for the
Crazyswarm pieces, pymap3d for the coordinates), and compared with the plan it came from."""

import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from typer.testing import CliRunner

from mtlc.cli import app
from mtlc.geo import Origin, to_geodetic, to_local

runner = CliRunner()
FIXTURE = Path(__file__).parent / "fixtures" / "export" / "survey.mtl"
ORIGIN = (47.397742, 8.545594, 488.0)
ALL = "qgc,wpl,setpoints,crazyswarm,rosbag,geojson"


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("result") / "survey.json"
    res = runner.invoke(app, ["solve", str(FIXTURE), "-q", "--json", str(path)])
    assert res.exit_code == 0, res.output
    return path, json.loads(path.read_text())


@pytest.fixture(scope="module")
def exported(result, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("out")
    res = runner.invoke(app, ["export", str(result[0]), "--format", ALL, "-o", str(out)])
    assert res.exit_code == 0, res.output
    return out


def plan_positions(doc) -> np.ndarray:
    return np.array([r["position"] for r in doc["vehicles"][0]["trajectory"]])


def local(lat, lon, alt) -> np.ndarray:
    """pymap3d directly, not mtlc.geo."""
    return np.array(pymap3d.geodetic2enu(lat, lon, alt, *ORIGIN))


def polyline_distance(points: np.ndarray, line: np.ndarray) -> float:
    """The largest distance of any point from the polyline through ``line``."""
    worst = 0.0
    for p in points:
        best = math.inf
        for a, b in zip(line, line[1:]):
            seg = b - a
            w = 0.0 if not seg @ seg else np.clip((p - a) @ seg / (seg @ seg), 0, 1)
            best = min(best, float(np.linalg.norm(p - a - w * seg)))
        worst = max(worst, best)
    return worst


def test_origin_round_trip_within_a_millimetre():
    o = Origin(*ORIGIN)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-5000, -5000, -100], [5000, 5000, 500], size=(200, 3))
    back = to_local(o, to_geodetic(o, pts))
    assert np.max(np.abs(back - pts)) < 1e-3
    # and the geodetic values are pymap3d's, not a flat-earth formula
    lat, lon, alt = pymap3d.enu2geodetic(*pts[0], *ORIGIN)
    assert np.allclose(to_geodetic(o, pts[:1])[0], [lat, lon, alt], atol=1e-12)


def test_waypoints_read_by_pymavlink_follow_the_plan(result, exported):
    from pymavlink import mavwp

    doc = result[1]
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(exported / "q.waypoints"))
    wps = [loader.wp(i) for i in range(n)]
    assert (exported / "q.waypoints").read_text().startswith("QGC WPL 110\n")
    commands = [w.command for w in wps[1:]]
    assert commands[0] == 22 and commands[-1] == 21 and 19 in commands
    assert set(commands[1:-1]) <= {16, 19}
    # row 0 is home, at the start, absolute altitude; the items are relative to home
    home = wps[0]
    assert home.frame == 0 and home.current == 1
    start = plan_positions(doc)[0]
    assert np.allclose(local(home.x, home.y, home.z), start, atol=1e-3)
    assert all(w.frame == 3 for w in wps[1:])
    # the loiter holds for the hover's 2 s at least
    assert max(w.param1 for w in wps if w.command == 19) >= 2.0
    # the path the autopilot flies (up, the waypoints, down) stays within the tolerance
    pts = [start]
    for w in wps[1:]:
        p = local(w.x, w.y, home.z + w.z)
        if w.command == 22:
            p[:2] = start[:2]  # take-off climbs over the start
        if w.command == 21:
            pts.append(np.r_[p[:2], pts[-1][2]])
            p[2] = start[2]  # land descends onto the ground
        pts.append(p)
    assert polyline_distance(plan_positions(doc), np.array(pts)) <= 0.05 + 1e-3


def test_qgc_plan_schema_and_the_same_items(exported, result):
    from pymavlink import mavwp

    plan = json.loads((exported / "q.plan").read_text())
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    m = plan["mission"]
    assert m["version"] == 2 and m["vehicleType"] == 2 and m["firmwareType"] == 12
    assert m["cruiseSpeed"] > 0 and m["hoverSpeed"] > 0
    home = m["plannedHomePosition"]
    assert np.allclose(local(*home), plan_positions(result[1])[0], atol=1e-3)
    for n, item in enumerate(m["items"], 1):
        assert item["type"] == "SimpleItem" and item["doJumpId"] == n and item["frame"] == 3
        assert len(item["params"]) == 7 and item["autoContinue"] is True
    loader = mavwp.MAVWPLoader()
    loader.load(str(exported / "q.waypoints"))
    wpl = [loader.wp(i) for i in range(1, loader.count())]
    assert [it["command"] for it in m["items"]] == [w.command for w in wpl]
    for it, w in zip(m["items"], wpl):
        assert it["params"][4:] == pytest.approx([w.x, w.y, w.z], abs=1e-7)
    # the pillar is a full-height prism: one exclusion polygon, its corners where the box's are
    fence = plan["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    [poly] = fence["polygons"]
    assert poly["inclusion"] is False
    corners = np.array([local(lat, lon, ORIGIN[2])[:2] for lat, lon in poly["polygon"]])
    assert np.allclose(sorted(map(tuple, corners.round(3))),
                       sorted([(2.5, 1.5), (3.5, 1.5), (3.5, 4.5), (2.5, 4.5)]), atol=1e-3)
    assert plan["rallyPoints"] == {"version": 2, "points": []}


def test_ardupilot_firmware(result, tmp_path):
    res = runner.invoke(app, ["export", str(result[0]), "-f", "qgc", "--firmware", "ardupilot",
                              "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "q.plan").read_text())["mission"]["firmwareType"] == 3
    res = runner.invoke(app, ["export", str(result[0]), "-f", "qgc", "--firmware", "inav",
                              "-o", str(tmp_path / "x")])
    assert res.exit_code == 2 and "unknown firmware" in res.output


def test_setpoints_are_the_plan_at_its_steps(exported, result):
    doc = result[1]
    rows = (exported / "q.setpoints.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert header[:11] == ["t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw"]
    assert header[11:14] == ["north", "east", "down"]
    data = np.array([[float(x) for x in r.split(",")] for r in rows[1:]])
    col = {h: i for i, h in enumerate(header)}
    dt, traj = doc["dt"], doc["vehicles"][0]["trajectory"]
    assert np.allclose(np.diff(data[:, 0]), 1 / 50)
    assert data[-1, 0] == pytest.approx((len(traj) - 1) * dt)
    names = doc["vehicles"][0]["state_names"]
    for r in traj:
        i = int(round(r["t"] * 50))
        assert data[i, 1:4] == pytest.approx(r["position"], abs=1e-8)
        v = [r["state"][names.index(a)] for a in ("vx", "vy", "vz")]
        assert data[i, 4:7] == pytest.approx(v, abs=1e-8)
    # NED is ENU with x and y swapped and z negated
    assert np.allclose(data[:, col["north"]], data[:, col["y"]])
    assert np.allclose(data[:, col["east"]], data[:, col["x"]])
    assert np.allclose(data[:, col["down"]], -data[:, col["z"]])
    assert np.allclose(data[:, col["adown"]], -data[:, col["az"]])
    # velocity is the derivative of position, acceleration of velocity (trapezoid rule)
    t = data[:, 0]
    for p, v in (("x", "vx"), ("z", "vz"), ("vy", "ay")):
        integral = np.cumsum(np.r_[0, (data[1:, col[v]] + data[:-1, col[v]]) / 2 * np.diff(t)])
        assert np.max(np.abs(data[0, col[p]] + integral - data[:, col[p]])) < 1e-3


def _pieces(path: Path) -> list[tuple[float, np.ndarray]]:
    header = path.read_text().splitlines()[0]
    assert header == ",".join(["duration"] + [f"{a}^{i}" for a in ("x", "y", "z", "yaw")
                                              for i in range(8)])
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    assert data.shape[1] == 33
    return [(row[0], row[1:25].reshape(3, 8)) for row in data]


def _evaluate(pieces, times) -> np.ndarray:
    """Positions of Crazyswarm's piecewise polynomials (ascending coefficients, time from the
    piece's start) at ``times``."""
    starts = np.cumsum([0.0] + [d for d, _ in pieces])
    out = []
    for t in times:
        i = min(int(np.searchsorted(starts, t, side="right")) - 1, len(pieces) - 1)
        c = pieces[i][1]
        out.append([np.polynomial.polynomial.polyval(t - starts[i], c[a]) for a in range(3)])
    return np.array(out)


def _check_continuity(pieces):
    for (d0, c0), (_, c1) in zip(pieces, pieces[1:]):
        for k in range(3):  # position, velocity, acceleration
            end = [np.polynomial.polynomial.polyval(d0, np.polynomial.polynomial.polyder(c0[a], k))
                   if k else np.polynomial.polynomial.polyval(d0, c0[a]) for a in range(3)]
            begin = [np.polynomial.polynomial.polyder(c1[a], k)[0] if k else c1[a][0] for a in range(3)]
            assert end == pytest.approx(begin, abs=1e-6)


def test_crazyswarm_pieces_follow_the_plan(exported, result):
    doc = result[1]
    pieces = _pieces(exported / "q.crazyswarm.csv")
    assert 1 <= len(pieces) <= 31
    traj = doc["vehicles"][0]["trajectory"]
    assert sum(d for d, _ in pieces) == pytest.approx(traj[-1]["t"])
    got = _evaluate(pieces, [r["t"] for r in traj])
    assert np.max(np.linalg.norm(got - plan_positions(doc), axis=1)) <= 0.01
    _check_continuity(pieces)


def test_crazyswarm_splits_at_31_pieces(result, tmp_path, monkeypatch):
    from mtlc.export import crazyswarm

    monkeypatch.setattr(crazyswarm, "MAX_PIECE_SECONDS", 0.4)  # 22 s of plan: 55 pieces
    res = runner.invoke(app, ["export", str(result[0]), "-f", "crazyswarm", "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    files = sorted(tmp_path.glob("q.crazyswarm.*.csv"), key=lambda p: int(p.suffixes[-2][1:]))
    assert len(files) >= 2 and not (tmp_path / "q.crazyswarm.csv").exists()
    pieces = []
    for f in files:
        part = _pieces(f)
        assert len(part) <= 31
        pieces += part
    doc = result[1]
    got = _evaluate(pieces, [r["t"] for r in doc["vehicles"][0]["trajectory"]])
    assert np.max(np.linalg.norm(got - plan_positions(doc), axis=1)) <= 0.01
    _check_continuity(pieces)  # across the files too: each continues where the last ended


def test_rosbag_read_by_rosbags(exported, result):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    doc = result[1]
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(exported / "survey_bag") as reader:
        assert reader.message_count == 2
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {"/q/plan": "nav_msgs/msg/Path",
                          "/q/trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory"}
        msgs = {c.topic: store.deserialize_cdr(raw, c.msgtype) for c, _, raw in reader.messages()}
    P = plan_positions(doc)
    path = msgs["/q/plan"]
    assert path.header.frame_id == "map" and len(path.poses) == len(P)
    for pose, p in ((path.poses[0], P[0]), (path.poses[-1], P[-1])):
        q = pose.pose.position
        assert [q.x, q.y, q.z] == pytest.approx(p.tolist(), abs=1e-12)
    last = path.poses[-1].header.stamp
    assert last.sec + last.nanosec * 1e-9 == pytest.approx(doc["vehicles"][0]["trajectory"][-1]["t"])
    traj = msgs["/q/trajectory"]
    assert traj.joint_names == ["q"] and len(traj.points) == len(P)
    mid = traj.points[len(P) // 2]
    row = doc["vehicles"][0]["trajectory"][len(P) // 2]
    names = doc["vehicles"][0]["state_names"]
    v = mid.velocities[0].linear
    assert [v.x, v.y, v.z] == pytest.approx([row["state"][names.index(a)] for a in ("vx", "vy", "vz")],
                                            abs=1e-9)
    assert len(mid.accelerations) == 1


def test_geojson_paths_and_regions(exported, result):
    fc = json.loads((exported / "survey.geojson").read_text())
    assert fc["type"] == "FeatureCollection"
    byname = {f["properties"]["name"]: f for f in fc["features"]}
    line = byname["q"]["geometry"]
    assert line["type"] == "LineString" and len(line["coordinates"]) == len(plan_positions(result[1]))
    lon, lat, alt = line["coordinates"][0]
    assert np.allclose(local(lat, lon, alt), plan_positions(result[1])[0], atol=1e-3)
    pillar = byname["pillar"]
    assert pillar["properties"]["kind"] == "obstacle"
    [[ring]] = pillar["geometry"]["coordinates"]
    assert ring[0] == ring[-1] and len(ring) == 5
    assert byname["goal'"]["properties"]["altitudes"] == [[0.9, 1.1]]


@pytest.mark.parametrize("quiet", [[], ["-q"]], ids=["progress", "quiet"])
def test_export_from_the_mission_file_solves_first(tmp_path, quiet):
    """It plans as `solve` does, with its progress display unless -q (as solve's)."""
    hop = Path(__file__).parents[1] / "missions" / "hop.mtl"  # no origin of its own
    res = runner.invoke(app, ["export", str(hop), "-f", "lp,wpl,setpoints", "--origin",
                              "47.4,8.5,400", "-o", str(tmp_path), *quiet])
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["q.setpoints.csv", "q.waypoints", "q_go.lp", "q_up.lp"]


def test_each_milp_file_is_read_back_by_highs_and_a_wrong_one_writes_nothing(tmp_path, monkeypatch):
    """HiGHS's reader, not PuLP's writer, counts each lp/mps file's columns, rows and
    integers against the model written; a file that reads back otherwise is mtlc's bug
    (exit 4), and nothing is written."""
    import pulp
    hop = Path(__file__).parents[1] / "missions" / "hop.mtl"
    res = runner.invoke(app, ["export", str(hop), "-f", "lp,mps", "-o", str(tmp_path / "ok"), "-q"])
    assert res.exit_code == 0, res.output
    assert res.output.count("read back by HiGHS: ") == 4, res.output
    real = pulp.LpProblem.writeLP

    def lossy(self, filename, *a, **k):  # a writer that drops the last constraint
        out = real(self, filename, *a, **k)
        text = Path(filename).read_text().splitlines()
        at = next(i for i, line in enumerate(text) if line.startswith("Bounds"))
        start = max(i for i in range(at) if ":" in text[i])
        Path(filename).write_text("\n".join(text[:start] + text[at:]) + "\n")
        return out

    monkeypatch.setattr(pulp.LpProblem, "writeLP", lossy)
    res = runner.invoke(app, ["export", str(hop), "-f", "lp", "-o", str(tmp_path / "bad"), "-q"])
    assert res.exit_code == 4 and "reads back in HiGHS as" in res.output, res.output
    assert _nothing_in(tmp_path / "bad")


# ---------------------------------------------------------------- errors: nothing written

def _nothing_in(d: Path) -> bool:
    return not d.exists() or not any(d.iterdir())


def test_an_output_folder_that_is_a_file_exits_2(result, tmp_path):
    (tmp_path / "o").write_text("mine")
    res = runner.invoke(app, ["export", str(result[0]), "-f", "setpoints", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "it is a file" in res.output and "hint: " in res.output
    assert (tmp_path / "o").read_text() == "mine"


def test_unknown_format_exits_2(result, tmp_path):
    res = runner.invoke(app, ["export", str(result[0]), "-f", "qgc,kml", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "unknown export format `kml`" in res.output
    assert _nothing_in(tmp_path / "o")


def test_geodetic_formats_need_an_origin(result, tmp_path):
    doc = dict(result[1], origin=None)
    path = tmp_path / "r.json"
    path.write_text(json.dumps(doc))
    for fmt in ("qgc", "wpl", "geojson"):
        res = runner.invoke(app, ["export", str(path), "-f", fmt, "-o", str(tmp_path / "o")])
        assert res.exit_code == 2 and "needs a geodetic origin" in res.output, res.output
        assert "--origin" in res.output
    assert _nothing_in(tmp_path / "o")
    res = runner.invoke(app, ["export", str(path), "-f", "wpl", "--origin", "47.4,8.5,400",
                              "-o", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output


def test_origin_out_of_range_exits_2(result, tmp_path):
    for bad, word in (("91,8,400", "latitude"), ("47,181,400", "longitude"), ("47,8", "LAT,LON,ALT")):
        res = runner.invoke(app, ["export", str(result[0]), "-f", "wpl", "--origin", bad,
                                  "-o", str(tmp_path / "o")])
        assert res.exit_code == 2 and word in res.output, res.output
    assert _nothing_in(tmp_path / "o")


def test_result_of_a_failed_solve_is_refused(result, tmp_path):
    doc = dict(result[1], status="no_plan", error="q/go is infeasible")
    path = tmp_path / "r.json"
    path.write_text(json.dumps(doc))
    res = runner.invoke(app, ["export", str(path), "-f", "setpoints", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "failed solve" in res.output
    assert _nothing_in(tmp_path / "o")


def test_missing_extra_names_it(result, tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rosbags" else real(name, *a))
    res = runner.invoke(app, ["export", str(result[0]), "-f", "setpoints,rosbag", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "mtlc[ros]" in res.output
    assert _nothing_in(tmp_path / "o")


def test_planar_plan_has_no_flight_mission(tmp_path):
    mission = Path(__file__).parents[1] / "missions" / "reach_avoid.mtl"
    res = runner.invoke(app, ["export", str(mission), "-f", "crazyswarm", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "planar" in res.output, res.output
    assert _nothing_in(tmp_path / "o")


def test_a_failing_format_leaves_nothing_half_written(result, tmp_path, monkeypatch):
    from mtlc.export import geojson

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(geojson, "feature_collection", broken)
    out = tmp_path / "o"
    res = runner.invoke(app, ["export", str(result[0]), "-f", "setpoints,wpl,geojson", "-o", str(out)])
    assert res.exit_code == 2 and "cannot write" in res.output and "disk full" in res.output
    assert "Traceback" not in res.output
    assert _nothing_in(out)  # no setpoints, no waypoints, no staging directory
