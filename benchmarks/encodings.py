"""Per rescue sub-task: binaries, constraints and solve time under both encodings.

    .venv/bin/python benchmarks/encodings.py [--solver cbc|highs] [--repeat 3]

Each vehicle's sub-tasks are chained with the fast encoding's optimal hand-offs, so both
encodings solve exactly the same sub-problems; times are medians over the repeats.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from mtlc.checker import load  # noqa: E402
from mtlc.compose import Composer, _extend  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("mission", nargs="?", default=str(ROOT / "missions" / "rescue.mtl"))
    ap.add_argument("--solver", default="cbc")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    m = load(args.mission)
    fast = Composer(m, encoding="fast", solver=args.solver)
    paper = Composer(m, encoding="paper", solver=args.solver)
    print(f"# {Path(args.mission).name}, solver {args.solver}, median of {args.repeat}; "
          f"{platform.processor() or platform.machine()}, {time.strftime('%Y-%m-%d')}")
    print(f"{'sub-task':<12} {'fast bin':>8} {'fast cons':>9} {'fast s':>7} "
          f"{'paper bin':>9} {'paper cons':>10} {'paper s':>8} {'ratio':>6}")
    plans = {}
    for v in m.vehicles:
        others = {n: _extend(p, fast.horizon_cap) for n, p in plans.items()}
        x, step, rows = v.x0, 0, [np.asarray(v.x0)[list(v.position)]]
        for i, task in enumerate(v.tasks):
            res = {}
            for name, comp in (("fast", fast), ("paper", paper)):
                times = []
                for _ in range(args.repeat):
                    milp = comp.problem(v, i, x, step, others).build()
                    r = comp.solver.solve(milp.prob)
                    times.append(r.seconds)
                res[name] = (milp, r, statistics.median(times))
                if name == "fast":
                    states = np.array([[var.value() for var in row] for row in milp.x])
            (fm, fr, ft), (pm, pr, pt) = res["fast"], res["paper"]
            print(f"{v.name + '/' + task.name:<12} {fm.binaries:>8} {fm.constraints:>9} {ft:>7.2f} "
                  f"{pm.binaries:>9} {pm.constraints:>10} {pt:>8.2f} {pt / ft:>6.1f}"
                  + ("" if abs((fr.objective or 0) - (pr.objective or 0)) < 1e-4 * max(1, abs(fr.objective or 0))
                     else f"   objective differs: {fr.objective} vs {pr.objective} ({pr.status.value})"))
            rows.extend(states[1:, list(v.position)])
            x, step = states[-1], step + task.horizon
        plans[v.name] = np.array(rows)


if __name__ == "__main__":
    main()
