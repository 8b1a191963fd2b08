"""Geometric tracking control on SE(3) (Lee, Leok & McClamroch, CDC 2010).

Position loop: the desired force ``F = -k_x e_x - k_v e_v + m (g e3 + a_d)``; the thrust is
its component along the body axis, ``f = F . R e3``. The feed-forward ``m (g e3 + a_d)`` is
the planned thrust: the plan's acceleration comes from its linear model, whose vertical
dynamics are exactly ``m (g + a_z) = f`` at level attitude. Attitude loop: ``R_d`` has its
third axis along ``F`` and its first axis in the plane of the heading (yaw 0, which the
plan holds), and

    e_R = vee(R_d^T R - R^T R_d) / 2,    e_W = W - R^T R_d W_d,
    M   = -k_R e_R - k_W e_W + W x J W,

with ``W_d`` the plan's own body rates. The term of Lee et al. with the derivative of
``W_d`` is left out: the plan's rates change slowly next to the attitude loop.

Gains come from the model, not from any mission (:func:`gains`): the attitude loop is as
fast as the torque limit allows at the largest tilt the plan may command, ``w_R =
sqrt(tau_max / (J theta_max))`` (a tilt error of theta_max then asks for exactly tau_max),
the position loop :data:`LOOP_RATIO` times slower (time-scale separation of the cascade),
both critically damped. docs/simulation.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mtlc.plant import Body

LOOP_RATIO = 5.0  # attitude bandwidth / position bandwidth
# Without a torque limit the attitude loop gets this bandwidth (rad/s): a typical flight
# controller's attitude loop, well inside a 200 Hz update.
DEFAULT_ATTITUDE_RAD_S = 15.0


@dataclass(frozen=True)
class Gains:
    kx: float  # N/m
    kv: float  # N s/m
    kR: tuple[float, float, float]  # N m/rad
    kW: tuple[float, float, float]  # N m s/rad
    w_position: float  # rad/s, the position loop's natural frequency
    w_attitude: float  # rad/s

    def to_json(self) -> dict:
        return {"kx": self.kx, "kv": self.kv, "kR": list(self.kR), "kW": list(self.kW),
                "position_rad_s": self.w_position, "attitude_rad_s": self.w_attitude}


def gains(body: Body, max_tilt: float) -> Gains:
    """Critically damped gains from the vehicle's mass, inertia, roll/pitch torque limit and
    the largest tilt its plan may command (radians)."""
    J = (body.inertia[0], body.inertia[4], body.inertia[8])
    tau = body.max_torque
    if math.isfinite(tau[0]) and math.isfinite(tau[1]):
        w_att = math.sqrt(min(tau[0] / J[0], tau[1] / J[1]) / max_tilt)
    else:
        w_att = DEFAULT_ATTITUDE_RAD_S
    w_pos = w_att / LOOP_RATIO
    return Gains(body.mass * w_pos ** 2, 2 * body.mass * w_pos,
                 tuple(j * w_att ** 2 for j in J), tuple(2 * j * w_att for j in J), w_pos, w_att)


def control(b: Body, g: Gains, s, p_d, v_d, a_d, w_d) -> tuple[float, tuple]:
    """Thrust and torques that track ``(p_d, v_d, a_d)`` and the body rates ``w_d`` from the
    (measured) state ``s``, computed with the planner's parameters ``b``."""
    m = b.mass
    Fx = -g.kx * (s[0] - p_d[0]) - g.kv * (s[3] - v_d[0]) + m * a_d[0]
    Fy = -g.kx * (s[1] - p_d[1]) - g.kv * (s[4] - v_d[1]) + m * a_d[1]
    Fz = -g.kx * (s[2] - p_d[2]) - g.kv * (s[5] - v_d[2]) + m * (b.gravity + a_d[2])
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = s[6:15]
    f = Fx * r02 + Fy * r12 + Fz * r22
    n = math.sqrt(Fx * Fx + Fy * Fy + Fz * Fz) or 1e-9
    b3 = (Fx / n, Fy / n, Fz / n)
    # b2 = b3 x heading (1, 0, 0), normalized; b1 = b2 x b3
    b2 = (0.0, b3[2], -b3[1])
    nb = math.hypot(b2[1], b2[2]) or 1e-9
    b2 = (0.0, b2[1] / nb, b2[2] / nb)
    b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])
    Rd = ((b1[0], b2[0], b3[0]), (b1[1], b2[1], b3[1]), (b1[2], b2[2], b3[2]))
    Rm = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
    # E = Rd^T R; e_R = vee(E - E^T) / 2
    E = [[sum(Rd[k][i] * Rm[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    eR = (0.5 * (E[2][1] - E[1][2]), 0.5 * (E[0][2] - E[2][0]), 0.5 * (E[1][0] - E[0][1]))
    # R^T Rd W_d = E^T W_d
    wr = [sum(E[k][i] * w_d[k] for k in range(3)) for i in range(3)]
    wx, wy, wz = s[15], s[16], s[17]
    J = b.inertia
    Jw = (J[0] * wx + J[1] * wy + J[2] * wz, J[3] * wx + J[4] * wy + J[5] * wz,
          J[6] * wx + J[7] * wy + J[8] * wz)
    gyro = (wy * Jw[2] - wz * Jw[1], wz * Jw[0] - wx * Jw[2], wx * Jw[1] - wy * Jw[0])
    M = tuple(-g.kR[i] * eR[i] - g.kW[i] * (s[15 + i] - wr[i]) + gyro[i] for i in range(3))
    return f, M
