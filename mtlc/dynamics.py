"""Vehicle dynamics: the nonlinear quadrotor, its per-mode affine linearizations, and the
plain linear vehicles (double integrator, general discrete-time LTI), all discretized with
an exact zero-order hold.

Coordinates are absolute: a mode's model is ``x[k+1] = Ad x[k] + Bd du[k] + cd`` where ``x`` is
the (reduced) state in world coordinates and ``du = u - u_trim`` is the deviation of the input
from the mode's trim, which is what the cost sum |du| charges (docs/dynamics.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r")
INPUT_NAMES = ("thrust", "tau_x", "tau_y", "tau_z")
# Every quadrotor operating point has yaw = 0 and zero body rates, so yaw and its rate
# decouple from the rest to first order and are dropped (the paper's 10 states, 3 inputs).
QUAD_KEEP_STATES = (0, 1, 2, 3, 4, 5, 6, 7, 9, 10)
QUAD_KEEP_INPUTS = (0, 1, 2)


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of the Newton-Euler model (SI units)."""

    mass: float
    inertia: np.ndarray  # 3x3, symmetric positive definite
    gravity: float = 9.81
    drag: np.ndarray = field(default_factory=lambda: np.zeros(3))  # linear drag, N per m/s
    max_thrust: float = np.inf
    min_thrust: float = 0.0
    max_torque: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))


def quadrotor_f(x, u, P: QuadrotorParams):
    """Continuous-time Newton-Euler dynamics x' = f(x, u) (paper, eq. "quadrotor").

    Euler angles are ZYX (yaw-pitch-roll); the body rates map to angle rates through T.
    Written with plain array arithmetic so that it also accepts complex arguments, which
    :func:`jacobians` uses for complex-step differentiation.
    """
    vx, vy, vz = x[3], x[4], x[5]
    phi, th, psi = x[6], x[7], x[8]
    om = np.array([x[9], x[10], x[11]])
    F, tau = u[0], np.array([u[1], u[2], u[3]])
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    Re3 = np.array([cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct])
    v = np.array([vx, vy, vz])
    acc = F / P.mass * Re3 - np.array([0.0, 0.0, P.gravity]) - P.drag * v / P.mass
    T = np.array([[1.0, sf * st / ct, cf * st / ct],
                  [0.0 * sf, cf, -sf],
                  [0.0 * sf, sf / ct, cf / ct]])
    eta_dot = T @ om
    J = P.inertia
    om_dot = np.linalg.solve(J.astype(om.dtype), tau - np.cross(om, J @ om))
    return np.concatenate([v, acc, eta_dot, om_dot])


def jacobians(f, x0, u0, h: float = 1e-30):
    """A = df/dx, B = df/du at (x0, u0) by complex-step differentiation (exact to rounding)."""
    x0, u0 = np.asarray(x0, float), np.asarray(u0, float)
    n, m = len(x0), len(u0)
    A, B = np.zeros((n, n)), np.zeros((n, m))
    for j in range(n):
        dx = x0.astype(complex); dx[j] += 1j * h
        A[:, j] = np.imag(f(dx, u0.astype(complex))) / h
    for j in range(m):
        du = u0.astype(complex); du[j] += 1j * h
        B[:, j] = np.imag(f(x0.astype(complex), du)) / h
    return A, B


def augmented(A, B, c) -> np.ndarray:
    """[[A, B, c], [0, 0, 0]]: x' = A x + B u + c with u and 1 held, as z' = M z on
    z = (x, u, 1)."""
    n, m = B.shape
    M = np.zeros((n + m + 1, n + m + 1))
    M[:n, :n], M[:n, n:n + m], M[:n, -1] = A, B, c
    return M


def zoh(A, B, c, dt):
    """Exact zero-order-hold discretization of x' = A x + B u + c over ``dt``.

    Uses the matrix exponential of the :func:`augmented` system (Van Loan).
    """
    n, m = B.shape
    from mtlc.cache import kept_expm  # scipy.linalg, on first use and only if not kept

    E = kept_expm(augmented(A, B, c) * dt)
    return E[:n, :n], E[:n, n:n + m], E[:n, -1]


@dataclass(frozen=True)
class Trim:
    """An operating point: full state and input at which a mode is linearized."""

    x: np.ndarray
    u: np.ndarray


def hover_trim(P: QuadrotorParams) -> Trim:
    return vertical_trim(P, 0.0)


def vertical_trim(P: QuadrotorParams, vz: float) -> Trim:
    """Level flight climbing (vz > 0), descending (< 0) or at rest: thrust balances g and drag."""
    x = np.zeros(12); x[5] = vz
    u = np.array([P.mass * P.gravity + P.drag[2] * vz, 0.0, 0.0, 0.0])
    return Trim(x, u)


def cruise_trim(P: QuadrotorParams, vx: float, vy: float) -> Trim:
    """Level cruise at (vx, vy): the thrust vector tilts to cancel drag (yaw 0)."""
    w = np.array([P.drag[0] * vx, P.drag[1] * vy, P.mass * P.gravity])
    F = float(np.linalg.norm(w))
    phi = float(np.arcsin(-w[1] / F))
    theta = float(np.arctan2(w[0], w[2]))
    x = np.zeros(12); x[3], x[4], x[6], x[7] = vx, vy, phi, theta
    return Trim(x, np.array([F, 0.0, 0.0, 0.0]))


@dataclass(frozen=True)
class AffineModel:
    """Discrete-time affine model ``x+ = Ad x + Bd du + cd`` in (reduced) absolute coordinates."""

    Ad: np.ndarray
    Bd: np.ndarray
    cd: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    x_trim: np.ndarray  # reduced trim state
    u_trim: np.ndarray  # reduced trim input (absolute input = u_trim + du)
    position: tuple[int, ...]  # indices of the position coordinates in the state
    A: np.ndarray | None = None  # the continuous-time matrices, for reference and tests
    B: np.ndarray | None = None
    c: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.Ad.shape[0]

    @property
    def m(self) -> int:
        return self.Bd.shape[1]

    def step(self, x, du):
        return self.Ad @ x + self.Bd @ du + self.cd


def linearize_quadrotor(P: QuadrotorParams, trim: Trim, dt: float) -> AffineModel:
    """Affine first-order Taylor model of :func:`quadrotor_f` about ``trim``, reduced and ZOH'd.

    x' ~ f(x*, u*) + A (x - x*) + B (u - u*) = A x + B du + c,  c = f(x*, u*) - A x*.
    """
    f = lambda x, u: quadrotor_f(x, u, P)  # noqa: E731
    A, B = jacobians(f, trim.x, trim.u)
    c_full = np.real(f(trim.x, trim.u)) - A @ trim.x
    ks, ku = list(QUAD_KEEP_STATES), list(QUAD_KEEP_INPUTS)
    Ar, Br, cr = A[np.ix_(ks, ks)], B[np.ix_(ks, ku)], c_full[ks]
    Ad, Bd, cd = zoh(Ar, Br, cr, dt)
    return AffineModel(Ad, Bd, cd, tuple(STATE_NAMES[i] for i in ks),
                       tuple(INPUT_NAMES[i] for i in ku), trim.x[ks], trim.u[ku], (0, 1, 2),
                       A=Ar, B=Br, c=cr)


def double_integrator(dim: int, dt: float) -> AffineModel:
    """Position and velocity per axis, acceleration inputs: p'' = u."""
    A = np.zeros((2 * dim, 2 * dim)); A[:dim, dim:] = np.eye(dim)
    B = np.zeros((2 * dim, dim)); B[dim:, :] = np.eye(dim)
    c = np.zeros(2 * dim)
    Ad, Bd, cd = zoh(A, B, c, dt)
    axes = "xyz"[:dim]
    names = tuple(axes) + tuple("v" + a for a in axes)
    return AffineModel(Ad, Bd, cd, names, tuple("a" + a for a in axes), np.zeros(2 * dim),
                       np.zeros(dim), tuple(range(dim)), A=A, B=B, c=c)


def discrete_linear(Ad, Bd, position: tuple[int, ...]) -> AffineModel:
    """A general discrete-time LTI model given by its matrices (``x+ = Ad x + Bd u``)."""
    Ad, Bd = np.asarray(Ad, float), np.asarray(Bd, float)
    n, m = Bd.shape
    return AffineModel(Ad, Bd, np.zeros(n), tuple(f"x{i}" for i in range(n)),
                       tuple(f"u{i}" for i in range(m)), np.zeros(n), np.zeros(m), position)
