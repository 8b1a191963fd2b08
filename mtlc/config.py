"""Every tuning constant of the solvers and the objective searches, named once, with why.

One frozen :class:`SearchConfig` per solver (:data:`SEARCH`). The measurements behind the
values are in docs/performance.md; each field's comment says what it trades. Tests and
benchmarks that need another schedule pass ``dataclasses.replace(SEARCH["cbc"], ...)``.

Budgets (:class:`Budget`) are wall-clock seconds. Where one decides which plan comes out
(the robustness search's rounds and its least-effort stage), the plan therefore depends on
the machine's speed at that moment: a documented choice (docs/composition.md, "Searches"),
since CBC's node counts through PuLP are not a limit one can set per leg reliably.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# CBC option sets ("legs"), tried in order by Solver.solve.
#  effort: cut generation and CBC's heuristics cost more than they give on mtlc's MILPs
#    (the root bound is ~0.1 % of the optimum whatever the cuts); a few strong-branching
#    candidates, trusted after one branch per variable, make the search robust. A second
#    leg with root cuts covers the rest.
#  robustness: the LP bound is often the optimum already, what takes time is a plan that
#    reaches it; the feasibility pump often finds one at the root, but can settle on a
#    poor one, so the second leg is the plain effort search.
#  proof: a plain enumeration (no heuristics, preprocessing or strong branching), which
#    settles the small MILPs of a robustness descent and the least-effort stage.
#  feasibility: whether a MILP has any plan at all (a second opinion on "infeasible", the
#    diagnosis's relaxations; the objective dropped): CBC's defaults without its
#    heuristics, whose preprocessing and cuts prove a conflict with another vehicle's plan
#    infeasible where the plain enumeration runs to its limit (docs/performance.md,
#    session 16).
_EFFORT = ("cuts off", "strong 5", "trust 1", "heur off", "node fewest")
CBC_LEGS = {
    "effort": (_EFFORT, ("cuts root", "strong 5", "trust 1", "heur off", "node fewest")),
    "robustness": (("cuts off", "strong 5", "trust 1", "node fewest"), _EFFORT),
    "proof": (("cuts off", "heur off", "preprocess off", "strong 0", "node fewest"), _EFFORT),
    "feasibility": (("heur off",), _EFFORT),
}


@dataclass(frozen=True)
class SearchConfig:
    """How one solver is driven: its legs and the robustness search's schedule."""

    # --- Solver.solve
    legs: dict = field(default_factory=dict)  # search -> option sets tried in order (CBC)
    first_leg_seconds: float = 10.0  # the first leg's share of a run; the second gets the rest
    second_leg_min_seconds: float = 0.2  # CBC's start alone takes about this long
    gave_up_fraction: float = 0.5  # "not solved" before this share of the limit: an error
    # A cost is proven optimal to this per weighted input and step (N, N*m), absolute
    # (solver.cost_tolerance): docs/encoding.md, "Optimal, to what".
    input_resolution: float = 1e-7
    # --- separation from other vehicles, added as plans break it (Composer.search)
    # --- a crossing's race (mtlc.race.Race.crossing): SCIP relieves HiGHS after this long
    relay_seconds: float = 2.0
    separation_rounds: int = 4  # MILPs with part of it, before one with all of it
    separation_reach: int = 5  # a broken step adds its neighbours this many steps each side
    separation_share: float = 0.5  # of the sub-task's time limit, at most, for those MILPs
    # --- a guess while waiting (Composer.plan_pipelined): at most this long, at a low CPU
    # priority; one not proven within it is not used, so one dropped costs at most this
    # much of a core its vehicle left idle
    guess_seconds: float = 2.0
    # --- regions on demand (Composer.search): an effort MILP is solved first without the
    # obstacles and `always not in R` it keeps out of, each added back when a plan enters
    # it; an obstacle the optimum does not touch then costs no labels at all
    regions_on_demand: bool = True
    # an avoid item left out and then entered comes back at the steps it was entered at,
    # this many steps each side (a plan kept out there would otherwise enter it a step
    # away, a MILP at a time), in at most this many rounds per item left out; once it is
    # kept at every step of its span it is whole again
    avoid_reach: int = 5
    avoid_rounds: int = 3
    # --- a tour's legs (mtlc.legs): at most this share of the sub-task's time limit for the
    # legs' plan its MILP starts from; 0: no legs
    tour_share: float = 0.25
    # --- a detour (mtlc.detour): a sub-task of at least this many steps with box-like
    # obstacles in its straight way, whose search ends with no plan, falls back on a grid
    # path's plan (an inventory drone's 80-step leg round one rack had no plan from SCIP
    # for 17 s); 0: no detours. Shorter windows find a plan sooner than that
    detour_steps: int = 40
    # the grid path's vertical distance counts this many times the horizontal (a climb
    # over a rack costs a quadrotor's effort more than the way round it)
    detour_climb: float = 3.0
    # and keeps this much farther from every obstacle than the MILP's own margins, so that
    # the cells it passes leave the plan room
    detour_clearance: float = 0.1
    # --- where a sub-task hands over (mtlc.deadlines.handoff_boxes): it ends where a later
    # sub-task's deadline or hand-off is within this share less than its mode's most reach,
    # where there is room (else within all of it). The reach is a relaxation (one axis, no
    # formula, no obstacles), and greedy for its own effort a sub-task ends on its box's
    # face: at the exact limit a corridor scan left its 4 s exit a plan 2e-7 m thin, and at
    # 0.05 none, where the exit must also stop at rest by its end
    reach_reserve: float = 0.2
    # --- a crossing's first passage (mtlc.passage): the first solve keeps it to the steps
    # a plan within this share above the least first-passage bound can pass at first
    passage_guess: float = 0.1
    # and within this one where the passage has at least `passage_long` labelled steps:
    # a long window's least bound lies closer to its optimum (the rescue's q1/FH1 with
    # every deadline x1, x2, x3: 24, 74, 124 steps, optimum 6.2 %, 2.9 %, 1.85 % above),
    # and the tighter first solve is the faster proof (x3 under SCIP 5.9 -> 2.6 s); on a
    # short one it misses the optimum and a second solve follows (x1: +0.2-0.4 s)
    passage_guess_long: float = 0.03
    passage_long: int = 60
    # and only where the relaxation's own bound is below this share of every first-passage
    # bound: above it, branch and bound has little of the crossing time left to enumerate,
    # and proves the MILP sooner than a sweep ends (the rescue's q1/CF: root 0.00093, least
    # first-passage bound 0.0016)
    passage_root_share: float = 0.5
    # --- a race (mtlc.race.Race) beside other vehicles' searches, per search: seconds its
    # first entrant runs alone before the others join (absent: all start together). The
    # vehicles hold the cores already, a further solver slows the one the others wait for
    # (even on a core of its own: they share the cache), and on small effort MILPs that
    # one, CBC, is the one that answers (the rescue's crossings)
    hedge_seconds: dict = field(default_factory=dict)
    # --- the robustness search (mtlc.objectives.Robustness)
    round_seconds: float | None = 1.0  # a round's time; None: one round with all the time
    probe_seconds: float = 10.0  # a descent test's time when there are no rounds
    probe_slack: float | None = 1e-4  # the probe asks for rho this close to the bound; None: none
    round_slack: float = 1e-4  # a climb's bound sits this far below the rho found
    bound_reached: float = 1e-6  # a plan this close to the bound on rho is optimal (the
    # monitor agrees with the MILP on rho to 1e-6)
    descent: float = 0.8  # the next test: this far from epsilon up to the ceiling
    descent_tests: int = 8  # at most this many tests the solver runs in a descent
    descent_floor: float = 0.1  # nor any below this fraction of the bound (the bottom is as good)
    held_fraction: float = 0.9  # a test that used this share of its time without an answer is held
    # --- its least-effort stage: a refinement that gets what is left of a sub-task's second
    subtask_seconds: float = 1.0  # the time a robustness sub-task aims at, builds included
    effort_stage_seconds: float = 0.5  # at most this for the least-effort MILP
    effort_stage_min_seconds: float = 0.2  # skipped with less left (a CBC start alone ~0.15 s)
    overrun: float = 0.2  # what a solver runs past its limit (CBC: its start, the model's files)
    robustness_floor: float = 5e-7  # the least-effort plan's rho may be this below the optimum
    # --- settle (Settle): an integer this close to a whole number is one (times a big-M of
    # 10 m, 1e-8 m of slack, far inside the 1e-6 of the monitor's agreement check)
    integral: float = 1e-9


SEARCH = {
    "cbc": SearchConfig(legs=CBC_LEGS),
    # HiGHS's presolve and probing do much of a descent's work: one round after the tests,
    # and longer strides down, since a lower (larger) test costs it little more (stlpy's
    # SteppingStones: 1.4-2.3 -> 1.0 s; CBC, for which it does, keeps 0.8)
    "highs": SearchConfig(round_seconds=None, descent=0.6),
    # SCIP's presolve and restarts, as HiGHS's, are what one long run keeps and rounds
    # would throw away
    "scip": SearchConfig(round_seconds=None, descent=0.6),
    # a race's run ends when either entrant proves its answer; each entrant (mtlc.race)
    # keeps its own solver's legs. Rounds would restart both entrants every second. Beside
    # other vehicles' searches, an effort MILP's HiGHS joins CBC after a second
    "race": SearchConfig(round_seconds=None, descent=0.6, hedge_seconds={"effort": 1.0}),
}


@dataclass
class Budget:
    """Seconds a search may spend (``total`` inf: no limit) and what it has spent."""

    total: float = math.inf
    spent: float = 0.0

    @classmethod
    def of(cls, limit: float | None) -> "Budget":
        return cls(limit if limit else math.inf)

    @property
    def left(self) -> float:
        return self.total - self.spent

    @property
    def exhausted(self) -> bool:
        return self.left <= 0

    def charge(self, seconds: float) -> None:
        self.spent += seconds
