"""Crazyswarm2's ``uav_trajectory`` CSV: piecewise polynomials of degree 7 in x, y, z and yaw,
one row per piece (``duration`` then the coefficients of t^0 .. t^7, t from the piece's start).

Pieces start and end at plan steps. Each piece matches the plan's position, velocity and
acceleration at both of its ends (so the trajectory is continuous in all three at every knot)
and fits the planned path between them in least squares; a piece is made as long as it can be
while no sample of the planned path (at the fitting rate) is farther than the tolerance from
it. A Crazyflie holds at most :data:`MAX_PIECES` pieces, so a longer trajectory is split into
files flown one after the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

from mtlc.export.flight import Flight

DEGREE = 7
MAX_PIECES = 31  # the Crazyflie's trajectory memory (4 KiB / 132 bytes per piece)
# Coefficients travel as float32 and are evaluated on the Crazyflie; beyond a few seconds
# the high powers of t cancel badly in single precision, so long stretches are split.
MAX_PIECE_SECONDS = 4.0
HEADER = ",".join(["duration"] + [f"{a}^{i}" for a in ("x", "y", "z", "yaw")
                                  for i in range(DEGREE + 1)])


@dataclass(frozen=True)
class Piece:
    duration: float
    coefficients: np.ndarray  # (3, 8): x, y, z; ascending powers of t


@dataclass(frozen=True)
class Fit:
    pieces: list[Piece]
    deviation: float  # metres: the largest distance of a sample of the plan from the pieces


def _ends(T: float) -> np.ndarray:
    """Rows that evaluate p, p', p'' at t = 0 and t = T of a degree-7 polynomial."""
    E = np.zeros((6, DEGREE + 1))
    for d in range(3):
        for c in range(d, DEGREE + 1):
            k = factorial(c) // factorial(c - d)
            if c == d:
                E[d, c] = k
            E[3 + d, c] = k * T ** (c - d)
    return E


def fit_piece(tau: np.ndarray, y: np.ndarray, ends: np.ndarray, T: float) -> np.ndarray:
    """Coefficients (3, 8) minimizing the squared error to samples ``y`` (k, 3) at local times
    ``tau``, subject to p, v, a at both ends (``ends``: (6, 3), rows p0 v0 a0 p1 v1 a1)."""
    s = tau / T  # fit in s = t / T: well-conditioned at any duration
    V = np.vander(s, DEGREE + 1, increasing=True)
    E = _ends(1.0)
    scale = np.array([1.0, T, T * T, 1.0, T, T * T])[:, None]
    K = np.block([[2 * V.T @ V, E.T], [E, np.zeros((6, 6))]])
    rhs = np.vstack([2 * V.T @ y, ends * scale])
    cs = np.linalg.lstsq(K, rhs, rcond=None)[0][:DEGREE + 1]  # (8, 3) in powers of s
    return (cs / T ** np.arange(DEGREE + 1)[:, None]).T


def _eval(coef: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return np.stack([np.polynomial.polynomial.polyval(tau, c) for c in coef], axis=1)


def fit_flight(flight: Flight, tolerance: float, rate: float) -> Fit:
    """Pieces covering the whole flight, each within ``tolerance`` of the plan sampled at
    ``rate`` Hz."""
    S = flight.sample(rate)
    knots = [flight.state_at(k, 0.0) for k in range(flight.steps + 1)]
    per = max(int(round(MAX_PIECE_SECONDS / flight.dt)), 1)
    step_at = lambda k: int(np.searchsorted(S.t, k * flight.dt - 1e-9))  # noqa: E731

    def piece(k0, k1):
        T = (k1 - k0) * flight.dt
        i0, i1 = step_at(k0), step_at(k1)
        tau, y = S.t[i0:i1 + 1] - k0 * flight.dt, S.p[i0:i1 + 1]
        ends = np.array([knots[k0][0], knots[k0][1], knots[k0][2],
                         knots[k1][0], knots[k1][1], knots[k1][2]])
        coef = fit_piece(tau, y, ends, T)
        dev = float(np.max(np.linalg.norm(_eval(coef, tau) - y, axis=1)))
        return Piece(T, coef), dev

    pieces, worst, k0 = [], 0.0, 0
    while k0 < flight.steps:
        best = piece(k0, k0 + 1)
        k1 = k0 + 1
        while k1 < flight.steps and k1 - k0 < per:
            cand = piece(k0, k1 + 1)
            if cand[1] > tolerance:
                break
            best, k1 = cand, k1 + 1
        pieces.append(best[0])
        worst = max(worst, best[1])
        k0 = k1
    return Fit(pieces, worst)


def file_deviation(texts: list[str], flight: Flight, rate: float) -> float:
    """Read the CSV texts back (numpy's reader, as Crazyswarm2's ``loadcsv`` does) and return
    the largest distance of the plan's samples from the trajectory they describe: the number
    to report is the file's, after its decimal rounding, not the fit's."""
    import io

    rows = np.vstack([np.loadtxt(io.StringIO(t), delimiter=",", skiprows=1, ndmin=2)
                      for t in texts])
    S = flight.sample(rate)
    starts = np.concatenate([[0.0], np.cumsum(rows[:, 0])])
    piece = np.clip(np.searchsorted(starts, S.t, side="right") - 1, 0, len(rows) - 1)
    tau = S.t - starts[piece]
    got = np.stack([sum(rows[piece, 1 + 8 * a + c] * tau ** c for c in range(DEGREE + 1))
                    for a in range(3)], axis=1)
    return float(np.max(np.linalg.norm(got - S.p, axis=1)))


def csv_files(fit: Fit) -> list[str]:
    """The CSV texts, at most :data:`MAX_PIECES` pieces each."""
    out = []
    for i in range(0, len(fit.pieces), MAX_PIECES):
        rows = [HEADER]
        for p in fit.pieces[i:i + MAX_PIECES]:
            vals = [p.duration] + [c for axis in p.coefficients for c in axis] + [0.0] * (DEGREE + 1)
            rows.append(",".join(f"{v:.12g}" for v in vals))
        out.append("\n".join(rows) + "\n")
    return out


def write(job) -> None:
    from mtlc.errors import UsageError
    from mtlc.export import file_stem, plural

    tol, rate = job.options.fit_tolerance, job.options.rate
    for f in job.flights:
        fit = fit_flight(f, tol, rate)
        if fit.deviation > tol:
            raise UsageError(f"{f.name}: no degree-7 pieces keep within {tol:g} m of the plan "
                             f"(best {fit.deviation:.3g} m)", hint="raise --fit-tolerance")
        texts = csv_files(fit)
        deviation = file_deviation(texts, f, rate)
        stem = file_stem(f.name)
        names = ([f"{stem}.crazyswarm.csv"] if len(texts) == 1 else
                 [f"{stem}.crazyswarm.{i}.csv" for i in range(1, len(texts) + 1)])
        for i, (name, text) in enumerate(zip(names, texts)):
            job.put(name, text, "" if i else
                    f"{plural(len(fit.pieces), 'piece')} in {plural(len(texts), 'file')}, "
                    f"within {deviation * 1000:.2f} mm of the plan")
