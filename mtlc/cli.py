"""The ``mtlc`` command: a thin typer layer over library calls.

Every command catches :class:`MtlcError`, prints it with :func:`mtlc.errors.render` and exits
with the error's documented code (docs/cli.md); no user input reaches a traceback.
"""

from __future__ import annotations

import inspect
import os
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console

from mtlc.errors import ExitCode, InternalError, MtlcError, render

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Compile MTL mission specifications for multi-rotor UAVs into optimal "
                       "trajectories.")


class _Reader:
    """Standard output for the report, read by someone who may stop reading
    (`mtlc check FILE | head -1`): once the pipe closes, what is written goes nowhere, and
    the command runs on to its own exit code (it used to stop at once, exit 1, a spec
    error's code). Python's own flush at exit then writes to /dev/null as well."""

    gone = False

    @property
    def stream(self):
        return sys.stdout  # as it is at each write (a test's runner swaps it)

    def write(self, text: str) -> int:
        if not self.gone:
            try:
                return self.stream.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self.gone:
            try:
                self.stream.flush()
            except BrokenPipeError:
                self._gone()

    def _gone(self) -> None:
        self.gone = True
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), self.stream.fileno())
        except (OSError, ValueError):  # no file descriptor (a test's captured stream)
            pass

    def __getattr__(self, name):  # isatty, encoding, fileno: the stream's
        return getattr(self.stream, name)


out = Console(file=_Reader(), width=None if sys.stdout.isatty() else 150)
err = Console(stderr=True, highlight=False)

MissionArg = Annotated[Path, typer.Argument(help="The .mtl mission file.", show_default=False)]


@app.callback()
def _root() -> None:
    """mtlc: MTL missions for multi-rotor UAVs, compiled to MILPs and solved."""


def _fail(e: MtlcError) -> None:
    typer.echo(render(e), err=True)  # plain text: never wrapped, so carets stay aligned
    raise typer.Exit(int(e.exit_code))


def _run(fn, *args, passthrough: tuple = (), **kw):
    """Call a library function; report any error as mtlc's (``passthrough`` types propagate)."""
    try:
        return fn(*args, **kw)
    except passthrough:
        raise
    except MtlcError as e:
        _fail(e)
    except (KeyboardInterrupt, typer.Exit):
        raise
    except Exception as e:  # noqa: BLE001 - a bug must still not reach the user as a traceback
        import traceback
        detail = traceback.format_exc(limit=-3)
        _fail(InternalError(f"internal error: {type(e).__name__}: {e}",
                            hint="this is a bug in mtlc; please report it with the mission "
                                 "file.\n" + detail))


@app.command()
def check(mission: MissionArg):
    """Parse and check a mission; print a summary. Exit 0 when clean, 1 on spec errors,
    3 on what no plan can meet: deadlines the modes' limits rule out, a start they cannot
    hold, requirements that contradict each other (two vehicles in one exclusive region at
    once, also one parked there after its plan, starts closer than the separation, a goal
    inside an obstacle; docs/composition.md)."""
    from mtlc.checker import load
    from mtlc.report import print_summary

    m = _run(load, mission)
    _run(_deadlines_met, m)
    print_summary(m, out)


def _deadlines_met(m) -> None:
    from mtlc.conflicts import required_conflicts
    from mtlc.deadlines import unmeetable
    from mtlc.errors import NoPlanError

    errors = unmeetable(m) + required_conflicts(m)
    if errors:
        raise NoPlanError(errors[0].message, source=m.source, diagnostics=errors)


Encoding = Annotated[Optional[str], typer.Option(
    "--encoding", help="MILP encoding: `fast` (default) or `paper` (docs/encoding.md).")]
SolverOpt = Annotated[Optional[str], typer.Option(
    "--solver", help="`cbc`, `highs`, `scip`, or `race` (two at once; the default on 2+ cores).")]
TimeLimit = Annotated[Optional[float], typer.Option("--time-limit", help="Seconds per sub-task.")]
Gap = Annotated[Optional[float], typer.Option("--gap", help="Relative MIP gap to stop at.")]
Threads = Annotated[Optional[int], typer.Option("--threads", help="Solver threads (default 1).")]
Objective = Annotated[Optional[str], typer.Option(
    "--objective", help="`effort` (the paper's sum |u|, default) or `robustness` (max clearance).")]
Clearance = Annotated[Optional[str], typer.Option(
    "--clearance", help="Metres: minimize effort keeping every region and obstacle this far; "
                        "`auto`: as far as the simulated flight strays (docs/simulation.md).")]
Segments = Annotated[Optional[str], typer.Option(
    "--segments", help="`safe` (default: clear of obstacles between samples too) or `samples`.")]
Wind = Annotated[Optional[str], typer.Option("--wind", help="VX,VY,VZ m/s of steady wind (simulation).")]
Gust = Annotated[float, typer.Option("--gust", help="m/s, standard deviation of the gusts.")]
MassError = Annotated[float, typer.Option("--mass-error", help="Percent: the flown mass off the planned.")]
Noise = Annotated[float, typer.Option("--noise", help="m, standard deviation of the measured position.")]
Seed = Annotated[int, typer.Option("--seed", help="Seed of the gusts and the noise.")]


def _options(encoding, solver, time_limit, gap, threads, objective=None, clearance=None,
             segments=None) -> dict:
    from mtlc.errors import UsageError

    if segments is not None and segments not in ("safe", "samples"):
        raise UsageError(f"unknown --segments `{segments}`", hint="use `safe` or `samples`")
    if objective is not None and objective not in ("effort", "robustness"):
        raise UsageError(f"unknown objective `{objective}`", hint="use `effort` or `robustness`")
    if clearance is not None:
        try:
            clearance = float(clearance)
        except ValueError:
            raise UsageError(f"--clearance `{clearance}` is not a number of metres",
                             hint="e.g. --clearance 0.1, or --clearance auto (on `solve`)") from None
        if not clearance > 0:
            raise UsageError("--clearance must be positive (metres)",
                             hint="e.g. --clearance 0.1; leave it out for plans that may "
                                  "graze the regions' faces")
    if encoding is not None and encoding not in ("fast", "paper"):
        raise UsageError(f"unknown encoding `{encoding}`", hint="use `fast` or `paper`")
    from mtlc.solver import SOLVER_NAMES

    if solver is not None and solver not in SOLVER_NAMES:
        raise UsageError(f"unknown solver `{solver}`",
                         hint="use `cbc`, `highs`, `scip` or `race`")
    if time_limit is not None and time_limit <= 0:
        raise UsageError("--time-limit must be positive",
                         hint="seconds per sub-task, e.g. --time-limit 60")
    if gap is not None and not 0 <= gap < 1:
        raise UsageError("--gap must be in [0, 1)",
                         hint="a relative MIP gap: 0 proves optimality, 0.01 stops within 1 %")
    if threads is not None and threads < 1:
        raise UsageError("--threads must be at least 1", hint="e.g. --threads 1")
    out = dict(encoding=encoding, solver=solver, time_limit=time_limit, gap=gap, threads=threads)
    if objective is not None or clearance is not None:
        out.update(objective=objective, clearance=clearance)
    if segments is not None:
        out.update(segments=segments)
    return out


def _disturbances(wind, gust, mass_error, noise, seed):
    from mtlc.errors import UsageError
    from mtlc.simulate import Disturbances

    w = (0.0, 0.0, 0.0)
    if wind is not None:
        try:
            w = tuple(float(x) for x in wind.split(","))
        except ValueError:
            w = ()
        if len(w) != 3:
            raise UsageError(f"--wind `{wind}` is not VX,VY,VZ", hint="e.g. --wind 2,0,0 (m/s)")
    if gust < 0 or noise < 0:
        raise UsageError("--gust and --noise must not be negative",
                         hint="they are magnitudes (m/s, m); 0 turns one off")
    if mass_error <= -100:
        raise UsageError("--mass-error must be above -100 %",
                         hint="a percentage of the model's mass: --mass-error 10 flies 10 % "
                              "heavier, -10 lighter")
    return Disturbances(w, gust, mass_error, noise, seed)


@app.command()
def simulate(result: Annotated[Path, typer.Argument(help="A result written by `mtlc solve --json`.",
                                                    show_default=False)],
             json_path: Annotated[Optional[Path], typer.Option(
                 "--json", help="Write the result with its `simulation` section.")] = None,
             plot_path: Annotated[Optional[Path], typer.Option(
                 "--plot", help="Draw the flown path beside the plan (.png/.svg/.pdf).")] = None,
             wind: Wind = None, gust: Gust = 0.0, mass_error: MassError = 0.0, noise: Noise = 0.0,
             seed: Seed = 0):
    """Fly a saved plan on the nonlinear quadrotor under SE(3) tracking control; judge the
    flown path with the monitor (docs/simulation.md). Exit 0 when it ran, even if the flown
    path fails: the table says where."""
    from mtlc.report import print_simulation, read_result
    from mtlc.simulate import simulate as fly

    dist = _run(_disturbances, wind, gust, mass_error, noise, seed)
    _run(_writable, json_path, plot_path)
    doc = _run(read_result, result)
    if doc.get("status") != "solved" or "dynamics" not in doc["vehicles"][0]:
        _fail(_usage(f"{result} has no plan to fly (status {doc.get('status')}, or written by "
                     "an older mtlc)", "solve the mission again with `mtlc solve --json`"))
    doc["simulation"] = _run(fly, doc, dist)
    print_simulation(doc["simulation"], out)
    _outputs(doc, json_path, plot_path)


def _writable(*paths) -> None:
    """Fail now, before any planning or flying, when an output file cannot be written: the
    path is a folder, or the nearest folder that exists on the way to it is a file or not
    writable (what this cannot see, e.g. a read-only mount, the write itself reports)."""
    import os

    from mtlc.errors import UsageError
    for path in paths:
        if path is None:
            continue
        if path.is_dir():
            raise UsageError(f"cannot write {path}: it is a folder", hint="name a file in it")
        folder = path.absolute().parent
        while not folder.exists():
            folder = folder.parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            why = "is a file" if not folder.is_dir() else "is not writable"
            raise UsageError(f"cannot write {path}: {folder} {why}",
                             hint="choose a path in a folder you can write to")


def _outputs(doc: dict, json_path, plot_path) -> None:
    if json_path is not None:
        _run(_write_json, json_path, doc)
        out.print(f"wrote {json_path}")
    if plot_path is not None:
        from mtlc.plot import plot as draw
        _run(draw, doc, plot_path)
        out.print(f"wrote {plot_path}")


@app.command()
def solve(mission: MissionArg,
          json_path: Annotated[Optional[Path], typer.Option("--json", help="Write the result as JSON.")] = None,
          plot_path: Annotated[Optional[Path], typer.Option("--plot", help="Draw the plan (.png/.svg/.pdf).")] = None,
          encoding: Encoding = None, solver: SolverOpt = None, time_limit: TimeLimit = None,
          gap: Gap = None, threads: Threads = None, objective: Objective = None,
          clearance: Clearance = None, segments: Segments = None,
          monolithic: Annotated[bool, typer.Option(
              "--monolithic", help="Solve the whole mission as one MILP (the baseline; "
                                   "--time-limit is then for the whole solve).")] = False,
          quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")] = False,
          fly: Annotated[bool, typer.Option(
              "--simulate", help="Then fly the plan on the nonlinear model (as `mtlc simulate`).")] = False,
          wind: Wind = None, gust: Gust = 0.0, mass_error: MassError = 0.0, noise: Noise = 0.0,
          seed: Seed = 0):
    """Plan the whole mission, verify it with the independent monitor, report and draw it.

    Exit 0 when every sub-task is solved and verified, 1 for spec errors, 2 for usage errors,
    3 when a sub-task has no solution, 4 for internal or solver errors."""
    from mtlc.checker import load
    from mtlc.errors import NoPlanError
    from mtlc.report import plan_to_json, print_plan
    from mtlc.verify import require_verified, verify_plan

    auto = clearance == "auto"
    opts = _run(_options, encoding, solver, time_limit, gap, threads, objective,
                None if auto else clearance, segments)
    dist = _run(_disturbances, wind, gust, mass_error, noise, seed) if fly or auto else None
    if auto and (monolithic or objective):
        _fail(_usage("--clearance auto plans each sub-task's clearance itself",
                     "drop --monolithic and --objective"))
    m = _run(load, mission)
    if plot_path is not None and plot_path.suffix.lower() not in (".png", ".svg", ".pdf"):
        _fail(_usage(f"cannot draw to `{plot_path.name}`", "use a .png, .svg or .pdf file name"))
    _run(_writable, json_path, plot_path)
    if fly:  # known before any planning
        from mtlc.simulate import require_flyable
        _run(require_flyable, [(v.name, v.kind, v.physics is not None) for v in m.vehicles])
    if auto:
        return _auto_clearance(m, dist, opts, json_path, plot_path)
    try:
        plan = _with_progress(m, opts, quiet, monolithic)
    except NoPlanError as e:
        if json_path is not None and e.partial is not None:
            _write_json(json_path, plan_to_json(e.partial, [], status="no_plan", error=e.message))
        _fail(e)
    checks = _run(verify_plan, plan)
    print_plan(plan, checks, out)
    doc = plan_to_json(plan, checks)
    _run(require_verified, plan, checks)
    if fly:
        from mtlc.report import print_simulation
        from mtlc.simulate import simulate as run_simulation
        doc["simulation"] = _run(run_simulation, doc, dist)
        print_simulation(doc["simulation"], out)
    _outputs(doc, json_path, plot_path)


def _auto_clearance(m, dist, opts, json_path, plot_path) -> None:
    from mtlc.clearance import SAFETY, auto_clearance
    from mtlc.errors import NoPlanError
    from mtlc.report import print_plan, print_simulation

    with err.status("planning, flying and re-planning (--clearance auto)"):
        res = _run(auto_clearance, m, dist, opts)
    print_plan(res.plan, res.checks, out)
    print_simulation(res.doc["simulation"], out, advise=False)
    for n, r in enumerate(res.rounds, 1):
        asked = ", ".join(f"{v}/{t} {c:.3g}" for (v, t), c in r.clearances.items()) or "none"
        out.print(f"clearance auto, round {n}: clearances (m) {asked}; "
                  f"{len(r.uncovered)} sub-task(s) not covered")
    _outputs(res.doc, json_path, plot_path)
    if not res.covered:
        _fail(NoPlanError(f"--clearance auto: {res.failure}", None,
                          f"each round asks {SAFETY:g}x the flown error; lower the disturbances "
                          "or give the mission more room", source=m.source))
    out.print(f"clearance auto: every sub-task covered after {len(res.rounds)} round(s)")


def _usage(message, hint=None):
    from mtlc.errors import UsageError
    return UsageError(message, hint=hint)


def _with_progress(m, opts, quiet, monolithic=False):
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from mtlc.compose import plan_mission
    from mtlc.errors import NoPlanError

    total = sum(len(v.tasks) for v in m.vehicles)
    if monolithic:
        from mtlc.monolithic import plan_monolithic
        if quiet:
            return _run(plan_monolithic, m, passthrough=(NoPlanError,), **opts)
        with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                      console=err, transient=True) as progress:
            bar = progress.add_task(f"building the monolithic MILP ({total} sub-tasks)")

            def built(milp):
                progress.update(bar, description=f"solving the monolithic MILP "
                                                 f"({milp.binaries} binaries)")

            return _run(plan_monolithic, m, progress=built, passthrough=(NoPlanError,), **opts)
    with _planning(quiet, total) as tick:
        return _run(plan_mission, m, progress=tick, passthrough=(NoPlanError,), **opts)


@contextmanager
def _planning(quiet: bool, total: int | None = None):
    """The progress display of a command that plans: yields the planner's ``progress``
    callback (None when ``quiet``), which names the sub-task being solved and, when
    ``total`` sub-tasks are known, how far along the mission is."""
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    if quiet:
        yield None
        return
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=err, transient=True) as progress:
        bar = progress.add_task("planning", total=total)
        started = []  # sub-tasks begun, in the order they began (vehicles may run side by side)

        def tick(v, task, i):
            started.append(task)
            n = len(started)
            progress.update(bar, completed=n - 1,
                            description=f"solving {v.name}/{task.name} ({task.mode}) "
                                        + (f"[{n}/{total}]" if total else f"[{n}]"))

        yield tick


def _write_json(path: Path, data: dict) -> None:
    import json

    from mtlc.errors import UsageError
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1, allow_nan=False))
    except OSError as e:
        raise UsageError(f"cannot write {path}: {e.strerror}",
                         hint="choose a path in a folder you can write to") from None


@app.command()
def export(source: Annotated[Path, typer.Argument(
               help="A .mtl mission (solved first) or a result written by `mtlc solve --json`.",
               show_default=False)],
           output: Annotated[Path, typer.Option("--output", "-o", help="Directory for the files.")] = Path("lp"),
           formats: Annotated[str, typer.Option(
               "--format", "-f", help="Comma-separated: lp, mps, qgc, wpl, setpoints, crazyswarm, "
                                      "rosbag, geojson (docs/export.md).")] = "lp",
           origin: Annotated[Optional[str], typer.Option(
               "--origin", help="LAT,LON,ALT of the local frame's (0, 0, 0), degrees and metres "
                                "(overrides the mission's `origin`).")] = None,
           rate: Annotated[float, typer.Option("--rate", help="Hz, for setpoints.")] = 50.0,
           tolerance: Annotated[float, typer.Option(
               "--tolerance", help="Metres the qgc/wpl waypoints' segments may leave the plan.")] = 0.05,
           fit_tolerance: Annotated[float, typer.Option(
               "--fit-tolerance", help="Metres the crazyswarm polynomials may leave the plan.")] = 0.01,
           firmware: Annotated[str, typer.Option("--firmware", help="qgc: `px4` or `ardupilot`.")] = "px4",
           mps: Annotated[bool, typer.Option("--mps", help="Same as adding `mps` to --format.")] = False,
           encoding: Encoding = None, solver: SolverOpt = None, time_limit: TimeLimit = None,
           gap: Gap = None, threads: Threads = None, objective: Objective = None,
           clearance: Clearance = None, segments: Segments = None,
           monolithic: Annotated[bool, typer.Option(
               "--monolithic", help="lp/mps: the whole mission's one MILP instead (no solve).")] = False,
           quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")] = False):
    """Write the mission's MILPs (lp, mps: one `<vehicle>_<subtask>` file per sub-task) or its
    verified plan for flight stacks (qgc, wpl, setpoints, crazyswarm, rosbag, geojson).

    A sub-task's MILP starts from the state its predecessor ends in, so the sub-tasks are
    solved in order to build the next (the lowest-priority vehicle's last one, which no other
    MILP needs, only when a plan format is asked for too); each file is the model exactly as
    mtlc solves it.
    Nothing is written unless every format succeeds. Exit codes as for `solve`."""
    from mtlc.export import Options, export_files, parse_formats

    names = _run(parse_formats, formats + (",mps" if mps else ""))
    opts = _run(_options, encoding, solver, time_limit, gap, threads, objective, clearance,
                segments)
    options = Options(rate=rate, tolerance=tolerance, fit_tolerance=fit_tolerance, firmware=firmware)
    plans = source.suffix.lower() != ".json" and not monolithic  # a result is not re-solved
    with _planning(quiet or not plans) as tick:
        written = _run(export_files, source, names, output, origin=origin, options=options,
                       solve_options={**opts, "progress": tick}, monolithic=monolithic)
    for w in written:
        if str(w.path) in ("", "."):
            out.print(f"note: {w.note}")
        else:
            out.print(f"{output / w.path}" + (f"  ({w.note})" if w.note else ""))


@app.command("plot")
def plot_cmd(result: Annotated[Path, typer.Argument(help="A result written by `mtlc solve --json`.")],
             output: Annotated[Path, typer.Option("--output", "-o", help="Image file (.png/.svg/.pdf).")] = Path("plan.png")):
    """Redraw the plot of a saved result."""
    from mtlc.plot import plot as draw
    from mtlc.report import read_result

    _run(_writable, output)
    data = _run(read_result, result)
    _run(draw, data, output)
    out.print(f"wrote {output}")


def _reflow(app: typer.Typer) -> None:
    """Each command's help from its docstring, every paragraph one line: typer's rich help
    wraps the first paragraph but keeps a later one's line breaks and then wraps it again,
    ragged (typer 0.28)."""
    for info in app.registered_commands:
        doc = inspect.cleandoc(info.callback.__doc__ or "")
        info.help = "\n\n".join(" ".join(p.split()) for p in doc.split("\n\n"))


_reflow(app)


def main() -> None:
    try:
        app()
    except SystemExit as e:
        code = e.code
        # click reports usage errors with status 2 already; keep it
        sys.exit(code if isinstance(code, int) else ExitCode.USAGE_ERROR)


if __name__ == "__main__":
    main()
