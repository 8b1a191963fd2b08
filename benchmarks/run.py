"""mtlc beside the paper: per-sub-task times, composed vs monolithic, scaling, memory,
the objectives side by side, and the robustness search under other deadlines.

    .venv/bin/python benchmarks/run.py                # everything, ~70 min on 2 cores
    .venv/bin/python benchmarks/run.py --quick        # one repeat, short limits, ~5 min
    .venv/bin/python benchmarks/run.py --parts subtasks,memory

Writes to benchmarks/results/ (or --out): summary.md (every part measured so far, from
part_<name>.md), subtasks.csv,
composed_vs_monolithic.csv, scaling.csv, objectives.csv, memory.csv, deadlines.csv, peers.csv,
export.csv, simulate.csv, undesigned.csv, witness.csv, machine.txt, and the plots
subtasks.png and scaling.png. Times are wall clock around each solver call (for CBC that
includes writing the model and starting the process), medians over the repeats. Not part
of the test suite: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from generate import crossing  # noqa: E402
from generate import rescue as generated  # noqa: E402
from mtlc.checker import check, load  # noqa: E402
from mtlc.compose import Composer, _extend  # noqa: E402
from mtlc.errors import MtlcError, NoPlanError, Source  # noqa: E402
from mtlc.monolithic import plan_monolithic  # noqa: E402
from mtlc.parser import parse  # noqa: E402

RESCUE = ROOT / "missions" / "rescue.mtl"
# Table I of the paper: seconds per sub-task, CPLEX on a 3.7 GHz Core i7.
PAPER_TABLE_I = {
    ("q1", "AA'"): 2.7, ("q1", "AC"): 6.3, ("q1", "CF"): 10.3, ("q1", "FF'"): 3.0,
    ("q1", "FH1"): 5.7, ("q1", "H1H1'"): 2.5,
    ("q2", "BB'"): 2.7, ("q2", "BD"): 5.8, ("q2", "D"): 2.0, ("q2", "DG"): 11.1,
    ("q2", "GG'"): 3.0, ("q2", "GH2"): 5.7, ("q2", "H2H2'"): 2.5,
}
PAPER_TOTAL = 63.3


class Report:
    """Prints and keeps every line, per part, for summary.md."""

    def __init__(self):
        self.lines: list[str] = []

    def __call__(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.append(text)

    def take(self) -> list[str]:
        lines, self.lines = self.lines, []
        return lines


def write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def machine() -> str:
    from importlib.metadata import version

    import pulp
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo")
                if ln.startswith("model name")), platform.processor())
    mem = next((ln.split(":", 1)[1].strip() for ln in open("/proc/meminfo")
                if ln.startswith("MemTotal")), "?")
    return (f"date: {time.strftime('%Y-%m-%d %H:%M %Z')}\ncpu: {cpu}, {os.cpu_count()} cores\n"
            f"memory: {mem}\npython: {platform.python_version()}\npulp: {pulp.__version__} "
            f"(bundled CBC)\nhighspy: {version('highspy')}\n"
            f"platform: {platform.platform()}\n")


def load_text(text: str, name: str):
    return check(parse(text, name), Source(name, text))


# ------------------------------------------------------------------ 1. per sub-task

def instances(m, plan):
    """Every sub-task of a composed plan as (vehicle, index, start state, start step,
    higher-priority positions): the same sub-problems for every solver and encoding."""
    cap = max(sum(t.horizon for t in v.tasks) for v in m.vehicles) + 1
    out = []
    for n, vp in enumerate(plan.vehicles):
        others = {o.vehicle.name: _extend(o.positions(), cap) for o in plan.vehicles[:n]}
        x = vp.vehicle.x0
        for i, sp in enumerate(vp.subpaths):
            out.append((vp.vehicle, i, x, sp.start_step, others))
            x = sp.states[-1]
    return out


def part_subtasks(say, out: Path, repeats: int, paper_repeats: int, limit: float) -> None:
    say("## 1. Per rescue sub-task: mtlc against the paper's Table I")
    m = load(RESCUE)
    ref = Composer(m).plan()
    cases = instances(m, ref)
    configs = [("cbc", "fast", repeats), ("highs", "fast", repeats),
               ("cbc", "paper", paper_repeats), ("highs", "paper", paper_repeats)]
    times: dict = {}
    rows = []
    for solver, encoding, reps in configs:
        comp = Composer(m, solver=solver, encoding=encoding, time_limit=limit)
        for v, i, x0, start, others in cases:
            task = v.tasks[i]
            secs, stats = [], set()
            for _ in range(reps):
                milp = comp.problem(v, i, x0, start, others).build()
                res = comp.solver.solve(milp.prob)
                secs.append(res.seconds)
                stats.add(res.status.value)
            times[(v.name, task.name, solver, encoding)] = (median(secs), stats, milp.binaries)
            rows.append({"vehicle": v.name, "subtask": task.name, "mode": task.mode,
                         "solver": solver, "encoding": encoding, "repeats": reps,
                         "median_s": round(median(secs), 4), "min_s": round(min(secs), 4),
                         "max_s": round(max(secs), 4), "status": "/".join(sorted(stats)),
                         "objective": res.objective, "binaries": milp.binaries,
                         "constraints": milp.constraints,
                         "paper_s": PAPER_TABLE_I.get((v.name, task.name))})
            print(f"   {v.name}/{task.name} {solver}/{encoding}: {median(secs):.2f} s", flush=True)
    write_csv(out / "subtasks.csv", rows)
    say(f"median of {repeats} runs (fast) and {paper_repeats} (paper), time limit {limit:g} s "
        "per solve; `*` = stopped at the limit. Ratio = paper's time / mtlc CBC fast.")
    say()
    say("| sub-task | paper (CPLEX) | CBC fast | HiGHS fast | CBC paper | HiGHS paper | "
        "ratio | fast binaries |")
    say("|---|---:|---:|---:|---:|---:|---:|---:|")
    tot = {c: 0.0 for c in configs}
    for v, i, *_ in cases:
        name = v.tasks[i].name
        cells = []
        for c in configs:
            t, stats, _ = times[(v.name, name, c[0], c[1])]
            tot[c] += t
            mark = "*" if stats - {"optimal"} else ""
            cells.append(f"{t:.2f}{mark}")
        p = PAPER_TABLE_I[(v.name, name)]
        t0 = times[(v.name, name, "cbc", "fast")][0]
        say(f"| {v.name}/{name} | {p:.1f} | " + " | ".join(cells) +
            f" | {p / t0:.1f}x | {times[(v.name, name, 'cbc', 'fast')][2]} |")
    say(f"| **total** | {PAPER_TOTAL:.1f} | " + " | ".join(f"{tot[c]:.2f}" for c in configs) +
        f" | {PAPER_TOTAL / tot[configs[0]]:.1f}x | |")
    fast = [times[(v.name, v.tasks[i].name, "cbc", "fast")][0] for v, i, *_ in cases]
    say()
    say(f"CBC fast: median sub-task {median(fast):.2f} s, slowest {max(fast):.2f} s; "
        f"{sum(t <= 0.25 for t in fast)}/{len(fast)} sub-tasks within the 0.25 s target.")
    say()
    _plot_subtasks(out / "subtasks.png", cases, times)


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _plot_subtasks(path, cases, times):
    import numpy as np
    plt = _pyplot()
    labels = [f"{v.name}/{v.tasks[i].name}" for v, i, *_ in cases]
    series = [("paper (CPLEX)", [PAPER_TABLE_I[(v.name, v.tasks[i].name)] for v, i, *_ in cases])]
    for s, e in (("cbc", "fast"), ("highs", "fast"), ("cbc", "paper"), ("highs", "paper")):
        series.append((f"{s} {e}", [times[(v.name, v.tasks[i].name, s, e)][0] for v, i, *_ in cases]))
    x = np.arange(len(labels))
    w = 0.8 / len(series)
    fig, ax = plt.subplots(figsize=(12, 4.5))
    for k, (name, ys) in enumerate(series):
        ax.bar(x + (k - len(series) / 2 + 0.5) * w, ys, w, label=name)
    ax.axhline(0.25, color="k", ls=":", lw=1, label="0.25 s target")
    ax.set_yscale("log")
    ax.set_xticks(x, labels, rotation=45, ha="right")
    ax.set_ylabel("solve time per sub-task [s]")
    ax.legend(ncol=3, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------ 2. composed vs monolithic

def cost(plan) -> float:
    return sum(sp.result.objective for vp in plan.vehicles for sp in vp.subpaths)


def run_composed(m):
    plan = Composer(m).plan()
    solve = sum(sp.result.seconds for vp in plan.vehicles for sp in vp.subpaths)
    return plan, solve


def run_monolithic(m, limit, solver=None):
    try:
        plan = plan_monolithic(m, time_limit=limit, solver=solver)
        info = plan.monolithic
        return dict(status=info.result.status.value, objective=info.result.objective,
                    bound=info.result.bound, seconds=info.result.seconds,
                    wall=plan.wall_seconds, binaries=info.binaries,
                    constraints=info.constraints, start=info.start_objective,
                    start_seconds=info.start_seconds)
    except NoPlanError as e:
        info = e.partial.monolithic if e.partial is not None else None
        r = info.result if info else None
        return dict(status=r.status.value if r else "error", objective=None,
                    bound=r.bound if r else None, seconds=r.seconds if r else None,
                    wall=None, binaries=info.binaries if info else None,
                    constraints=info.constraints if info else None, start=None,
                    start_seconds=None)


def _status_kib(pid: int, field: str) -> int:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for ln in fh:
                if ln.startswith(field + ":"):
                    return int(ln.split()[1])
    except OSError:
        pass
    return 0


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(c) for c in fh.read().split()]
    except OSError:
        return []


def end_to_end(path: Path, extra=()) -> tuple[float, int, int]:
    """Wall seconds, exit code and peak RSS (KiB, the largest process of the tree: mtlc or
    a solver child) of one `mtlc solve` run.

    The peak is polled from /proc (VmHWM) every 20 ms: wait4's ru_maxrss would report this
    benchmark's own size, which the child inherits at fork and records at exec."""
    exe = Path(sys.executable).parent / "mtlc"
    t0 = time.perf_counter()
    p = subprocess.Popen([str(exe), "solve", str(path), "-q", *extra],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    peak = 0
    while p.poll() is None:
        for pid in [p.pid, *_children(p.pid)]:
            peak = max(peak, _status_kib(pid, "VmHWM"))
        time.sleep(0.02)
    return time.perf_counter() - t0, p.returncode, peak


def part_monolithic(say, out: Path, repeats: int, limit: float) -> None:
    say("## 2. Composed vs monolithic (rescue, composed with CBC, fast encoding; the "
        "monolithic MILP solved by HiGHS from the composed plan as its MIP start)")
    m = load(RESCUE)
    walls, solves, plans = [], [], []
    for _ in range(repeats):
        plan, solve = run_composed(m)
        walls.append(plan.wall_seconds)
        solves.append(solve)
        plans.append(plan)
    e2e = [end_to_end(RESCUE)[0] for _ in range(repeats)]
    c_cost = cost(plans[0])
    mono = run_monolithic(m, limit, solver="highs")
    row = {"composed_wall_s": round(median(walls), 3), "composed_solver_s": round(median(solves), 3),
           "composed_end_to_end_s": round(median(e2e), 3), "composed_cost": round(c_cost, 6),
           "composed_binaries": sum(sp.binaries for vp in plans[0].vehicles for sp in vp.subpaths),
           "monolithic_status": mono["status"], "monolithic_s": mono["seconds"],
           "monolithic_limit_s": limit, "monolithic_cost": mono["objective"],
           "monolithic_bound": mono["bound"], "monolithic_binaries": mono["binaries"],
           "monolithic_start_cost": mono["start"], "monolithic_start_s": mono["start_seconds"]}
    write_csv(out / "composed_vs_monolithic.csv", [row])
    say(f"composed: {median(walls):.2f} s planning wall (median of {repeats}), solver "
        f"{median(solves):.2f} s, `mtlc solve` end to end {median(e2e):.2f} s "
        f"(paper: {PAPER_TOTAL} s); cost {c_cost:.4f}, {row['composed_binaries']} binaries "
        f"in 13 MILPs")
    if mono["seconds"] is None:
        say(f"monolithic: {mono['status']}")
        return
    stopped = mono["status"] != "optimal"
    if mono["start"] is not None:
        say(f"MIP start: the composed plan completed into the monolithic MILP, cost "
            f"{mono['start']:.4f} ({mono['start_seconds']:.1f} s to compose and complete)")
    say(f"monolithic: {mono['status']}{' at the time limit' if stopped else ''} after "
        f"{mono['seconds']:.1f} s (limit {limit:g} s), {mono['binaries']} binaries in one MILP"
        + (f", cost {mono['objective']:.4f}" if mono["objective"] is not None else "")
        + (f", best bound {mono['bound']:.4f}" if mono["bound"] is not None else ""))
    ratio = mono["seconds"] / median(walls)
    say(f"time ratio monolithic / composed: {'>= ' if stopped else ''}{ratio:.1f}x")
    if mono["objective"] is not None:
        gap = (c_cost - mono["objective"]) / mono["objective"]
        say(f"cost gap (composed - monolithic) / monolithic: {100 * gap:+.1f} % against the "
            "monolithic incumbent" + (
                f"; at most {100 * (c_cost - mono['bound']) / mono['bound']:+.0f} % against "
                "its bound" if stopped and mono["bound"] else ""))
    say()


# ------------------------------------------------------------------ 3. scaling

def part_scaling(say, out: Path, limit: float, vehicles, steps, pillars) -> None:
    say("## 3. Scaling (generated rescue missions, benchmarks/generate.py)")
    say(f"one run per point; monolithic time limit {limit:g} s (`>=` = stopped there)")
    say()
    say("| axis | value | composed s | composed binaries | largest MILP rows | "
        "monolithic s | monolithic binaries | monolithic status |")
    say("|---|---:|---:|---:|---:|---:|---:|---|")
    rows = []
    points = ([("vehicles", k, dict(vehicles=k)) for k in vehicles]
              + [("window_steps", n, dict(vehicles=1, window_steps=n)) for n in steps]
              + [("pillars", p, dict(vehicles=1, pillars=p)) for p in pillars])
    for axis, value, kw in points:
        try:
            m = load_text(generated(**kw), f"{axis}_{value}.mtl")
        except MtlcError as e:
            say(f"| {axis} | {value} | not generated: {e.message} | | | | | |")
            continue
        try:
            plan, _ = run_composed(m)
            c_s = plan.wall_seconds
            c_bin = sum(sp.binaries for vp in plan.vehicles for sp in vp.subpaths)
            c_rows = max(sp.constraints for vp in plan.vehicles for sp in vp.subpaths)
            c_cost = cost(plan)
        except MtlcError as e:
            c_s = c_bin = c_rows = c_cost = None
            say(f"composed {axis}={value}: {e.message}")
        mono = run_monolithic(m, limit)
        row = {"axis": axis, "value": value, "composed_s": c_s, "composed_binaries": c_bin,
               "composed_largest_rows": c_rows, "composed_cost": c_cost,
               "monolithic_s": mono["seconds"], "monolithic_binaries": mono["binaries"],
               "monolithic_status": mono["status"], "monolithic_cost": mono["objective"],
               "monolithic_bound": mono["bound"]}
        rows.append(row)
        ge = ">= " if mono["status"] != "optimal" else ""
        fmt = (lambda x, f: "-" if x is None else format(x, f))
        say(f"| {axis} | {value} | {fmt(c_s, '.2f')} | {fmt(c_bin, 'd')} | {fmt(c_rows, 'd')} | "
            f"{ge}{fmt(mono['seconds'], '.1f')} | {fmt(mono['binaries'], 'd')} | {mono['status']} |")
    write_csv(out / "scaling.csv", rows)
    v = {r["value"]: r["composed_s"] for r in rows if r["axis"] == "vehicles"}
    if v.get(2) and v.get(max(v)):
        say()
        say(f"composed time, {max(v)} vehicles / 2 vehicles: {v[max(v)] / v[2]:.1f}x "
            f"(target <= 5x for 8/2)")
    say()
    _plot_scaling(out / "scaling.png", rows, limit)


def _plot_scaling(path, rows, limit):
    plt = _pyplot()
    axes = ["vehicles", "window_steps", "pillars"]
    titles = {"vehicles": "vehicles", "window_steps": "steps per 10 s window (N)",
              "pillars": "pillar obstacles per block"}
    fig, ax = plt.subplots(2, 3, figsize=(13, 7))
    for j, a in enumerate(axes):
        rs = [r for r in rows if r["axis"] == a]
        xs = [max(r["value"], 0.5) for r in rs]  # 0 pillars drawn at 0.5 on the log axis
        for key, label, style in (("composed", "composed", "o-"), ("monolithic", "monolithic", "s--")):
            ys = [r[f"{key}_s"] for r in rs]
            ax[0, j].plot(xs, [y if y is not None else float("nan") for y in ys], style, label=label)
            if key == "monolithic":
                hit = [(x, y) for x, y, r in zip(xs, ys, rs)
                       if y is not None and r["monolithic_status"] != "optimal"]
                if hit:
                    ax[0, j].plot(*zip(*hit), "rv", mfc="none", ms=10, label="stopped at the limit")
            bs = [r[f"{key}_binaries"] for r in rs]
            ax[1, j].plot(xs, [b if b is not None else float("nan") for b in bs], style, label=label)
        ax[0, j].axhline(limit, color="r", ls=":", lw=1)
        for i in range(2):
            ax[i, j].set_xscale("log")
            ax[i, j].set_yscale("log")
            ax[i, j].set_xticks(xs, [str(r["value"]) for r in rs])
            ax[i, j].xaxis.set_minor_formatter(plt.NullFormatter())
            ax[i, j].set_xlabel(titles[a])
        ax[0, j].set_ylabel("time [s]")
        ax[1, j].set_ylabel("binaries")
        ax[0, j].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------ 5. objectives

def part_objectives(say, out: Path, limit: float) -> None:
    say("## 5. Objectives side by side (rescue, fast encoding, one run each)")
    m = load(RESCUE)
    runs = [("effort", dict()), ("robustness", dict(objective="robustness")),
            ("robustness HiGHS", dict(objective="robustness", solver="highs")),
            ("clearance 0.1 m", dict(clearance=0.1))]
    results = {}
    for name, kw in runs:
        t0 = time.perf_counter()
        try:
            plan, failed = Composer(m, time_limit=limit, **kw).plan(), None
        except NoPlanError as e:
            plan, failed = e.partial, e.message
        except MtlcError as e:  # e.g. the monitor rejecting a plan: report, do not hide
            plan, failed = None, f"{type(e).__name__}: {e.message}"
        results[name] = (plan, failed, time.perf_counter() - t0)
        print(f"   {name}: {time.perf_counter() - t0:.1f} s {failed or ''}", flush=True)
    say(f"CBC unless named; time limit {limit:g} s per sub-task and stage; rho = the "
        "sub-task's robustness (formula and obstacles, metres) as the monitor measures it; "
        "(limit): stopped with a plan that is not proven optimal")
    say()
    say("| sub-task | " + " | ".join(f"{n} s | {n} rho" for n, _ in runs) + " |")
    say("|---|" + "---:|---:|" * len(runs))
    rows = []
    names = [(v.name, t.name) for v in m.vehicles for t in v.tasks]
    for vname, tname in names:
        cells, row = [], {"subtask": f"{vname}/{tname}"}
        for n, _ in runs:
            plan = results[n][0]
            sp = next((sp for vp in (plan.vehicles if plan else []) if vp.vehicle.name == vname
                       for sp in vp.subpaths if sp.task.name == tname), None)
            if sp is None:
                cells += ["-", "-"]
                continue
            rho = sp.spec_robustness
            done = sp.result.status.value == "optimal"
            cells += [f"{sp.result.seconds:.2f}" + ("" if done else " (limit)"),
                      "-" if rho is None else f"{rho:.3f}"]
            row[f"{n} s"], row[f"{n} rho"] = round(sp.result.seconds, 3), rho
            row[f"{n} build s"] = round(sp.build_seconds, 3)
            row[f"{n} optimal"] = done
        rows.append(row)
        say(f"| {vname}/{tname} | " + " | ".join(cells) + " |")
    write_csv(out / "objectives.csv", rows)
    for n, _ in runs:
        plan, failed, wall = results[n]
        per = [(r[f"{n} s"], r[f"{n} s"] + r[f"{n} build s"]) for r in rows if f"{n} s" in r]
        spread = ""
        if per:
            solve, built = zip(*per)
            spread = (f"; per sub-task: solving median {statistics.median(solve):.2f} s, "
                      f"max {max(solve):.2f} s, {sum(t < 1 for t in solve)} of {len(per)} "
                      f"under 1 s; with the MILP builds {sum(t < 1 for t in built)} of "
                      f"{len(per)} under 1 s")
        say(f"- {n}: {wall:.1f} s" + spread + (f"; stopped: {failed}" if failed else ""))
    say()


# Deadline variants of the rescue's crossings: the robustness search where the optimum lies
# below the bound r̄ (the rescue itself has two such crossings, FH1 and GH2, both at 10 s)
DEADLINES = [("FH1/GH2", ("H1", "H2"), (8, 9, 11, 12)), ("CF/DG", ("F ", "G "), (6, 7, 8))]


def part_deadlines(say, out: Path, limit: float) -> None:
    say("## 6. Robustness with other deadlines (rescue crossings, CBC, one run each)")
    say(f"The rescue with one pair of crossings' `eventually [0, 10 s]` changed; time limit "
        f"{limit:g} s per sub-task and stage; times are the solver's per sub-task (the "
        "search, settling, least effort)")
    say()
    say("| variant | sub-task | s | rho | optimal |")
    say("|---|---|---:|---:|---|")
    text = RESCUE.read_text()
    rows = []
    for pair, goals, deadlines in DEADLINES:
        names = pair.split("/")
        for d in deadlines:
            changed = text
            for g in goals:
                changed = changed.replace(f"eventually [0, 10 s] in {g}", f"eventually [0, {d} s] in {g}")
            variant = f"{pair} within {d} s"
            try:
                plan = Composer(load_text(changed, "rescue.mtl"), objective="robustness",
                                time_limit=limit).plan()
            except MtlcError as e:
                say(f"| {variant} | - | - | - | {type(e).__name__}: {e.message} |")
                continue
            for vp in plan.vehicles:
                for sp in vp.subpaths:
                    if sp.task.name not in names:
                        continue
                    done = sp.result.status.value == "optimal"
                    rows.append({"variant": variant, "subtask": f"{vp.vehicle.name}/{sp.task.name}",
                                 "s": round(sp.result.seconds, 3),
                                 "build s": round(sp.build_seconds, 3),
                                 "rho": sp.spec_robustness, "optimal": done})
                    say(f"| {variant} | {vp.vehicle.name}/{sp.task.name} | "
                        f"{sp.result.seconds:.2f} | {sp.spec_robustness:.3f} | "
                        f"{'yes' if done else 'no'} |")
    write_csv(out / "deadlines.csv", rows)
    say()
    if rows:
        times = [r["s"] for r in rows]
        say(f"- {len(rows)} sub-tasks: median {statistics.median(times):.2f} s, max "
            f"{max(times):.2f} s, {sum(t < 1 for t in times)} under 1 s, "
            f"{sum(r['optimal'] for r in rows)} proven optimal")
    say()


# ------------------------------------------------------------------ loose deadlines

def loose_rescue(k: float) -> str:
    """The rescue's text with every `eventually [0, T]` and q2's wait times ``k``."""
    import re

    text = re.sub(r"eventually \[0, (\d+(?:\.\d+)?) s\]",
                  lambda mo: f"eventually [0, {float(mo.group(1)) * k:g} s]", RESCUE.read_text())
    # the wait is a deadline too: an effort-optimal q1 takes all of CF's longer window, and
    # at k = 3 leaves C after q2's 8 s are up (a verdict mtlc reports, rightly)
    return re.sub(r"horizon (\d+(?:\.\d+)?) s\b",
                  lambda mo: f"horizon {float(mo.group(1)) * k:g} s", text)


def part_loose(say, out: Path, factors, limit: float) -> None:
    say("## Loose deadlines (the rescue with every deadline times k, one run each)")
    say(f"Every `eventually [0, T]` and q2's wait (`horizon 8 s`, the bound of its `until`) times "
        f"k; {limit:g} s limit per MILP; the plan's wall seconds; the slowest sub-task. "
        "`cbc`: the mission's own solver; `race`: the default where a mission names none")
    say()
    say("| solver | k | wall s | slowest sub-task | its s | binaries | all proven | cost |")
    say("|---|---:|---:|---|---:|---:|---|---:|")
    rows, bases = [], {}
    for solver in ("cbc", "race"):
        for k in factors:
            changed = loose_rescue(k)
            t0 = time.perf_counter()
            try:
                plan = Composer(load_text(changed, "rescue.mtl"), solver=solver,
                                time_limit=limit).plan()
            except MtlcError as e:
                say(f"| {solver} | {k} | {time.perf_counter() - t0:.1f} | {type(e).__name__}: "
                    f"{e.message.splitlines()[0]} | | | | |")
                rows.append({"solver": solver, "k": k,
                             "wall_s": round(time.perf_counter() - t0, 2), "slowest": "",
                             "slowest_s": None, "binaries": None, "proven": False,
                             "cost": None, "error": e.message.splitlines()[0]})
                continue
            wall = time.perf_counter() - t0
            subs = [(vp.vehicle.name, sp) for vp in plan.vehicles for sp in vp.subpaths]
            name, slow = max(subs, key=lambda x: x[1].result.seconds)
            proven = all(sp.result.status.value == "optimal" for _, sp in subs)
            total = sum(sp.result.objective for _, sp in subs)
            if k == 1:
                bases[solver] = wall
            rows.append({"solver": solver, "k": k, "wall_s": round(wall, 2),
                         "slowest": f"{name}/{slow.task.name}",
                         "slowest_s": round(slow.result.seconds, 2),
                         "binaries": sum(sp.binaries for _, sp in subs), "proven": proven,
                         "cost": total, "error": ""})
            say(f"| {solver} | {k} | {wall:.1f} | {name}/{slow.task.name} | "
                f"{slow.result.seconds:.2f} | {sum(sp.binaries for _, sp in subs)} | "
                f"{'yes' if proven else 'no'} | {total:.4g} |")
    write_csv(out / "loose.csv", rows)
    say()
    for solver, base in bases.items():
        worst = max((r["wall_s"] for r in rows if r["solver"] == solver and not r["error"]),
                    default=base)
        say(f"- {solver}: slowest k against k = 1: {worst / base:.1f}x "
            "(issue 19's target: <= 2x at k = 3)")
    say()


# ------------------------------------------------------------------ fleets that interact

def part_fleets(say, out: Path, sizes, deadline: float, limit: float) -> None:
    from mtlc.solver import default_solver

    solvers = list(dict.fromkeys(["cbc", default_solver()]))  # the generated file's, the default
    say("## Fleets that interact (benchmarks/generate.py `crossing`, one run each)")
    say(f"k quadrotors cross one wall by two exclusive windows from both sides, each within "
        f"{deadline:g} s, min separation 0.5 m; {limit:g} s limit per MILP; wall seconds of "
        f"each sub-task's search (builds included), under {' and '.join(solvers)} "
        "(the generated file says `solver cbc`; the default a mission without one gets)")
    say()
    say("| vehicles | solver | sub-task | steps | binaries | s | status | answered by | cost |")
    say("|---:|---|---|---:|---:|---:|---|---|---:|")
    rows = []
    for k in sizes:
        for name in solvers:
            m = load_text(crossing(k, deadline), f"crossing_{k}.mtl")
            t0 = time.perf_counter()
            try:
                plan = Composer(m, solver=name, time_limit=limit).plan()
            except MtlcError as e:
                say(f"| {k} | {name} | - | - | - | {time.perf_counter() - t0:.1f} | "
                    f"{type(e).__name__}: {e.message} | - | - |")
                continue
            wall = time.perf_counter() - t0
            for vp in plan.vehicles:
                for sp in vp.subpaths:
                    if not sp.task.name.startswith("cross"):
                        continue
                    r = sp.result
                    rows.append({"vehicles": k, "solver": name,
                                 "subtask": f"{vp.vehicle.name}/{sp.task.name}",
                                 "steps": sp.task.horizon, "binaries": sp.binaries,
                                 "s": round(r.seconds, 3), "status": r.status.value,
                                 "answered_by": r.solver, "cost": r.objective})
                    say(f"| {k} | {name} | {vp.vehicle.name}/{sp.task.name} | "
                        f"{sp.task.horizon} | {sp.binaries} | {r.seconds:.2f} | "
                        f"{r.status.value} | {r.solver} | {r.objective:.4g} |")
            proven = all(sp.result.status.value == "optimal" for vp in plan.vehicles
                         for sp in vp.subpaths)
            say(f"| {k} | {name} | **mission** | | | {wall:.1f} | "
                f"{'all proven' if proven else 'unproven'} | | "
                f"{sum(sp.result.objective for vp in plan.vehicles for sp in vp.subpaths):.4g} |")
    write_csv(out / "fleets.csv", rows)
    say()


UNDESIGNED = ("patrol", "deliver", "watch", "survey", "hall", "bridge", "aisle", "inspect",
              "gate", "fetch", "response", "ring", "trio", "inventory", "relay", "corridor",
              "spray", "crossroads", "permit", "medic")


def part_undesigned(say, out: Path, limit: float) -> None:
    """The missions of UNDESIGNED, written as a new user would write them, with the default
    solver: as mtlc plans them, and with regions on demand, the tour's legs and detours
    turned off (docs/composition.md), interleaved, one run each."""
    import dataclasses

    from mtlc.config import SEARCH
    from mtlc.solver import default_solver

    say(f"## Missions nobody tuned for (missions/{', '.join(UNDESIGNED)}; default solver, "
        "one run each)")
    say(f"{limit:g} s limit per sub-task. *off*: regions on demand, a tour's legs and "
        "detours turned off (`regions_on_demand=False, tour_share=0, detour_steps=0`), as "
        "mtlc planned before session 14.")
    say()
    say("| mission | search | wall s | sub-tasks | unproven | binaries | cost | slowest |")
    say("|---|---|---:|---:|---:|---:|---:|---|")
    rows = []
    for name in UNDESIGNED:
        m = load(ROOT / "missions" / f"{name}.mtl")
        solver = m.settings.solver or default_solver()
        for label, config in (("mtlc", None), ("off", dataclasses.replace(
                SEARCH[solver], regions_on_demand=False, tour_share=0.0, detour_steps=0))):
            t0 = time.perf_counter()
            try:
                plan = Composer(m, solver=solver, time_limit=limit, config=config).plan()
            except MtlcError as e:
                wall = time.perf_counter() - t0
                say(f"| {name} | {label} | {wall:.1f} | - | - | - | {type(e).__name__}: "
                    f"{e.message} | - |")
                rows.append({"mission": name, "search": label, "s": round(wall, 2),
                             "unproven": None, "cost": None, "error": e.message})
                continue
            wall = time.perf_counter() - t0
            subs = [sp for vp in plan.vehicles for sp in vp.subpaths]
            slow = max(subs, key=lambda sp: sp.result.seconds)
            unproven = sum(sp.result.status.value != "optimal" for sp in subs)
            cost = sum(sp.result.objective for sp in subs)
            say(f"| {name} | {label} | {wall:.1f} | {len(subs)} | {unproven} | "
                f"{sum(sp.binaries for sp in subs)} | {cost:.5g} | {slow.task.name} "
                f"{slow.result.seconds:.1f} s |")
            rows.append({"mission": name, "search": label, "s": round(wall, 2),
                         "unproven": unproven, "cost": cost, "error": None})
    write_csv(out / "undesigned.csv", rows)
    say()


# A reach with nothing in the way, its window growing: what the eventually's relaxation
# costs with and without the witness cuts and start (docs/encoding.md, rule 8)
REACH = {
    "double integrator": ("workspace [0, 10] x [0, 8]\ntimestep 0.5 s\n"
                          "region goal = box [4.6, 5.4] x [3, 4]\n"
                          "model bot = double_integrator { max_accel 0.5 m/s^2  max_speed 1 m/s }\n"
                          "vehicle r : bot { start (9, 1)  task go : move { "
                          "eventually [0, W s] in goal } }\n"),
    "quadrotor": ("workspace [0, 12] x [0, 8] x [0, 3]\ntimestep 5 Hz\n"
                  "region goal = box [9, 10] x [5, 6] x [1, 2]\n"
                  "model quad = quadrotor { mode steer { max_speed 1 m/s } }\n"
                  "vehicle q : quad { start (1.5, 1.5, 1.5)  velocity (0, 0, 0)\n"
                  "  task go : steer { eventually [0, W s] in goal } }\n"),
}


def part_witness(say, out: Path, windows, limit: float) -> None:
    """One sub-task `eventually [0, W] in goal` with no obstacle, HiGHS, W growing: with
    the witness cuts and start, and without (mtlc.witness.CUTS), interleaved, one run each."""
    from mtlc import witness

    say("## A reach against its window, with and without the witness cuts (HiGHS, one run each)")
    say(f"{limit:g} s limit; seconds of the sub-task's search, builds included; the ratio is "
        "without / with.")
    say()
    say("| vehicle | window s | binaries | with s | without s | ratio | cost with | cost without |")
    say("|---|---:|---:|---:|---:|---:|---:|---:|")
    rows = []
    for name, text in REACH.items():
        for w in windows:
            got = {}
            for on in (True, False):
                witness.CUTS = on
                m = load_text(text.replace("W s", f"{w} s"), "reach.mtl")
                t0 = time.perf_counter()
                sp = Composer(m, solver="highs", time_limit=limit,
                              pipeline=False).plan().vehicles[0].subpaths[0]
                got[on] = (time.perf_counter() - t0, sp)
            witness.CUTS = True
            (t_on, on), (t_off, off) = got[True], got[False]
            say(f"| {name} | {w} | {on.binaries} | {t_on:.2f} | {t_off:.2f} | "
                f"{t_off / t_on:.1f} | {on.result.objective:.4g} | {off.result.objective:.4g} |")
            rows.append({"vehicle": name, "window_s": w, "binaries": on.binaries,
                         "with_s": round(t_on, 3), "without_s": round(t_off, 3),
                         "with_status": on.result.status.value,
                         "without_status": off.result.status.value})
    write_csv(out / "witness.csv", rows)
    say()


def part_passage(say, out: Path, factors, limit: float) -> None:
    """The rescue with every deadline times k under CBC, with and without the first-passage
    narrowing (mtlc.passage.CUTS), interleaved, one run each: the crossings' seconds."""
    from mtlc import passage

    crossings = ("CF", "FH1", "DG", "GH2")
    say("## Loose crossings with and without the first-passage narrowing (CBC, one run each)")
    say(f"The rescue with every deadline times k (as in the loose part), {limit:g} s limit per "
        "MILP; each crossing's seconds (its sweeps included), `*` = stopped unproven; the "
        "plan's wall seconds.")
    say()
    say("| k | narrowing | " + " | ".join(crossings) + " | wall s | cost |")
    say("|---:|---|" + "---:|" * len(crossings) + "---:|---:|")
    rows = []
    for k in factors:
        for on in (True, False):
            passage.CUTS = on
            t0 = time.perf_counter()
            try:
                plan = Composer(load_text(loose_rescue(k), "rescue.mtl"), solver="cbc",
                                time_limit=limit).plan()
            except MtlcError as e:
                say(f"| {k} | {'on' if on else 'off'} | {e.message.splitlines()[0]} |")
                continue
            finally:
                passage.CUTS = True
            wall = time.perf_counter() - t0
            subs = {sp.task.name: sp for vp in plan.vehicles for sp in vp.subpaths}
            cells = [f"{subs[c].result.seconds:.2f}"
                     + ("" if subs[c].result.status.value == "optimal" else "*")
                     for c in crossings]
            total = sum(sp.result.objective for sp in subs.values())
            say(f"| {k} | {'on' if on else 'off'} | " + " | ".join(cells)
                + f" | {wall:.1f} | {total:.4g} |")
            rows.append({"k": k, "narrowing": on, "wall_s": round(wall, 2), "cost": total,
                         **{f"{c}_s": round(subs[c].result.seconds, 2) for c in crossings},
                         **{f"{c}_optimal": subs[c].result.status.value == "optimal"
                            for c in crossings}})
    write_csv(out / "passage.csv", rows)
    say()


# ------------------------------------------------------------------ 4. memory

STLPY = ROOT / "missions" / "stlpy"
# stlpy's own optimum (pure robustness, its MILP solved to proven optimality) and its MILP's
# median solve seconds on this machine class as measured when issue 16 was filed (120 s
# limit; ">": stopped there): std + CBC, SOS1 + CBC, std + HiGHS, SOS1 + HiGHS, Gurobi on
# the HiGHS-presolved model. Not re-measured here: stlpy's encodings need gurobipy or Drake.
STLPY_PEERS = {
    "reach_avoid": (0.5, "0.06", "0.07", "0.01", "0.09", "0.00"),
    "either_or": (0.5, ">120", "1.80", "6.6", "0.40", "0.07"),
    "narrow_passage": (0.4, "56", "1.55", "0.60", "0.63", "0.03"),
    "random_multitarget": (0.5, ">120", "37.5", ">120", "6.8", "0.31"),
    "door_puzzle": (0.4, ">120 none", ">120 none", "6.9-39", "23.5", "0.79"),
    "stepping_stones": (0.052717, ">120", ">120 none", "1.8", "91", "0.08"),
}
PEER_SOLVERS = ("cbc", "highs", "scip", "race")
_HIGHS_MPS = """
import sys, time, highspy
h = highspy.Highs(); h.setOptionValue("output_flag", False)
h.setOptionValue("time_limit", float(sys.argv[2])); h.setOptionValue("threads", 1)
h.readModel(sys.argv[1])
t = time.perf_counter(); h.run(); dt = time.perf_counter() - t
ok = h.getModelStatus() == highspy.HighsModelStatus.kOptimal
print("RESULT", dt, ok, h.getInfo().objective_function_value if h.getInfo().primal_solution_status else "nan")
"""


def _stlpy_models(peer_python: str | None, tmp: Path) -> dict:
    """stlpy's own MILPs as MPS files (benchmarks/stlpy_peer.py, run by a Python with
    stlpy and gurobipy), or {} when there is none."""
    if not peer_python:
        return {}
    r = subprocess.run([peer_python, str(ROOT / "benchmarks" / "stlpy_peer.py"), str(tmp)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(f"   stlpy's models not written: {r.stderr.strip().splitlines()[-1:]}", flush=True)
        return {}
    return {p.stem: p for p in tmp.glob("*.mps")}


def _solve_mps(path: Path, solver: str, limit: float):
    """(wall seconds, proven optimal, objective) of an MPS file under CBC (PuLP's bundled
    binary) or HiGHS (one thread, like CBC), each in a process of its own."""
    if solver == "highs":
        out = subprocess.run([sys.executable, "-c", _HIGHS_MPS, str(path), str(limit)],
                             capture_output=True, text=True).stdout  # after HiGHS's banner
        dt, ok, obj = out.split("RESULT")[-1].split()
        return float(dt), ok == "True", float(obj)
    import pulp
    t0 = time.perf_counter()
    r = subprocess.run([pulp.PULP_CBC_CMD().path, str(path), "-sec", str(limit), "-solve"],
                       capture_output=True, text=True)
    dt = time.perf_counter() - t0
    lines = r.stdout.splitlines()
    ok = any(ln.startswith("Result - Optimal solution found") for ln in lines)
    obj = next((float(ln.split(":")[1]) for ln in lines if ln.startswith("Objective value:")),
               float("nan"))
    return dt, ok, obj


def _peer_cell(runs) -> str:
    t = median([r[0] for r in runs])
    if not all(r[1] for r in runs):
        found = any(r[2] == r[2] for r in runs)  # not nan: a plan was found
        return f">{t:.0f}" + ("" if found else " none")
    return f"{t:.2f}"


def _peer_run(path: Path, solver: str, objective: str, limit: float):
    """(seconds building + solving, status, rho, cost, binaries, who answered), from
    `mtlc solve` in a process of its own, as a user runs it: in this one, after the other
    columns' solves, a HiGHS entrant would come from the race's fork server (its start and
    the problem's pickling counted) and SCIP and HiGHS would have warmed up. The seconds
    are the plan's own (the JSON's `wall_seconds`), not the interpreter's start, except
    for a run that ends with no plan (the process's)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        r = subprocess.run([sys.executable, "-m", "mtlc.cli", "solve", str(path), "-q",
                            "--solver", solver, "--objective", objective,
                            "--time-limit", f"{limit:g}", "--json", str(out)],
                           capture_output=True, text=True)
        if not out.exists():
            raise RuntimeError(f"mtlc solve {path.name} --solver {solver} failed: "
                               f"{(r.stderr or r.stdout).strip()[-300:]}")
        doc = json.loads(out.read_text())
    if doc["status"] != "solved":  # (no plan: the process's seconds, its start included)
        return time.perf_counter() - t0, "no plan", None, None, None, doc.get("error")
    (sp,) = doc["vehicles"][0]["subtasks"]
    return (doc["wall_seconds"], sp["status"], sp["spec_robustness"], sp["objective"],
            sp["binaries"], sp["solver"])


def part_peers(say, out: Path, repeats: int, limit: float, peer_python: str | None) -> None:
    say("## 7. stlpy's six benchmarks (missions/stlpy/), against stlpy's own MILP")
    say(f"mtlc's wall seconds for the sub-task's search (MILP builds included), each run "
        "`mtlc solve` in a process of its own as a user runs it (the plan's own seconds, "
        f"not the interpreter's start), median of {repeats} interleaved runs, {limit:g} s "
        "limit per MILP; rho as the monitor measures it; `*` = not proven optimal.")
    with tempfile.TemporaryDirectory() as tmp:
        models = _stlpy_models(peer_python, Path(tmp))
        own = {}
        for name, path in sorted(models.items()):
            own[name] = {sv: [_solve_mps(path, sv, limit) for _ in range(repeats)]
                         for sv in ("cbc", "highs")}
            print(f"   stlpy {name}: " + ", ".join(f"{sv} {_peer_cell(r)}"
                                                    for sv, r in own[name].items()), flush=True)
    if own:
        say("stlpy columns: stlpy 0.3.0's own MILP (its standard encoding, built by "
            "benchmarks/stlpy_peer.py through gurobipy and written as MPS), solved here by "
            f"CBC and by HiGHS (one thread), median of {repeats}, {limit:g} s limit "
            "(`>`: stopped there, `none`: without a plan). SOS1 and Gurobi: as measured when "
            "issue 16 was filed (they need Drake and a full Gurobi licence).")
        for name, runs in own.items():
            old = STLPY_PEERS[name]
            STLPY_PEERS[name] = (old[0], _peer_cell(runs["cbc"]), old[2],
                                 _peer_cell(runs["highs"]), old[4], old[5])
    else:
        say("stlpy columns: its MILP's solve times as measured when issue 16 was filed "
            "(stlpy and gurobipy not available to this run: `--peer-python`).")
    say()
    rows = []
    for objective in ("robustness", "effort"):
        say(f"### objective {objective}")
        say()
        peers = objective == "robustness"  # stlpy's times are of its robustness objective
        say("| scenario | binaries | " + " | ".join(f"{s} s" for s in PEER_SOLVERS)
            + " | race answered by | "
            + ("rho | stlpy rho | stlpy std+CBC | SOS1+CBC | std+HiGHS | SOS1+HiGHS | "
               "Gurobi |" if peers else "cost |"))
        say("|---|---:|" + "---:|" * len(PEER_SOLVERS) + "---|"
            + ("---:|" * 7 if peers else "---:|"))
        for path in sorted(STLPY.glob("*.mtl")):
            runs = {s: [] for s in PEER_SOLVERS}
            for _ in range(repeats):
                for s in PEER_SOLVERS:
                    runs[s].append(_peer_run(path, s, objective, limit))
            cells, row = [], {"scenario": path.stem, "objective": objective}
            for s in PEER_SOLVERS:
                t = median([r[0] for r in runs[s]])
                proven = all(r[1] == "optimal" for r in runs[s])
                cells.append(f"{t:.2f}" + ("" if proven else "*"))
                row[f"{s} s"], row[f"{s} proven"] = round(t, 3), proven
            last = runs["race"][-1]
            rho = last[2]
            peer = STLPY_PEERS.get(path.stem, (None,) + ("-",) * 5)
            row.update(binaries=last[4], rho=rho, cost=last[3], answered=last[5])
            rows.append(row)
            who = ", ".join(sorted({r[5] or "-" for r in runs["race"]}))
            if peers:
                say(f"| {path.stem} | {last[4]} | " + " | ".join(cells) + f" | {who} | "
                    + ("-" if rho is None else f"{rho:.6f}") + f" | {peer[0]} | "
                    + " | ".join(peer[1:]) + " |")
            else:
                say(f"| {path.stem} | {last[4]} | " + " | ".join(cells) + f" | {who} | "
                    + ("-" if last[3] is None else f"{last[3]:.4f}") + " |")
        say()
    write_csv(out / "peers.csv", rows)
    say("### the rescue, CBC alone against the race (end to end, interleaved)")
    times = {"cbc": [], "race": []}
    for _ in range(repeats):
        for s in times:
            times[s].append(end_to_end(RESCUE, ("--solver", s))[0])
    say()
    say(f"- `mtlc solve missions/rescue.mtl`: CBC {median(times['cbc']):.2f} s, race "
        f"{median(times['race']):.2f} s (ratio {median(times['race']) / median(times['cbc']):.2f})")
    say()


EXPORT_FORMATS = "qgc,wpl,setpoints,crazyswarm,rosbag,geojson"
EXPORT_ORIGIN = "47.397742,8.545594,488"


def _mtlc(*args) -> tuple[float, int]:
    exe = Path(sys.executable).parent / "mtlc"
    t0 = time.perf_counter()
    code = subprocess.run([str(exe), *args], stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL).returncode
    return time.perf_counter() - t0, code


def part_export(say, out: Path, repeats: int) -> None:
    import json

    from mtlc.export import Options, write_plan
    from mtlc.geo import parse_origin

    say("## 8. Export to flight stacks (issue 18): the rescue in every plan format")
    say(f"`mtlc export missions/rescue.mtl --format {EXPORT_FORMATS} --origin {EXPORT_ORIGIN} "
        f"-o DIR`, end to end (solve, verify, six formats), median of {repeats}; target 10 s.")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        full, from_json = [], []
        code = _mtlc("solve", str(RESCUE), "-q", "--json", str(tmp / "r.json"))[1]
        for i in range(repeats):
            t, c = _mtlc("export", str(RESCUE), "--format", EXPORT_FORMATS, "--origin",
                         EXPORT_ORIGIN, "-o", str(tmp / f"a{i}"))
            full.append(t); code = code or c
            t, c = _mtlc("export", str(tmp / "r.json"), "--format", EXPORT_FORMATS, "--origin",
                         EXPORT_ORIGIN, "-o", str(tmp / f"b{i}"))
            from_json.append(t); code = code or c
        files = sorted(p.name for p in (tmp / "a0").iterdir())
        say()
        say(f"- from the mission: {median(full):.2f} s; from a saved result: "
            f"{median(from_json):.2f} s (exit {code}); {len(files)} entries: {', '.join(files)}")
        doc = json.loads((tmp / "r.json").read_text())
        origin = parse_origin(EXPORT_ORIGIN)
        say()
        say("| format | seconds (in process, median) | what |")
        say("|---|---:|---|")
        for name in EXPORT_FORMATS.split(","):
            ts, notes = [], []
            for i in range(repeats):
                d = tmp / f"{name}{i}"
                d.mkdir()
                t0 = time.perf_counter()
                written = write_plan(doc, [name], d, origin, Options())
                ts.append(time.perf_counter() - t0)
                notes = [f"{w.path.name or 'note'}: {w.note}" for w in written if w.note]
            rows.append({"format": name, "seconds": round(median(ts), 3), "notes": "; ".join(notes)})
            say(f"| {name} | {median(ts):.3f} | {'; '.join(notes)} |")
        rows.append({"format": "end to end (.mtl)", "seconds": round(median(full), 3), "notes": ""})
        rows.append({"format": "end to end (.json)", "seconds": round(median(from_json), 3), "notes": ""})
    write_csv(out / "export.csv", rows)
    say()


def part_simulate(say, out: Path, repeats: int) -> None:
    import json

    from mtlc.clearance import auto_clearance
    from mtlc.compose import plan_mission
    from mtlc.simulate import Disturbances, simulate

    say("## 9. The rescue flown on the nonlinear model (issue 17)")
    say("`mtlc simulate`: Newton-Euler body on SO(3), SE(3) tracking, RK4 at 200 Hz; wall "
        f"seconds in process, median of {repeats}; errors in metres (2-norm).")
    say()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "r.json"
        _mtlc("solve", str(RESCUE), "-q", "--json", str(path))
        doc = json.loads(path.read_text())
        say("| disturbance | seconds | q1 max / rms error | q2 max / rms error | max tilt ° | "
            "sub-tasks holding when flown | covered |")
        say("|---|---:|---|---|---:|---:|---:|")
        for name, dist in (("none", Disturbances()), ("wind 2 m/s (x)", Disturbances(wind=(2, 0, 0))),
                           ("wind 2 m/s + gusts 0.5 m/s", Disturbances(wind=(2, 0, 0), gust=0.5)),
                           ("mass +20 %", Disturbances(mass_error=20.0))):
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                sim = simulate(doc, dist)
                times.append(time.perf_counter() - t0)
            vs = sim["vehicles"]
            subs = [st for v in vs for st in v["subtasks"]]
            cells = [f"{v['max_error']:.4f} / {v['rms_error']:.4f}" for v in vs]
            say(f"| {name} | {median(times):.2f} | {cells[0]} | {cells[1]} | "
                f"{max(v['max_tilt_deg'] for v in vs):.1f} | "
                f"{sum(st['verified'] for st in subs)}/{len(subs)} | "
                f"{sum(st['covered'] for st in subs)}/{len(subs)} |")
            rows.append({"case": name, "seconds": round(median(times), 3),
                         **{f"{v['name']}_max_error": round(v["max_error"], 5) for v in vs},
                         "holding": sum(st["verified"] for st in subs),
                         "covered": sum(st["covered"] for st in subs)})
        failing = [f"{v['name']}/{st['name']} {st['robustness']:+.4f}" for v in
                   simulate(doc)["vehicles"] for st in v["subtasks"] if not st["verified"]]
        say()
        say("Effort-optimal plan, no disturbance, failing on the flown path (rho): "
            + (", ".join(failing) or "none"))
        m = load(RESCUE)
        for name, dist in (("none", Disturbances()), ("wind 2 m/s", Disturbances(wind=(2, 0, 0)))):
            t0 = time.perf_counter()
            res = auto_clearance(m, dist, {})
            wall = time.perf_counter() - t0
            last = res.rounds[-1].clearances
            span = (f"{min(last.values()):.4f}-{max(last.values()):.4f} m" if last else "-")
            say(f"- `--clearance auto`, {name}: {len(res.rounds)} rounds, {wall:.1f} s, "
                f"covered {res.covered}, clearances {span}"
                + (f" ({res.failure})" if res.failure else ""))
            rows.append({"case": f"clearance auto, {name}", "seconds": round(wall, 2),
                         "holding": None, "covered": res.covered})
        t0 = time.perf_counter()
        plan_mission(m)
        say(f"- for scale: one plan of the rescue in process: {time.perf_counter() - t0:.1f} s")
    write_csv(out / "simulate.csv", rows)
    say()


def part_memory(say, out: Path, largest: int) -> None:
    say("## 4. Memory: peak RSS of `mtlc solve` (largest process: mtlc or a solver child)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / f"rescue_{largest}v.mtl"
        big.write_text(generated(vehicles=largest))
        cases = [("rescue", RESCUE, ()),
                 ("rescue --monolithic (30 s limit)", RESCUE, ("--monolithic", "--time-limit", "30")),
                 (f"generated, {largest} vehicles", big, ())]
        for name, path, extra in cases:
            wall, code, rss = end_to_end(path, extra)
            rows.append({"case": name, "peak_rss_mb": round(rss / 1024, 1),
                         "wall_s": round(wall, 2), "exit": code})
            say(f"- {name}: {rss / 1024:.0f} MB peak, {wall:.1f} s, exit {code}")
    write_csv(out / "memory.csv", rows)
    say("target: rescue <= 250 MB")
    say()


def _default_peer_python() -> str | None:
    import importlib.util
    ok = all(importlib.util.find_spec(m) for m in ("stlpy", "gurobipy"))
    return sys.executable if ok else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--parts",
                    default="subtasks,monolithic,scaling,objectives,memory,deadlines,peers,export,"
                            "simulate,loose,fleets,undesigned,witness,passage")
    ap.add_argument("--quick", action="store_true", help="one repeat, short limits")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--peer-python", default=_default_peer_python(),
                    help="a Python with stlpy==0.3.0 and gurobipy, to build stlpy's own MILPs")
    args = ap.parse_args()
    quick = args.quick
    reps = 1 if quick else args.repeats
    args.out.mkdir(parents=True, exist_ok=True)
    say = Report()
    (args.out / "machine.txt").write_text(machine())
    runs = {
        "subtasks": lambda: part_subtasks(say, args.out, reps, 1, 10.0 if quick else 30.0),
        "monolithic": lambda: part_monolithic(say, args.out, reps, 60.0 if quick else 600.0),
        "scaling": lambda: part_scaling(say, args.out, 20.0 if quick else 60.0,
                                        [1, 2] if quick else [1, 2, 4, 8],
                                        [10, 20] if quick else [10, 20, 30, 50, 80],
                                        [0, 2] if quick else [0, 2, 4, 8]),
        "objectives": lambda: part_objectives(say, args.out, 20.0 if quick else 60.0),
        "memory": lambda: part_memory(say, args.out, 2 if quick else 8),
        "deadlines": lambda: part_deadlines(say, args.out, 20.0 if quick else 60.0),
        # 30 s per MILP: at 120 s the unproven cells alone take over two hours
        "peers": lambda: part_peers(say, args.out, reps, 30.0,
                                    args.peer_python),
        "export": lambda: part_export(say, args.out, reps),
        "simulate": lambda: part_simulate(say, args.out, reps),
        "loose": lambda: part_loose(say, args.out, [1, 2] if quick else [1, 2, 3],
                                    20.0 if quick else 60.0),
        "fleets": lambda: part_fleets(say, args.out, [2] if quick else [2, 4], 25.0,
                                      20.0 if quick else 60.0),
        "undesigned": lambda: part_undesigned(say, args.out, 20.0 if quick else 60.0),
        "passage": lambda: part_passage(say, args.out, [1, 2] if quick else [1, 2, 3],
                                        20.0 if quick else 60.0),
        "witness": lambda: part_witness(say, args.out, [10, 20] if quick else [10, 20, 30, 60],
                                        20.0 if quick else 60.0),
    }
    unknown = set(args.parts.split(",")) - set(runs)
    if unknown:
        ap.error(f"unknown part(s) {', '.join(sorted(unknown))}; choose from {', '.join(runs)}")
    for name in args.parts.split(","):
        t0 = time.perf_counter()
        runs[name]()
        say(f"_(part measured {time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - t0:.0f} s)_")
        say()
        (args.out / f"part_{name}.md").write_text("\n".join(say.take()) + "\n")
    # summary.md: every part measured so far, in order (a part can be re-run on its own)
    head = [f"# mtlc benchmark ({'--quick' if quick else 'full'})", "", "```",
            *machine().strip().splitlines(), "```", "",
            "Command: `.venv/bin/python benchmarks/run.py`; discussion: docs/performance.md.", ""]
    body = [(args.out / f"part_{n}.md").read_text() for n in runs
            if (args.out / f"part_{n}.md").exists()]
    (args.out / "summary.md").write_text("\n".join(head) + "\n" + "\n".join(body))


if __name__ == "__main__":
    main()
