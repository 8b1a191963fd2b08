"""Fly a plan: every quadrotor of a result document in closed loop on the full nonlinear model
(:mod:`mtlc.plant`) under the SE(3) tracking controller (:mod:`mtlc.tracking`), following the
plan's position, velocity and acceleration between its steps (the same sampler the exports
use), then judge the **flown** path with the independent monitor.

A sub-task is *covered* when the margin its plan keeps (the monitor's robustness of its
formula and of every obstacle, on the planned path) is at least the largest tracking error
in it, of this vehicle and of every vehicle its formula names. Robustness is a distance to
faces with unit normals, which a displacement e changes by at most its 2-norm, so a covered
sub-task holds on the flown path at the plan's steps: the 2-norm error is what is compared
(the inf-norm is reported beside it). docs/simulation.md.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mtlc import monitor, plant, tracking
from mtlc.errors import UsageError
from mtlc.export.flight import Flight
from mtlc.model import F, Formula, Op

RATE_HZ = 200.0  # controller and integrator: a flight controller's attitude-loop rate
# The wind pushes with the model's own drag coefficient; a model without drag (the paper's)
# still has an airframe the air pushes on: this much, N per m/s per axis, about a 0.5 kg
# quadrotor's (2 m/s of wind is then 0.2 N, 0.4 m/s^2 on 0.5 kg).
WIND_DRAG = 0.1
GUST_SECONDS = 1.0  # the gusts' correlation time (Ornstein-Uhlenbeck)


@dataclass(frozen=True)
class Disturbances:
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, world frame
    gust: float = 0.0  # m/s, standard deviation of the gusts per axis
    mass_error: float = 0.0  # percent: the plant's mass is the planner's times (1 + this/100)
    noise: float = 0.0  # m, standard deviation of the position the controller measures
    seed: int = 0

    def to_json(self) -> dict:
        return asdict(self) | {"wind": list(self.wind)}


def _attitude(Rm) -> tuple[float, float, float]:
    """Row-major R -> roll, pitch, yaw (ZYX), radians."""
    return (math.atan2(Rm[7], Rm[8]), math.asin(max(-1.0, min(1.0, -Rm[6]))),
            math.atan2(Rm[3], Rm[0]))


def _body(v: dict, floor: float, mass_scale: float = 1.0) -> plant.Body:
    ph = v["physics"]
    big = lambda x: math.inf if x is None else float(x)  # noqa: E731
    return plant.Body(ph["mass"] * mass_scale, [x for row in ph["inertia"] for x in row],
                      ph["gravity"], tuple(ph["drag"]), ph["min_thrust"], big(ph["max_thrust"]),
                      tuple(big(t) for t in ph["max_torque"]), floor)


@dataclass
class Flown:
    """One vehicle's simulated flight at the simulation's rate."""

    t: np.ndarray  # (n,)
    p: np.ndarray  # (n, 3)
    v: np.ndarray
    attitude: np.ndarray  # (n, 3) roll, pitch, yaw
    thrust: np.ndarray  # (n,)
    torque: np.ndarray  # (n, 3)
    saturated: np.ndarray  # (n,) bool: the controller asked for more than the limits
    reference: np.ndarray  # (n, 3) the planned positions
    gains: tracking.Gains


def fly(doc: dict, vehicle: dict, dist: Disturbances, rate: float, seed: int) -> Flown:
    """Fly one quadrotor of ``doc`` along its plan; ``seed`` makes its noise its own."""
    S = Flight.from_result(doc, vehicle).sample(rate)
    n = len(S.t)
    names = vehicle["state_names"]
    ip, iq, iroll, ipitch = (names.index(k) for k in ("p", "q", "roll", "pitch"))
    floor = float(doc["workspace"]["min"][2])
    planned = _body(vehicle, floor)
    true = _body(vehicle, floor, 1.0 + dist.mass_error / 100.0)
    g = tracking.gains(planned, vehicle["physics"]["max_tilt"])
    x0 = S.x[0]
    state = list(plant.rest(S.p[0], x0[iroll], x0[ipitch], S.v[0], (x0[ip], x0[iq])))
    ref_p, ref_v, ref_a = S.p.tolist(), S.v.tolist(), S.a.tolist()
    ref_w = np.c_[S.x[:, ip], S.x[:, iq], np.zeros(n)].tolist()
    parked = [u is None and task is None for u, task in zip(S.u, S.subtask)]
    rng = np.random.default_rng([dist.seed, seed])
    noise = rng.normal(0.0, dist.noise, (n, 3)).tolist() if dist.noise > 0 else None
    decay = math.exp(-1.0 / (rate * GUST_SECONDS))
    shocks = (dist.gust * math.sqrt(1 - decay ** 2) * rng.normal(size=(n, 3))).tolist() \
        if dist.gust > 0 else None
    k_wind = [k if k > 0 else WIND_DRAG for k in true.drag]
    gust = [0.0, 0.0, 0.0]
    h = 1.0 / rate
    states, thrust, torque, sat = [], [], [], []
    for i in range(n):
        states.append(state)
        seen = state if noise is None else [a + b for a, b in zip(state[:3], noise[i])] + state[3:]
        f, M = tracking.control(planned, g, seen, ref_p[i], ref_v[i], ref_a[i], ref_w[i])
        off = parked[i] and state[2] <= floor + 1e-6  # landed: motors off
        if off:
            f, M = 0.0, (0.0, 0.0, 0.0)
        f, M, hit = plant.saturate(true, f, M)
        thrust.append(f); torque.append(M); sat.append(hit and not off)
        if i + 1 == n:
            break
        if shocks is not None:
            gust = [a * decay + b for a, b in zip(gust, shocks[i])]
        force = [k * (w + u) for k, w, u in zip(k_wind, dist.wind, gust)]
        state = plant.rk4_step(true, state, f, M, force, h)
    X = np.array(states)
    att = np.array([_attitude(x[6:15]) for x in states])
    return Flown(S.t, X[:, :3], X[:, 3:6], att, np.array(thrust), np.array(torque),
                 np.array(sat), S.p, g)


def require_flyable(vehicles) -> None:
    """Raise the usage error for a result with nothing to fly: ``vehicles`` as (name, kind,
    has a nonlinear model), at least one of which must have one."""
    if any(physics for _name, _kind, physics in vehicles):
        return
    exact = [name for name, _kind, _physics in vehicles]
    kinds = ", ".join(sorted({kind for _name, kind, _physics in vehicles}))
    raise UsageError(f"nothing to simulate: {', '.join(exact)} ({kinds}) "
                     f"{'has' if len(exact) == 1 else 'have'} no nonlinear model",
                     hint="a double integrator or `linear` vehicle is the model it was "
                          "planned on: its plan is exact, and the monitor checks it")


def simulate(doc: dict, dist: Disturbances = Disturbances(), rate: float = RATE_HZ) -> dict:
    """The ``"simulation"`` section of a result (docs/json.md) for result document ``doc``."""
    quads = [v for v in doc["vehicles"] if v.get("physics")]
    exact = [v["name"] for v in doc["vehicles"] if not v.get("physics")]
    require_flyable([(v["name"], v["kind"], bool(v.get("physics"))) for v in doc["vehicles"]])
    if len(doc["workspace"]["min"]) < 3:
        raise UsageError("a quadrotor simulation needs a 3-D workspace",
                         hint="the result's workspace is 2-D: it was not written for a quadrotor")
    if not rate > 0:
        raise UsageError("--rate must be positive (Hz)", hint="e.g. --rate 200")
    flown = [fly(doc, v, dist, rate, seed) for seed, v in enumerate(quads)]
    dt = float(doc["dt"])
    steps = [int(round(k * dt * rate)) for k in range(len(quads[0]["trajectory"]))]
    err = np.stack([f.p - f.reference for f in flown])  # (V, n, 3)
    e2, einf = np.linalg.norm(err, axis=2), np.max(np.abs(err), axis=2)
    att = np.stack([f.attitude for f in flown])
    tilt = np.degrees(np.arccos(np.clip(np.cos(att[..., 0]) * np.cos(att[..., 1]), -1, 1)))
    at_steps = {v["name"]: flown[j].p[steps] for j, v in enumerate(quads)}
    for v in doc["vehicles"]:
        if v["name"] in exact:
            at_steps[v["name"]] = np.array([r["position"] for r in v["trajectory"]])
    planned_at = {v["name"]: np.array([r["position"] for r in v["trajectory"]]) for v in doc["vehicles"]}
    regions = {name: [(np.asarray(p["A"]), np.asarray(p["b"])) for p in pieces]
               for name, pieces in doc["regions"].items()}
    out_vehicles = []
    for j, v in enumerate(quads):
        subs = []
        for st in v["subtasks"]:
            a, b = steps[st["start_step"]], steps[st["end_step"]]
            spec = _with_obstacles(Formula.from_json(st["tree"]), doc["obstacles"])
            named = {n.vehicle for n in spec.walk() if n.op is Op.IN and n.vehicle}
            window = slice(st["start_step"], st["end_step"] + 1)
            flown_v = _judge(spec, at_steps, v["name"], window, regions)
            plan_v = _judge(spec, planned_at, v["name"], window, regions)
            errs = [e2[j, a:b + 1].max()] + [e2[k, a:b + 1].max() for k, o in enumerate(quads)
                                             if o["name"] in named]
            worst = float(max(errs))
            subs.append({"name": st["name"], "mode": st["mode"],
                         "max_error": float(e2[j, a:b + 1].max()),
                         "max_error_inf": float(einf[j, a:b + 1].max()),
                         "rms_error": float(np.sqrt(np.mean(e2[j, a:b + 1] ** 2))),
                         "rms_error_inf": float(np.sqrt(np.mean(einf[j, a:b + 1] ** 2))),
                         "max_tilt_deg": float(tilt[j, a:b + 1].max()),
                         "saturated_seconds": float(flown[j].saturated[a:b].sum() / rate),
                         "verified": flown_v.holds, "robustness": _finite(flown_v.robustness),
                         "planned_robustness": _finite(plan_v.robustness),
                         "covering_error": worst,  # this vehicle's and those its formula names
                         "covered": bool(plan_v.robustness >= worst)})
        out_vehicles.append({
            "name": v["name"],
            "max_error": float(e2[j].max()), "max_error_inf": float(einf[j].max()),
            "rms_error": float(np.sqrt(np.mean(e2[j] ** 2))),
            "rms_error_inf": float(np.sqrt(np.mean(einf[j] ** 2))),
            "max_tilt_deg": float(tilt[j].max()),
            "saturated_seconds": float(flown[j].saturated.sum() / rate),
            "gains": flown[j].gains.to_json(),
            "trajectory": [{"t": round(float(flown[j].t[i]), 9), "position": flown[j].p[i].tolist(),
                            "velocity": flown[j].v[i].tolist(),
                            "attitude": flown[j].attitude[i].tolist(),
                            "thrust": float(flown[j].thrust[i]), "torque": flown[j].torque[i].tolist()}
                           for i in steps],
            "subtasks": subs})
    return {"rate_hz": rate,
            "controller": {"name": "geometric tracking on SE(3) (Lee, Leok & McClamroch 2010)",
                           "feed_forward": "planned acceleration and thrust",
                           "integrator": "RK4, fixed step at the controller's rate",
                           "loop_ratio": tracking.LOOP_RATIO},
            "disturbances": dist.to_json() | {"wind_drag": WIND_DRAG, "gust_seconds": GUST_SECONDS},
            "exact": exact,
            "separation": _separation(doc, flown, quads, rate),
            "vehicles": out_vehicles}


def _with_obstacles(f: Formula, obstacles: list[str]) -> Formula:
    for o in obstacles:
        f = F(Op.AND, f, F(Op.ALWAYS, F(Op.NOT, F(Op.IN, region=o))))
    return f


def _judge(spec: Formula, positions: dict, name: str, window: slice, regions: dict):
    others = {n: p[window] for n, p in positions.items() if n != name}
    return monitor.evaluate(spec, monitor.Trace(positions[name][window], regions, others))


def _separation(doc, flown: list[Flown], quads, rate) -> list[dict]:
    d = float(doc.get("min_separation") or 0.0)
    out = []
    for a in range(len(quads)):
        for b in range(a + 1, len(quads)):
            gap = np.max(np.abs(flown[a].p - flown[b].p), axis=1)
            i = int(np.argmin(gap))
            out.append({"pair": [quads[a]["name"], quads[b]["name"]], "min": float(gap[i]),
                        "t": float(flown[a].t[i]), "required": d, "ok": bool(gap[i] >= d - 1e-6)})
    return out


def _finite(x):
    return None if x is None or not math.isfinite(x) else float(x)
