"""The command line: documented exit codes, no tracebacks."""

import json

import pytest
from typer.testing import CliRunner

from conftest import MISSIONS
from mtlc.cli import app

runner = CliRunner()


def test_check_clean_mission_prints_summary():
    res = runner.invoke(app, ["check", str(MISSIONS / "rescue.mtl")])
    assert res.exit_code == 0, res.output
    assert "rescue: ok" in res.output and "H2H2'" in res.output and "grasp" in res.output


def test_check_spec_error_exits_1():
    res = runner.invoke(app, ["check", str(MISSIONS.parent / "tests/fixtures/errors/name-many.mtl")])
    assert res.exit_code == 1
    assert "undefined region `Z1`" in res.output and "Traceback" not in res.output


def test_missing_file_exits_2():
    res = runner.invoke(app, ["check", "no/such.mtl"])
    assert res.exit_code == 2 and "no such file" in res.output
    assert "hint: there is no folder no" in res.output


def test_a_mistyped_file_name_gets_the_nearest_one_as_its_hint(tmp_path):
    res = runner.invoke(app, ["check", str(MISSIONS / "resuce.mtl")])
    assert res.exit_code == 2 and f"did you mean {MISSIONS / 'rescue.mtl'}?" in res.output
    res = runner.invoke(app, ["check", str(MISSIONS / "nothing_like_it.mtl")])
    first = sorted(p.name for p in MISSIONS.glob("*.mtl"))[0]  # the folder's listing
    assert res.exit_code == 2 and first in res.output and "did you mean" not in res.output
    res = runner.invoke(app, ["check", str(MISSIONS)])
    assert res.exit_code == 2 and "name one of its missions" in res.output
    res = runner.invoke(app, ["simulate", str(tmp_path / "r.jsn")])
    assert res.exit_code == 2 and "hint: check the path" in res.output


def test_every_bad_option_value_has_a_hint(tmp_path):
    hop = str(MISSIONS / "hop.mtl")
    for args in (["solve", hop, "--time-limit", "0"], ["solve", hop, "--gap", "1"],
                 ["solve", hop, "--threads", "0"], ["solve", hop, "--clearance", "-1"],
                 ["export", hop, "--format", "qgc", "--origin", "91,0,0", "-o", str(tmp_path)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and "\n  hint: " in res.output, (args, res.output)


def test_bad_option_exits_2():
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "--solver", "gurobi"])
    assert res.exit_code == 2 and "unknown solver" in res.output
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "--plot", "x.gif"])
    assert res.exit_code == 2


def test_solve_json_and_replot(tmp_path):
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "-q", "--json",
                              str(tmp_path / "r.json"), "--plot", str(tmp_path / "r.svg")])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["vehicles"][0]["subtasks"][1]["tree"]["op"] == "eventually"
    res = runner.invoke(app, ["plot", str(tmp_path / "r.json"), "-o", str(tmp_path / "again.pdf")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "again.pdf").stat().st_size > 1000


def test_an_output_that_cannot_be_written_is_refused_before_planning(tmp_path):
    """A folder, or a path under a file, was found only after the solve: the plot's an
    internal error with a traceback (exit 4). Now a usage error (exit 2) before anything is
    planned; a write that fails anyway (the drawing's own) is one too."""
    (tmp_path / "afile").write_text("")
    hop = str(MISSIONS / "hop.mtl")
    for option, path, why in (("--plot", tmp_path / "afile" / "p.png", "is a file"),
                              ("--json", tmp_path, "it is a folder")):
        res = runner.invoke(app, ["solve", hop, "-q", option, str(path)])
        assert res.exit_code == 2 and why in res.output, res.output
        assert "hint: " in res.output and "mission:" not in res.output  # nothing planned
    res = runner.invoke(app, ["plot", str(tmp_path / "r.json"), "-o", str(tmp_path / "afile" / "p.png")])
    assert res.exit_code == 2 and "is a file" in res.output

    from mtlc.checker import load
    from mtlc.compose import plan_mission
    from mtlc.errors import UsageError
    from mtlc.plot import plot
    from mtlc.report import plan_to_json
    doc = plan_to_json(plan_mission(load(MISSIONS / "hop.mtl")), [])
    with pytest.raises(UsageError, match="cannot write"):
        plot(doc, tmp_path / "afile" / "p.png")


def test_solve_simulate_with_nothing_to_fly_is_refused_before_planning():
    """`--simulate` on a mission of double integrators only was refused after the whole
    solve; it is known from the file, so the usage error (exit 2) comes before planning."""
    res = runner.invoke(app, ["solve", str(MISSIONS / "reach_avoid.mtl"), "-q", "--simulate"])
    assert res.exit_code == 2 and "nothing to simulate: r (double_integrator)" in res.output
    assert "hint: " in res.output and "mission:" not in res.output, res.output


def test_plot_of_a_non_result_is_a_usage_error(tmp_path):
    (tmp_path / "x.json").write_text("[1, 2]")
    res = runner.invoke(app, ["plot", str(tmp_path / "x.json")])
    assert res.exit_code == 2


@pytest.mark.parametrize("command", [["plot"], ["simulate"], ["export", "-f", "qgc"]])
@pytest.mark.parametrize("damage,message", [
    (lambda d: d["vehicles"][0].pop("trajectory"), "vehicle q has no `trajectory`"),
    (lambda d: d["vehicles"][0]["trajectory"][3]["position"].__setitem__(1, "x"),
     "vehicle q's trajectory step 3's `position` is not a list of numbers"),
    (lambda d: d.__setitem__("dt", "fast"), "the document's `dt` is not a number"),
    (lambda d: d["vehicles"][0]["subtasks"][0].pop("end_step"),
     "vehicle q's sub-task 1 has no `end_step`"),
    (lambda d: d["vehicles"][0]["trajectory"][4].__setitem__("mode", "fly"),
     "vehicle q's trajectory step 4 is in mode `fly`, which its `dynamics` does not have"),
    (lambda d: d["vehicles"][0]["physics"].pop("mass"), "vehicle q's physics has no `mass`"),
    (lambda d: d["vehicles"][0]["trajectory"][2].__setitem__("state", [1.0]),
     "vehicle q's trajectory step 2 has a state or position of the wrong length"),
    # numbers of the right shape that the plan never had: flown between the samples as
    # written, they gave setpoints of 1e18 and NaN (exit 0)
    (lambda d: d["vehicles"][0]["trajectory"][5]["state"].__setitem__(0, 3.0),
     "vehicle q's trajectory does not follow its takeoff dynamics from step 4 to step 5"),
    (lambda d: d["vehicles"][0]["dynamics"]["takeoff"]["A"][0].__setitem__(0, 1e9),
     "vehicle q's trajectory does not follow its takeoff dynamics from step 0 to step 1 "
     "(not a finite state): the file was edited or is damaged"),
])
def test_a_damaged_result_is_named_not_a_traceback(tmp_path, command, damage, message):
    """A result file edited by hand or cut short: what it lacks, exit 2, for every command
    that reads one back (they had raised KeyError and TypeError tracebacks)."""
    res = runner.invoke(app, ["solve", str(MISSIONS / "hop.mtl"), "-q", "--json",
                              str(tmp_path / "r.json")])
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "r.json").read_text())
    damage(data)
    (tmp_path / "bad.json").write_text(json.dumps(data))
    res = runner.invoke(app, [command[0], str(tmp_path / "bad.json"), *command[1:],
                              "-o" if command[0] != "simulate" else "--json",
                              str(tmp_path / ("out.png" if command[0] == "plot" else "out"))])
    assert res.exit_code == 2, res.output
    assert message in res.output and "Traceback" not in res.output


def test_a_plan_that_failed_at_once_plots_without_warnings(tmp_path):
    text = (MISSIONS / "hop.mtl").read_text()
    bad = tmp_path / "tight.mtl"
    import re
    bad.write_text(re.sub(r"eventually \[0, \d+ s\]", "eventually [0, 1 steps]", text, count=1))
    res = runner.invoke(app, ["solve", str(bad), "-q", "--json", str(tmp_path / "r.json")])
    assert res.exit_code == 3, res.output
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = runner.invoke(app, ["plot", str(tmp_path / "r.json"), "-o", str(tmp_path / "r.png")])
    assert res.exit_code == 0, res.output


def test_clearance_is_in_the_json_and_drawn_as_a_tube(tmp_path):
    import matplotlib.pyplot as plt
    import numpy as np

    from mtlc.plot import draw_tube, subtask_margin

    res = runner.invoke(app, ["solve", str(MISSIONS / "reach_avoid.mtl"), "-q", "--objective",
                              "robustness", "--json", str(tmp_path / "r.json"),
                              "--plot", str(tmp_path / "r.png")])
    assert res.exit_code == 0, res.output
    st = json.loads((tmp_path / "r.json").read_text())["vehicles"][0]["subtasks"][0]
    assert st["objective_kind"] == "robustness" and subtask_margin(st) == st["milp_robustness"]
    assert subtask_margin({"objective_kind": "clearance", "clearance": 0.1}) == 0.1
    assert subtask_margin({"objective_kind": "effort"}) is None
    # the tube is the path's r-neighbourhood: its band reaches exactly r beside a straight path
    fig, ax = plt.subplots()
    P = np.c_[np.linspace(0, 1, 5), np.zeros(5)]
    draw_tube(ax, P, 0.2, "red", three_d=False)
    band = ax.patches[0].get_xy()
    assert np.isclose(band[:, 1].max(), 0.2) and np.isclose(band[:, 1].min(), -0.2)
    fig3 = plt.figure()
    ax3 = fig3.add_subplot(projection="3d")
    draw_tube(ax3, np.c_[P, np.zeros(5)], 0.2, "red", three_d=True)
    assert ax3.collections
    plt.close("all")


def test_the_speed_drawn_is_the_velocity_states_or_the_steps_of_the_path():
    """A `linear` model's states are its matrices' (a single integrator has positions only):
    its speed is the steps' length over dt, not states that are not velocities."""
    import numpy as np

    from mtlc.plot import _speeds

    P = np.array([[0.0, 0.0], [0.3, 0.4], [0.3, 0.4]])
    single = {"state_names": ["x0", "x1"], "trajectory": [{"state": list(p)} for p in P]}
    assert np.allclose(_speeds(single, P, 0.5), [1.0, 0.0, 0.0])
    di = {"state_names": ["x", "y", "vx", "vy"],
          "trajectory": [{"state": [*p, 3.0, 4.0]} for p in P]}
    assert np.allclose(_speeds(di, P, 0.5), [5.0, 5.0, 5.0])


def test_quiet_solve_with_highs_prints_no_solver_banner(tmp_path):
    """HiGHS prints a banner from C++ on its first run in a process; `-q` keeps stdout to
    mtlc's own report (a subprocess: the banner comes once per process)."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "mtlc.cli", "solve", str(MISSIONS / "hop.mtl"),
                          "-q", "--solver", "highs"], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Running HiGHS" not in run.stdout and "Copyright" not in run.stdout
    assert "2 sub-tasks (highs" in run.stdout


def test_a_reader_that_stops_reading_does_not_change_the_exit_code(tmp_path):
    """`mtlc check FILE | head -1`: the pipe closes before the report is written; the
    command runs on to its own code (0 here, 1 for a bad file), with nothing on stderr."""
    import subprocess
    import sys

    for path, code in ((MISSIONS / "rescue.mtl", 0), (tmp_path / "bad.mtl", 1)):
        if code:
            path.write_text("mission m\nworkspace [0, 1] x [0, 1]\ntimestep 1 Hz\n"
                            "region A = box [0, 2] x [0, 1]\nregion A = box [0, 1] x [0, 1]\n")
        proc = subprocess.Popen([sys.executable, "-m", "mtlc.cli", "check", str(path)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
        proc.stdout.close()  # before the command (still starting Python) writes anything
        _, errors = proc.communicate(timeout=60)
        assert proc.returncode == code, errors.decode()
        assert b"Traceback" not in errors and b"BrokenPipe" not in errors


def test_stdout_comes_back_after_hiding_from_two_threads_at_once():
    """The pipelined plan's vehicles run HiGHS in two threads; stdout is hidden from the
    first run's start to the last one's end. The interleaving that lost the report (in,
    in, out, out) is forced with events."""
    import os
    import threading

    from mtlc.solver import _silenced_stdout

    def where():
        st = os.fstat(1)
        return st.st_dev, st.st_ino

    before = where()
    first_in, second_in, first_out = threading.Event(), threading.Event(), threading.Event()
    seen = []

    def first():
        with _silenced_stdout(True):
            first_in.set()
            second_in.wait(5)
        first_out.set()

    def second():
        first_in.wait(5)
        with _silenced_stdout(True):
            second_in.set()
            first_out.wait(5)
            seen.append(where())  # still hidden: the first has left, this one has not

    threads = [threading.Thread(target=f) for f in (first, second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    null = os.stat(os.devnull)
    assert seen == [(null.st_dev, null.st_ino)]
    assert where() == before


def test_every_command_s_help_has_its_paragraphs_on_one_line_each():
    """typer's rich help keeps the line breaks of a docstring's later paragraphs and wraps
    them again (ragged); the CLI hands typer each paragraph as one line."""
    from mtlc.cli import app as the_app
    for info in the_app.registered_commands:
        paragraphs = info.help.split("\n\n")
        assert len(paragraphs) >= 1 and all("\n" not in p and p for p in paragraphs), info.help
    res = CliRunner().invoke(the_app, ["export", "--help"])
    assert "so the sub-tasks are solved in order to build the next" in " ".join(res.output.split())
