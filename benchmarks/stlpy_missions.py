"""Write stlpy 0.3.0's six MILP benchmark scenarios as mtlc missions (missions/stlpy/).

The regions come from stlpy's own scenario objects, constructed with the parameters of its
``examples/`` scripts (../shared/peers/stlpy-scenarios.md), so the random scenarios'
rectangles are drawn by stlpy itself (``np.random.seed`` then ``np.random.uniform`` in the
constructor). The system is stlpy's ``DoubleIntegrator(2)`` as an mtlc ``linear`` model:
``p+ = p + v, v+ = v + u`` with step 1, the example scripts' state and input bounds, and the
specification written conjunct for conjunct as stlpy builds it. The objective is stlpy's
pure robustness objective (maximize rho).

    pip install stlpy==0.3.0 && python benchmarks/stlpy_missions.py [--out missions/stlpy]

The generated files are committed; this script is how they were made and how to check them.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Scenario:
    name: str
    title: str
    T: int
    x0: tuple
    position_hi: tuple  # the workspace: [0, hi] per axis (stlpy's state bounds on p)
    speed: float
    regions: dict = field(default_factory=dict)  # name -> (xmin, xmax, ymin, ymax)
    formula: str = ""
    comment: str = ""
    stlpy: object = None  # stlpy's own scenario object


def _num(v: float) -> str:
    v = float(v)
    return str(int(v)) if v == int(v) else repr(v)


def _box(b) -> str:
    return f"box [{_num(b[0])}, {_num(b[1])}] x [{_num(b[2])}, {_num(b[3])}]"


def _ands(parts: list[str]) -> str:
    return " and ".join(parts)


def scenarios() -> list[Scenario]:
    from stlpy.benchmarks import (DoorPuzzle, EitherOr, NarrowPassage, RandomMultitarget,
                                  ReachAvoid, SteppingStones)

    out = []
    s = ReachAvoid(goal_bounds=(7, 8, 8, 9), obstacle_bounds=(3, 5, 4, 6), T=10)
    out.append(Scenario(
        "reach_avoid", "ReachAvoid", s.T, (1, 2, 0, 0), (10, 10), 1,
        {"obstacle": s.obstacle_bounds, "goal": s.goal_bounds},
        f"always [0, {s.T} steps] not in obstacle and eventually [0, {s.T} steps] in goal"))

    out[-1].stlpy = s
    s = EitherOr(goal=(7, 8, 8, 9), target_one=(1, 2, 6, 7), target_two=(7, 8, 4.5, 5.5),
                 obstacle=(3, 5, 4, 6), T=20, T_dwell=5)
    d = s.T_dwell
    out.append(Scenario(
        "either_or", "EitherOr", s.T, (2, 2, 0, 0), (10, 10), 1,
        {"goal": s.goal, "target_one": s.target_one, "target_two": s.target_two,
         "obstacle": s.obstacle},
        f"eventually [0, {s.T - d} steps] (always [0, {d} steps] in target_one or always [0, {d} steps] in "
        f"target_two)\n        and always [0, {s.T} steps] not in obstacle and eventually [0, {s.T} steps] "
        "in goal"))

    out[-1].stlpy = s
    s = NarrowPassage(T=25)
    regions = {f"obstacle{i + 1}": b for i, b in enumerate(s.obstacles)}
    regions.update({f"goal{i + 1}": b for i, b in enumerate(s.goals)})
    goals = " or ".join(f"in goal{i + 1}" for i in range(len(s.goals)))
    avoid = _ands([f"not in obstacle{i + 1}" for i in range(len(s.obstacles))])
    out.append(Scenario(
        "narrow_passage", "NarrowPassage", s.T, (3, 3.6, 0, 0), (10, 10), 1, regions,
        f"eventually [0, {s.T} steps] ({goals})\n        and always [0, {s.T} steps] ({avoid})"))

    out[-1].stlpy = s
    s = RandomMultitarget(num_obstacles=1, num_groups=5, targets_per_group=2, T=25, seed=0)
    regions = {f"obstacle{i + 1}": b for i, b in enumerate(s.obstacles)}
    groups = []
    for g, group in enumerate(s.targets):
        names = [f"target{g + 1}_{j + 1}" for j in range(len(group))]
        regions.update(zip(names, group))
        groups.append(f"eventually [0, {s.T} steps] (" + " or ".join(f"in {n}" for n in names) + ")")
    avoid = _ands([f"not in obstacle{i + 1}" for i in range(len(s.obstacles))])
    out.append(Scenario(
        "random_multitarget", "RandomMultitarget", s.T, (5, 2, 0, 0), (10, 10), 1, regions,
        f"always [0, {s.T} steps] ({avoid})\n        and " + "\n        and ".join(groups),
        "num_obstacles=1, num_groups=5, targets_per_group=2, seed=0"))

    out[-1].stlpy = s
    s = DoorPuzzle(T=25, N=2)
    regions = {f"obstacle{i}": getattr(s, f"obs{i}_bounds") for i in range(1, 6)}
    keys = []
    for i in range(1, s.N + 1):
        regions[f"door{i}"] = getattr(s, f"door{i}_bounds")
        regions[f"key{i}"] = getattr(s, f"key{i}_bounds")
        keys.append(f"(not in door{i} until [0, {s.T} steps] in key{i})")
    regions["goal"] = s.goal_bounds
    avoid = _ands([f"not in obstacle{i}" for i in range(1, 6)])
    out.append(Scenario(
        "door_puzzle", "DoorPuzzle", s.T, (6, 1, 0, 0), (15, 10), 2, regions,
        f"always [0, {s.T} steps] ({avoid})\n        and " + "\n        and ".join(keys)
        + f"\n        and eventually [0, {s.T} steps] in goal", "N=2"))

    out[-1].stlpy = s
    s = SteppingStones(num_stones=15, T=15, seed=1)
    regions = {f"stone{i + 1}": b for i, b in enumerate(s.stones)}
    stones = " or ".join(f"in stone{i + 1}" for i in range(len(s.stones)))
    out.append(Scenario(
        "stepping_stones", "SteppingStones", s.T, (2, 1.3, 0, 0), (10, 10), 1, regions,
        f"always [0, {s.T} steps] ({stones})\n        and eventually [0, {s.T} steps] in stone{len(s.stones)}",
        "num_stones=15, seed=1; the target is the last stone"))
    out[-1].stlpy = s
    return out


def mission_text(s: Scenario) -> str:
    lines = [
        f"# stlpy 0.3.0's {s.title} benchmark (Kurtz & Lin), written by benchmarks/stlpy_missions.py",
        f"# from stlpy's own scenario object{f' ({s.comment})' if s.comment else ''}: T = {s.T},",
        "# stlpy's DoubleIntegrator(2) (p+ = p + v, v+ = v + u, step 1) with the example's bounds,",
        "# maximal robustness, judged at the samples as stlpy does (`segments samples`: its",
        "# optima cut obstacle corners between samples; mtlc's default would not).",
        f"mission {s.name}",
        "",
        f"workspace [0, {_num(s.position_hi[0])}] x [0, {_num(s.position_hi[1])}]",
        "timestep 1 s",
        "settings { objective robustness  segments samples }",
        "",
    ]
    width = max(len(n) for n in s.regions)
    lines += [f"region {n.ljust(width)} = {_box(b)}" for n, b in s.regions.items()]
    v = _num(s.speed)
    lines += [
        "",
        "model di = linear {",
        "    A [[1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]]",
        "    B [[0, 0], [0, 0], [1, 0], [0, 1]]",
        "    position (0, 1)",
        "    max_input (0.5, 0.5)",
        f"    min_state (0, 0, -{v}, -{v})",
        f"    max_state ({_num(s.position_hi[0])}, {_num(s.position_hi[1])}, {v}, {v})",
        "}",
        "",
        "vehicle robot : di {",
        f"    state ({', '.join(_num(c) for c in s.x0)})",
        "    task spec : move {",
        f"        {s.formula}",
        "    }",
        "}",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent.parent / "missions" / "stlpy")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for s in scenarios():
        path = args.out / f"{s.name}.mtl"
        path.write_text(mission_text(s))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
