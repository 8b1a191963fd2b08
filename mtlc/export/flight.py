"""A vehicle's planned flight in continuous time, read from a result document.

Every exporter starts here. A plan lists states at its steps and the input held over each
step; between steps a mode's own dynamics carry the state, so :meth:`Flight.sample` is exact
for the linear models the plan was made on (``x(t_k + s) = e^{As} x_k + int_0^s e^{Ar} dr
(B u_k + c)``, the zero-order hold the plan itself was discretized with). A ``linear`` model is
given in discrete time only; between its steps the position moves on the straight chord.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mtlc.dynamics import zoh

# A plan waits where it stays this long within the tolerance of one point: the autopilot
# then gets a timed loiter instead of waypoints on the spot.
MIN_WAIT_SECONDS = 1.0


@dataclass
class Samples:
    """Positions, velocities and accelerations ``(k, 3)`` at times ``t`` (``(k,)``), plus the
    mode and sub-task each sample belongs to. A 2-D plan has ``z = 0``."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    mode: list[str | None]
    subtask: list[str | None]
    x: np.ndarray  # (k, n) the whole state
    u: list  # the input held from each sample on (None where the plan holds none)


@dataclass
class Flight:
    """One vehicle of a result document (docs/json.md), ready to sample."""

    name: str
    dt: float
    rows: list[dict]
    dynamics: dict
    position_index: list[int]
    subtasks: list[dict]
    _cache: dict = field(default_factory=dict, repr=False)
    _samples: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self._X = np.array([r["state"] for r in self.rows], float)
        self._U = [None if r["input"] is None else np.asarray(r["input"], float) for r in self.rows]
        self._model = {mode: {k: np.asarray(v, float) for k, v in d.items() if k != "time"}
                       for mode, d in self.dynamics.items()}

    @staticmethod
    def from_result(doc: dict, vehicle: dict) -> "Flight":
        return Flight(vehicle["name"], float(doc["dt"]), vehicle["trajectory"],
                      vehicle["dynamics"], vehicle["position_index"], vehicle["subtasks"])

    @property
    def steps(self) -> int:
        return len(self.rows) - 1

    @property
    def duration(self) -> float:
        return self.steps * self.dt

    def last_active_step(self) -> int:
        """The step the vehicle's last sub-task ends at (later rows: parked at rest)."""
        active = [r["step"] for r in self.rows if r["subtask"] is not None]
        return active[-1] if active else 0

    def _pos3(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(3)
        out[:len(self.position_index)] = x[self.position_index]
        return out

    def _flow(self, mode: str, s: float):
        """(Phi, Gamma) with x(s) = Phi x + Gamma [u; 1] under the mode's continuous model."""
        key = (mode, round(s, 12))
        if key not in self._cache:
            d = self._model[mode]
            Phi, Gu, g = zoh(d["A"], d["B"], d["c"], s)
            self._cache[key] = (Phi, np.c_[Gu, g])
        return self._cache[key]

    def state_at(self, k: int, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) ``s`` seconds after step ``k`` (``0 <= s < dt``;
        at the last step ``s`` is 0)."""
        return self._at(k, s)[:3]

    def _at(self, k: int, s: float):
        """:meth:`state_at` and the whole state there."""
        row = self.rows[k]
        x, u = self._X[k], self._U[k]
        if u is None:  # the last step, or parked: the derivative from the left, zero when parked
            if row["subtask"] is None or k == 0:
                return self._pos3(x), np.zeros(3), np.zeros(3), x
            u, mode = self._U[k - 1], self.rows[k - 1]["mode"]
        else:
            mode = row["mode"]
        if self.dynamics[mode]["time"] == "discrete":
            if self._U[k] is None:
                return self._pos3(x), self._pos3((x - self._X[k - 1]) / self.dt), np.zeros(3), x
            v = (self._X[k + 1] - x) / self.dt
            return self._pos3(x + v * s), self._pos3(v), np.zeros(3), x + v * s
        if self._U[k] is not None and s > 0:
            Phi, Gam = self._flow(mode, s)
            x = Phi @ x + Gam @ np.r_[u, 1.0]
        d = self._model[mode]
        xdot = d["A"] @ x + d["B"] @ u + d["c"]
        return self._pos3(x), self._pos3(xdot), self._pos3(d["A"] @ xdot), x

    def sample(self, rate: float | None = None) -> Samples:
        """The flight every ``1 / rate`` seconds from 0 to its end (both included); without a
        rate, at the plan's own steps."""
        if rate not in self._samples:
            self._samples[rate] = self._sample(rate)
        return self._samples[rate]

    def _sample(self, rate: float | None) -> Samples:
        if rate is None:
            times = [(k, 0.0) for k in range(self.steps + 1)]
        else:
            n = int(math.floor(self.duration * rate + 1e-9))
            times = []
            for i in range(n + 1):
                t = i / rate
                k = min(int(math.floor(t / self.dt + 1e-9)), self.steps)
                times.append((k, max(t - k * self.dt, 0.0) if k < self.steps else 0.0))
            if times[-1][0] < self.steps or times[-1][1] > 0:
                times.append((self.steps, 0.0))
        ks = np.array([k for k, _ in times])
        n, d = len(times), len(self.position_index)
        X = self._X[ks].copy()
        P, V, Acc = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        # steps that hold an input under a continuous model: one flow per (mode, offset)
        groups: dict = {}
        for i, (k, s) in enumerate(times):
            mode = self.rows[k]["mode"]
            if self._U[k] is not None and self.dynamics[mode]["time"] == "continuous":
                groups.setdefault((mode, round(s, 12)), []).append(i)
            else:
                P[i], V[i], Acc[i], X[i] = self._at(k, s)
        for (mode, s), idx in groups.items():
            idx = np.array(idx)
            U = np.array([self._U[k] for k in ks[idx]])
            if s > 0:
                Phi, Gam = self._flow(mode, s)
                X[idx] = X[idx] @ Phi.T + np.c_[U, np.ones(len(idx))] @ Gam.T
            m = self._model[mode]
            xdot = X[idx] @ m["A"].T + U @ m["B"].T + m["c"]
            P[idx, :d] = X[idx][:, self.position_index]
            V[idx, :d] = xdot[:, self.position_index]
            Acc[idx, :d] = (xdot @ m["A"].T)[:, self.position_index]
        t = np.array([k * self.dt + s for k, s in times])
        return Samples(t, P, V, Acc, [self.rows[k]["mode"] for k in ks],
                       [self.rows[k]["subtask"] for k in ks], X, [self._U[k] for k in ks])

    def waits(self, tolerance: float) -> list[tuple[int, int]]:
        """Runs of steps ``(k0, k1)`` at least :data:`MIN_WAIT_SECONDS` long over which the
        vehicle stays within ``tolerance`` of where it was at ``k0``, while airborne and before
        it parks. Greedy from the start, maximal."""
        P = np.array([self._pos3(x) for x in self._X])
        end = self.last_active_step()
        need = int(math.ceil(MIN_WAIT_SECONDS / self.dt - 1e-9))
        out, k = [], 0
        while k < end:
            j = k
            while j + 1 <= end and np.linalg.norm(P[j + 1] - P[k]) <= tolerance:
                j += 1
            if j - k >= need and P[k, 2] > tolerance:
                out.append((k, j))
                k = j
            else:
                k += 1
        return out


def flights(doc: dict) -> list[Flight]:
    return [Flight.from_result(doc, v) for v in doc["vehicles"]]


def chord_deviation(P: np.ndarray, i: int, j: int, start: np.ndarray | None = None) -> float:
    """The largest distance of points ``P[i..j]`` from the segment from ``start`` (default
    ``P[i]``) to ``P[j]``."""
    a = P[i] if start is None else start
    seg = P[j] - a
    pts = P[i:j + 1] - a
    L2 = float(seg @ seg)
    if L2 == 0.0:
        return float(np.max(np.linalg.norm(pts, axis=1)))
    w = np.clip(pts @ seg / L2, 0.0, 1.0)
    return float(np.max(np.linalg.norm(pts - w[:, None] * seg, axis=1)))


def simplify(P: np.ndarray, i: int, j: int, tolerance: float,
             start: np.ndarray | None = None) -> list[int]:
    """Indices ``i = k_0 < k_1 < ... = j`` of ``P`` such that every point between two
    consecutive ones is within ``tolerance`` of their segment (the first segment from
    ``start`` when given: where the vehicle is when the path begins): greedy, each segment as
    long as the tolerance allows."""
    out = [i]
    while out[-1] < j:
        a = out[-1]
        anchor = start if a == i else None
        b = a + 1
        while b < j and chord_deviation(P, a, b + 1, anchor) <= tolerance:
            b += 1
        out.append(b)
    return out
