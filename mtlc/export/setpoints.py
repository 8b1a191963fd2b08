"""Dense setpoints for offboard control: a CSV per vehicle at a fixed rate, in ENU (the
mission's frame) and in NED (PX4's and ArduPilot's local frame), from the plan's own dynamics
between its steps (:meth:`mtlc.export.flight.Flight.sample`)."""

from __future__ import annotations

import math

import numpy as np

from mtlc.export.flight import Flight

COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw",
           "north", "east", "down", "vnorth", "veast", "vdown", "anorth", "aeast", "adown",
           "yaw_ned")
# The planning models hold the heading: the body x axis points along ENU x (east), which is
# NED yaw pi/2 (yaw_ned = pi/2 - yaw).
YAW_ENU = 0.0


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """(east, north, up) rows -> (north, east, down)."""
    return np.c_[v[:, 1], v[:, 0], -v[:, 2]]


def setpoints_csv(flight: Flight, rate: float) -> tuple[str, int]:
    """The CSV text and its number of rows."""
    S = flight.sample(rate)
    yaw = np.full(len(S.t), YAW_ENU)
    table = np.c_[S.t, S.p, S.v, S.a, yaw, enu_to_ned(S.p), enu_to_ned(S.v), enu_to_ned(S.a),
                  math.pi / 2 - yaw]
    lines = [",".join(COLUMNS)]
    lines += [",".join(f"{x:.6f}" if i == 0 else f"{x:.9g}" for i, x in enumerate(row))
              for row in table]
    return "\n".join(lines) + "\n", len(table)


def write(job) -> None:
    from mtlc.export import file_stem

    for f in job.flights:
        text, rows = setpoints_csv(f, job.options.rate)
        job.put(f"{file_stem(f.name)}.setpoints.csv", text, f"{rows} rows at {job.options.rate:g} Hz")
