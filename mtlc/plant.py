"""The full Newton-Euler rigid body of docs/dynamics.md, on SO(3).

    p' = v
    v' = -g e3 + (f / m) R e3 + (-K v + F_wind) / m
    R' = R [Omega]x
    Omega' = J^-1 (M - Omega x J Omega)

with the thrust ``f`` and the torques ``M`` saturated at the model's limits, and a floor the
vehicle rests on (contact: it cannot sink below it). The attitude is the rotation matrix,
not Euler angles, so the plant has no singularity at any attitude. ``K`` is the model's own
linear drag (what the planner knew); ``F_wind`` is the disturbance (mtlc.simulate).

Integrated with a fixed-step classical Runge-Kutta (RK4) at the controller's rate: the inputs
are held between controller updates (as a flight controller's are), so an adaptive solver
would restart at every update anyway, and a fixed step makes every run reproducible to the
bit. After each step R is pulled back onto SO(3) (one Newton step of the polar
decomposition). The state is a flat tuple of 18 floats, ``p, v, R`` (row-major) and
``Omega``, and the arithmetic is plain Python: for one vehicle's 3-vectors that is several
times faster than numpy's per-call overhead.
"""

from __future__ import annotations

from dataclasses import dataclass

P, V, R, W = slice(0, 3), slice(3, 6), slice(6, 15), slice(15, 18)


def _inv3(a: list[float]) -> list[float]:
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    det = a0 * (a4 * a8 - a5 * a7) - a1 * (a3 * a8 - a5 * a6) + a2 * (a3 * a7 - a4 * a6)
    return [(a4 * a8 - a5 * a7) / det, (a2 * a7 - a1 * a8) / det, (a1 * a5 - a2 * a4) / det,
            (a5 * a6 - a3 * a8) / det, (a0 * a8 - a2 * a6) / det, (a2 * a3 - a0 * a5) / det,
            (a3 * a7 - a4 * a6) / det, (a1 * a6 - a0 * a7) / det, (a0 * a4 - a1 * a3) / det]


@dataclass
class Body:
    """One vehicle's physical parameters (SI)."""

    mass: float
    inertia: list[float]  # 3x3, row-major
    gravity: float
    drag: tuple[float, float, float]  # N per m/s
    min_thrust: float
    max_thrust: float
    max_torque: tuple[float, float, float]
    floor: float  # the ground's z

    def __post_init__(self):
        self.inertia = [float(x) for x in self.inertia]
        self.inertia_inv = _inv3(self.inertia)


def rest(p, roll: float = 0.0, pitch: float = 0.0, v=(0.0, 0.0, 0.0), w=(0.0, 0.0)) -> tuple:
    """The state at position ``p`` with ZYX attitude (roll, pitch, yaw 0), velocity ``v`` and
    body rates ``(p, q, 0)``."""
    import math

    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    Rm = (cp, sp * sr, sp * cr, 0.0, cr, -sr, -sp, cp * sr, cp * cr)
    return (*map(float, p), *map(float, v), *Rm, float(w[0]), float(w[1]), 0.0)


def saturate(body: Body, f: float, M) -> tuple[float, tuple, bool]:
    """(thrust, torques) within the limits, and whether one was hit."""
    fs = min(max(f, body.min_thrust), body.max_thrust)
    Ms = tuple(min(max(m, -t), t) for m, t in zip(M, body.max_torque))
    return fs, Ms, fs != f or Ms != tuple(M)


def derivative(b: Body, s, f: float, M, F) -> tuple:
    px, py, pz, vx, vy, vz, r00, r01, r02, r10, r11, r12, r20, r21, r22, wx, wy, wz = s
    J, Ji, kd, m = b.inertia, b.inertia_inv, b.drag, b.mass
    a = f / m
    Jwx = J[0] * wx + J[1] * wy + J[2] * wz
    Jwy = J[3] * wx + J[4] * wy + J[5] * wz
    Jwz = J[6] * wx + J[7] * wy + J[8] * wz
    tx, ty, tz = M[0] - (wy * Jwz - wz * Jwy), M[1] - (wz * Jwx - wx * Jwz), M[2] - (wx * Jwy - wy * Jwx)
    return (vx, vy, vz,
            a * r02 + (F[0] - kd[0] * vx) / m,
            a * r12 + (F[1] - kd[1] * vy) / m,
            a * r22 - b.gravity + (F[2] - kd[2] * vz) / m,
            r01 * wz - r02 * wy, r02 * wx - r00 * wz, r00 * wy - r01 * wx,
            r11 * wz - r12 * wy, r12 * wx - r10 * wz, r10 * wy - r11 * wx,
            r21 * wz - r22 * wy, r22 * wx - r20 * wz, r20 * wy - r21 * wx,
            Ji[0] * tx + Ji[1] * ty + Ji[2] * tz,
            Ji[3] * tx + Ji[4] * ty + Ji[5] * tz,
            Ji[6] * tx + Ji[7] * ty + Ji[8] * tz)


def _orthonormal(s: list) -> None:
    """R <- 1.5 R - 0.5 R R^T R in place: back onto SO(3) to second order."""
    r = s[R]
    rows = (r[0:3], r[3:6], r[6:9])
    G = [[sum(a * c for a, c in zip(ri, rj)) for rj in rows] for ri in rows]  # R R^T
    out = []
    for i in range(3):
        for j in range(3):
            out.append(1.5 * r[3 * i + j] - 0.5 * sum(G[i][k] * r[3 * k + j] for k in range(3)))
    s[R] = out


def rk4_step(b: Body, s, f: float, M, F, h: float) -> list:
    """One RK4 step of length ``h`` with the inputs held; then SO(3) and the floor."""
    k1 = derivative(b, s, f, M, F)
    k2 = derivative(b, [x + h / 2 * d for x, d in zip(s, k1)], f, M, F)
    k3 = derivative(b, [x + h / 2 * d for x, d in zip(s, k2)], f, M, F)
    k4 = derivative(b, [x + h * d for x, d in zip(s, k3)], f, M, F)
    out = [x + h / 6 * (p + 2 * (q + r) + w) for x, p, q, r, w in zip(s, k1, k2, k3, k4)]
    _orthonormal(out)
    if out[2] < b.floor:  # touching the ground: no sinking, and friction stops the sliding
        out[2] = b.floor
        if out[5] < 0:
            out[3:6] = [0.0, 0.0, 0.0]
    return out


def energy(b: Body, s) -> float:
    """Kinetic (translation and rotation) plus potential energy, J."""
    w = s[W]
    J = b.inertia
    Jw = [sum(J[3 * i + k] * w[k] for k in range(3)) for i in range(3)]
    return (0.5 * b.mass * sum(x * x for x in s[V]) + b.mass * b.gravity * s[2]
            + 0.5 * sum(a * c for a, c in zip(w, Jw)))
