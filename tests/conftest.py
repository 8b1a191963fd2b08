import json
import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests draw new examples on every run, which is how they find what nobody wrote
# down; under CI (`CI` set, as .ci/run does) they draw the same ones every time, so a
# submission is judged on a fixed suite.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"


def mission(text: str, name: str = "t.mtl"):
    """A mission from its text, parsed and checked as if read from the file ``name``."""
    from mtlc.checker import check
    from mtlc.errors import Source
    from mtlc.parser import parse

    return check(parse(text, name), Source(name, text))


def first_milp(text: str):
    """The effort MILP of the first vehicle's first sub-task of the mission ``text``."""
    from mtlc.compose import Composer
    from mtlc.problem import PLAIN

    m = mission(text)
    v = m.vehicles[0]
    return Composer(m, solver="highs", pipeline=False).problem(v, 0, v.x0, 0, {}).build(PLAIN)


@pytest.fixture(autouse=True)
def _cbc_by_default(monkeypatch):
    """Tests that name no solver get CBC, the solver they were written against, not the
    race that is the default on two cores: a race runs two solvers per MILP and would double
    the suite's CPU time. tests/test_race.py and the subprocess CLI tests run the race."""
    import mtlc.solver

    monkeypatch.setattr(mtlc.solver, "default_solver", lambda: "cbc")


@pytest.fixture(scope="session")
def rescue_result(tmp_path_factory):
    """The rescue mission solved once through the CLI; returns (exit code, output, JSON)."""
    from typer.testing import CliRunner

    from mtlc.cli import app

    out = tmp_path_factory.mktemp("rescue")
    res = CliRunner().invoke(app, ["solve", str(MISSIONS / "rescue.mtl"), "-q",
                                   "--json", str(out / "r.json"), "--plot", str(out / "r.png")])
    data = json.loads((out / "r.json").read_text()) if (out / "r.json").exists() else None
    return res, data, out
