"""stlpy's own MILP for its six benchmarks, written as MPS files to solve with open solvers.

stlpy 0.3.0 builds its standard mixed-integer encoding (``GurobiMICPSolver``: big-M of
1000, one binary per predicate and step) through gurobipy; this script builds it exactly as
stlpy's examples do (start, state and input bounds of ../shared/peers/stlpy-scenarios.md),
with the pure robustness objective (maximize rho), and writes it out. gurobipy's free
restricted licence builds and writes models of any size; only solving is size-limited, so
the files are then solved by CBC and HiGHS (benchmarks/run.py, part `peers`).

    pip install stlpy==0.3.0 gurobipy && python benchmarks/stlpy_peer.py OUT_DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def write_models(out: Path) -> dict[str, Path]:
    from gurobipy import GRB
    from stlpy.solvers import GurobiMICPSolver
    from stlpy_missions import scenarios

    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for s in scenarios():
        sc = s.stlpy
        spec, sys_ = sc.GetSpecification(), sc.GetSystem()
        x0 = np.array(s.x0, float)
        solver = GurobiMICPSolver(spec, sys_, x0, s.T + 1, M=1000, robustness_cost=True,
                                  presolve=True, verbose=False)
        solver.AddControlBounds(np.array([-0.5, -0.5]), np.array([0.5, 0.5]))
        v = s.speed
        solver.AddStateBounds(np.array([0, 0, -v, -v], float),
                              np.array([*s.position_hi, v, v], float))
        solver.model.setObjective(solver.cost, GRB.MINIMIZE)
        path = out / f"{s.name}.mps"
        solver.model.write(str(path))
        paths[s.name] = path
    return paths


if __name__ == "__main__":
    for name, path in write_models(Path(sys.argv[1] if len(sys.argv) > 1 else "stlpy_mps")).items():
        print(f"wrote {path}")
