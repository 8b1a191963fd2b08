"""``mtlc export``: a mission's MILPs, or its verified plan in the formats flight stacks read.

Two kinds of format. The MILP formats (``lp``, ``mps``) write each sub-task's model as mtlc
solves it, so they need the mission file. The plan formats start from a result document (the
``mtlc solve --json`` schema, docs/json.md): either one written earlier, or the one mtlc makes
by solving the mission and verifying the plan with the independent monitor. Each plan format is
one module of this package, from the document (and the geodetic origin, where the format is
on the globe) to files.

Everything is written into a staging directory inside the output directory and moved into
place only when every format has succeeded: an error leaves nothing half-written.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from mtlc.errors import UsageError
from mtlc.geo import Origin


@dataclass(frozen=True)
class Format:
    name: str
    what: str
    milp: bool = False  # a model of the mission (needs the .mtl), not of its plan
    geodetic: bool = False  # latitude/longitude: needs an origin
    airborne: bool = False  # a flight stack's mission: needs a 3-D plan
    extra: str | None = None  # the pip extra whose package the writer imports
    module: str | None = None
    writer: str | None = None  # "module:function" taking a Job (plan formats), imported late


FORMATS = {f.name: f for f in (
    Format("lp", "each sub-task's MILP, CPLEX LP format", milp=True),
    Format("mps", "each sub-task's MILP, MPS format", milp=True),
    Format("qgc", "QGroundControl .plan per vehicle", geodetic=True, airborne=True,
           writer="mavlink:write_qgc"),
    Format("wpl", "MAVLink QGC WPL 110 waypoints per vehicle", geodetic=True, airborne=True,
           writer="mavlink:write_wpl"),
    Format("setpoints", "dense ENU and NED setpoints CSV per vehicle", writer="setpoints:write"),
    Format("crazyswarm", "Crazyswarm2 polynomial trajectory CSV per vehicle", airborne=True,
           writer="crazyswarm:write"),
    Format("rosbag", "ROS 2 bag: nav_msgs/Path and MultiDOFJointTrajectory per vehicle",
           extra="ros", module="rosbags", writer="rosbag:write"),
    Format("geojson", "GeoJSON map of the paths and regions", geodetic=True,
           writer="geojson:write"),
)}


@dataclass(frozen=True)
class Options:
    rate: float = 50.0  # Hz, setpoints
    tolerance: float = 0.05  # metres, qgc/wpl: path to the straight segments between items
    fit_tolerance: float = 0.01  # metres, crazyswarm: path to the polynomials
    firmware: str = "px4"  # qgc: firmwareType


@dataclass(frozen=True)
class Written:
    path: Path  # relative to the output directory
    note: str = ""


def parse_formats(text: str) -> list[str]:
    """``qgc,wpl`` -> ``["qgc", "wpl"]``, in the order given, without repeats."""
    names = []
    for raw in text.split(","):
        name = raw.strip().lower()
        if name not in FORMATS:
            raise UsageError(f"unknown export format `{raw.strip()}`",
                             hint="use one or more of " + ", ".join(FORMATS) + ", comma-separated")
        if name not in names:
            names.append(name)
    if not names:
        raise UsageError("--format names no format", hint="e.g. --format qgc,setpoints")
    return names


def require(formats: list[str], *, origin: Origin | None, dim: int, source: str) -> None:
    """Raise :class:`UsageError` before any work when a format cannot be written."""
    for name in formats:
        f = FORMATS[name]
        if f.extra and importlib.util.find_spec(f.module) is None:
            raise UsageError(f"format `{name}` needs the `{f.extra}` extra, which is not installed",
                             hint=f"pip install 'mtlc[{f.extra}]'")
        if f.geodetic and origin is None:
            raise UsageError(f"format `{name}` needs a geodetic origin, and {source} has none",
                             hint="add `origin LAT, LON, ALT` to the mission (degrees, degrees, "
                                  "metres) or pass --origin LAT,LON,ALT")
        if f.airborne and dim < 3:
            raise UsageError(f"format `{name}` is a flight plan and needs altitude; "
                             f"{source} is planar (2-D)",
                             hint="setpoints, rosbag and geojson take 2-D plans (z = 0)")


def check_options(options: Options) -> None:
    if not options.rate > 0:
        raise UsageError("--rate must be positive (Hz)", hint="e.g. --rate 50")
    if not options.tolerance > 0 or not options.fit_tolerance > 0:
        raise UsageError("tolerances must be positive (metres)", hint="e.g. --tolerance 0.05 --fit-tolerance 0.01")
    from mtlc.export.mavlink import FIRMWARE
    if options.firmware not in FIRMWARE:
        raise UsageError(f"unknown firmware `{options.firmware}`", hint="use px4 or ardupilot")


def file_stem(name: str) -> str:
    """A vehicle's or mission's name as a file or ROS topic name: the prime of `q'` is `p`."""
    return name.replace("'", "p")


def load_result(path: Path) -> dict:
    """A result document that a plan can be exported from: written by ``mtlc solve --json``,
    solved, and verified by the monitor."""
    from mtlc.report import read_result

    doc = read_result(path)
    if doc.get("status") != "solved":
        raise UsageError(f"{path} is the result of a failed solve ({doc.get('status')}): "
                         f"it has no plan to export", hint=doc.get("error") or None)
    bad = [c["name"] for c in doc.get("checks", []) if not c.get("ok") and c.get("required", True)]
    bad += [f"{v['name']}/{st['name']}" for v in doc["vehicles"] for st in v.get("subtasks", [])
            if st.get("verified") is not True]
    if bad or not doc.get("checks"):
        raise UsageError(f"{path} holds a plan the monitor did not accept"
                         + (f" ({', '.join(bad[:3])})" if bad else ""),
                         hint="only verified plans are exported: solve the mission again "
                              "with `mtlc solve --json`")
    if any("dynamics" not in v for v in doc["vehicles"]):
        raise UsageError(f"{path} was written by an older mtlc (no `dynamics`)",
                         hint="solve the mission again with `mtlc solve --json`")
    return doc


def export_files(source: Path, formats: list[str], out: Path, *, origin: str | Origin | None = None,
                 options: Options = Options(), solve_options: dict | None = None,
                 monolithic: bool = False) -> list[Written]:
    """Export ``source`` (a ``.mtl`` mission, solved and verified first, or a result document
    from ``mtlc solve --json``) in ``formats`` into directory ``out``. ``origin`` (an
    :class:`Origin` or ``"LAT,LON,ALT"``) overrides the mission's. Returns what was written."""
    from mtlc.geo import parse_origin

    check_options(options)
    if isinstance(origin, str):
        origin = parse_origin(origin)
    milp = [f for f in formats if FORMATS[f].milp]
    plan = [f for f in formats if not FORMATS[f].milp]
    if monolithic and plan:
        raise UsageError("--monolithic writes the mission's one MILP (lp, mps), not a plan",
                         hint=f"drop --monolithic to export {', '.join(plan)}")
    if source.suffix.lower() == ".json":
        if milp:
            raise UsageError(f"{', '.join(milp)} write the mission's MILPs: they need the .mtl "
                             f"file, not a result", hint="export the plan formats from the result")
        doc = load_result(source)
        origin = origin or (Origin(**doc["origin"]) if doc.get("origin") else None)
        require(plan, origin=origin, dim=len(doc["workspace"]["min"]), source=str(source))
        with Staging(out) as stage, stage.errors():
            return stage.commit(write_plan(doc, plan, stage.dir, origin, options))
    from mtlc.checker import load

    m = load(source)
    origin = origin or m.origin
    require(plan, origin=origin, dim=m.dim, source=str(source))
    with Staging(out) as stage, stage.errors():
        written, result = _write_milps(m, milp, stage.dir, solve_options or {}, monolithic,
                                       solve_last=bool(plan))
        if plan:
            from mtlc.compose import plan_mission
            from mtlc.report import plan_to_json
            from mtlc.verify import require_verified, verify_plan

            if result is None:
                result = plan_mission(m, **(solve_options or {}))
            checks = verify_plan(result)
            require_verified(result, checks)
            written += write_plan(plan_to_json(result, checks), plan, stage.dir, origin, options)
        return stage.commit(written)


class _Built(Exception):
    """Raised once the last MILP that needs writing is written, when no plan is wanted."""


def _write_milps(m, formats, out: Path, solve_options: dict, monolithic: bool,
                 solve_last: bool = True):
    """Write the lp/mps files; returns them and the plan of the solve that built them (None
    without one), so a mission exported as MILPs and as a plan is solved once.

    A sub-task's MILP needs the plans of the sub-tasks before it (its start) and of every
    higher-priority vehicle (its separation), so those are solved; the lowest-priority
    vehicle's last sub-task is one no other MILP needs, and without ``solve_last`` it is
    written and not solved: a one-sub-task mission exports at once, also when no solver
    here would find it a plan in its time limit (a reason to export it)."""
    written: list[Written] = []
    if not formats:
        return written, None
    last = (m.vehicles[-1].name, m.vehicles[-1].tasks[-1].name) if m.vehicles else None
    sizes: dict = {}  # file -> (columns, rows, integer columns) of the model written
    import pulp

    def write(prob, stem: str):
        size = (prob.numVariables(), prob.numConstraints(),
                sum(v.cat == pulp.LpInteger for v in prob.variables()))
        for ext in formats:
            (prob.writeLP if ext == "lp" else prob.writeMPS)(str(out / f"{stem}.{ext}"))
            written.append(Written(Path(f"{stem}.{ext}")))
            sizes[written[-1].path] = size

    def read_back():  # once the solves are done: HiGHS is not started beside the race's forks
        for i, w in enumerate(written):
            written[i] = Written(w.path, _read_milp(out / w.path, sizes[w.path]))

    if monolithic:
        from mtlc.monolithic import build_monolithic
        milp = build_monolithic(m, encoding=solve_options.get("encoding"))
        write(milp.prob, file_stem(f"{m.name}_monolithic"))
        read_back()
        return written, None
    from mtlc.compose import plan_mission

    def built(v, task, milp) -> None:
        write(milp.prob, file_stem(f"{v.name}_{task.name}"))
        if not solve_last and (v.name, task.name) == last:
            raise _Built

    try:
        plan = plan_mission(m, on_build=built, **solve_options)
    except _Built:
        plan = None
    read_back()
    return written, plan


def _read_milp(path: Path, size: tuple[int, int, int]) -> str:
    """Read the lp/mps file at ``path`` back with HiGHS's reader (not PuLP's, which wrote
    it) and check it holds the model's ``size`` (columns, rows, integer columns); the
    note for the listing."""
    import highspy

    from mtlc.errors import InternalError

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    status = h.readModel(str(path))
    lp = h.getLp()
    integer = sum(1 for t in (lp.integrality_ or []) if t != highspy.HighsVarType.kContinuous)
    got = (lp.num_col_, lp.num_row_, integer)
    if status != highspy.HighsStatus.kOk or got != size:
        raise InternalError(f"{path.name} reads back in HiGHS as {got[0]} columns, {got[1]} "
                            f"rows and {got[2]} integers ({status}), not the {size[0]}, "
                            f"{size[1]} and {size[2]} written",
                            hint="this is a bug in mtlc's MILP export; please report it")
    return (f"read back by HiGHS: {plural(size[0], 'column')}, {plural(size[1], 'row')}, "
            f"{size[2]} integer")


@dataclass
class Job:
    """What every plan format's writer gets: the result document, its flights, where to
    write, the origin and the options; and what the writers share (a vehicle's mission
    items serve both qgc and wpl)."""

    doc: dict
    flights: list
    out: Path
    origin: Origin | None
    options: Options
    written: list = field(default_factory=list)
    _shared: dict = field(default_factory=dict)

    def put(self, rel: str, text: str, note: str = "") -> None:
        (self.out / rel).write_text(text)
        self.written.append(Written(Path(rel), note))

    def note(self, text: str) -> None:
        self.written.append(Written(Path(""), text))

    def shared(self, key, make):
        """``make()`` once per job for ``key``."""
        if key not in self._shared:
            self._shared[key] = make()
        return self._shared[key]


def write_plan(doc: dict, formats: list[str], out: Path, origin: Origin | None,
               options: Options) -> list[Written]:
    """Write the plan formats among ``formats`` for result document ``doc`` into ``out``,
    each by its writer (``Format.writer``)."""
    from mtlc.export.flight import flights

    job = Job(doc, flights(doc), out, origin, options)
    for name in formats:
        module, function = FORMATS[name].writer.split(":")
        getattr(importlib.import_module(f"mtlc.export.{module}"), function)(job)
    return job.written


def plural(k: int, noun: str) -> str:
    return f"{k} {noun}{'' if k == 1 else 's'}"


class Staging:
    """A directory inside ``out`` that becomes ``out``'s content on :meth:`commit`, and
    disappears without a trace otherwise."""

    def __init__(self, out: Path):
        try:
            out.mkdir(parents=True, exist_ok=True)
            self.dir = Path(tempfile.mkdtemp(prefix=".mtlc-export-", dir=out))
        except OSError as e:
            why = "it is a file" if out.is_file() else e.strerror
            raise UsageError(f"cannot write into {out}: {why}",
                             hint="choose an output folder you can write to (-o DIR)") from None
        self.out = out

    def __enter__(self) -> "Staging":
        return self

    def __exit__(self, *exc) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    @contextlib.contextmanager
    def errors(self):
        """A file system error while writing is the user's to fix (space, permissions)."""
        try:
            yield
        except OSError as e:
            raise UsageError(f"cannot write into {self.out}: {e.strerror or e}",
                             hint="check the folder's free space and permissions") from None

    def commit(self, written: list[Written]) -> list[Written]:
        """Move every written file (or directory) into place; returns them relative to
        ``out``'s parent as given."""
        for w in written:
            if not str(w.path) or str(w.path) == ".":
                continue
            target = self.out / w.path
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(self.dir / w.path, target)
        return written
