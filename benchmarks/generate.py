"""Generated rescue missions for the scaling benchmark (benchmarks/run.py).

``rescue(vehicles=k)`` stacks copies of the rescue block of missions/rescue.mtl along y:
block j is the wall with its own window E_j and its own two objects, served by two
vehicles exactly as q1 and q2 serve the paper's; an odd last vehicle serves only the
southern object. Priorities form one chain over all vehicles (v1 > v2 > ... ), and the
second vehicle of every block waits at its D until the first has left its C, as q2 does.

``window_steps`` sets the timestep so that each 10 s sub-task window has that many steps
(5 s windows get half); ``pillars`` adds full-height 0.3 m box obstacles along the southern
and northern edges of every block, where sub-tasks' reachable sets overlap them without
blocking the way.

``crossing(vehicles=k)`` is a fleet that must interact: one full-height wall, two windows
in it, both exclusive, and k vehicles (k even) taking off on both sides, each crossing to a
pad on the other side by either window and landing there, with minimum separation. Every
crossing competes with the others for the windows and for room around them.
"""

from __future__ import annotations

import math

BLOCK = 10.0  # metres of y per block


def _box(x, y, z=None) -> str:
    s = f"box [{x[0]:g}, {x[1]:g}] x [{y[0]:g}, {y[1]:g}]"
    return s + (f" x [{z[0]:g}, {z[1]:g}]" if z else "")


def rescue(vehicles: int = 2, window_steps: int = 50, pillars: int = 0) -> str:
    """The text of a generated mission (module docstring)."""
    blocks = math.ceil(vehicles / 2)
    if window_steps % 2:
        raise ValueError("window_steps must be even (5 s windows get half)")
    lines = [f"mission rescue_{vehicles}v_{window_steps}n_{pillars}p", "",
             f"workspace [0, 10] x [0, {BLOCK * blocks:g}] x [0, 3]",
             f"timestep {window_steps / 10:g} Hz", "",
             "settings {", "    horizon 30 steps", "    min_separation 0.5 m",
             "    time_limit 60 s", "}", "",
             f"region W = {_box((4.8, 5.2), (0, BLOCK * blocks), (0, 3))}"]
    windows = []
    for j in range(blocks):
        oy = BLOCK * j
        lines.append(f"region E{j} = {_box((4.5, 5.5), (oy + 4.4, oy + 5.6), (1, 2))}")
        windows.append(f"E{j}")
    lines += ["region O = W - (" + " | ".join(windows) + ")", "obstacle O",
              "exclusive " + ", ".join(windows)]
    obstacles = []
    for j in range(blocks):
        oy = BLOCK * j
        for i in range(pillars):
            x = 1.0 + (8.0 * (i + 0.5) / pillars)
            if 4.4 < x < 5.6:  # keep the wall's neighbourhood to the wall
                x += 0.9
            y = oy + (1.0 if i % 2 == 0 else 9.0)
            name = f"P{j}_{i}"
            lines.append(f"region {name} = {_box((x - 0.15, x + 0.15), (y - 0.15, y + 0.15), (0, 3))}")
            obstacles.append(name)
    if obstacles:
        lines.append("region P = " + " | ".join(obstacles))
        lines.append("obstacle P")
        avoid = "always not in O and always not in P"
    else:
        avoid = "always not in O"
    lines += ["", "model quad = quadrotor {", "    automaton standard", "    mass 0.5 kg",
              "    inertia (0.0023, 0.0023, 0.004) kg*m^2", "    gravity 9.81 m/s^2",
              "    max_thrust 9.81 N", "    max_torque 0.1 N*m",
              "    mode steer { max_speed 0.5 m/s  max_tilt 15 deg }", "}", ""]
    names = []
    for k in range(vehicles):
        j, second = divmod(k, 2)
        oy = BLOCK * j
        s = -1 if second else 1  # the northern vehicle mirrors the southern one about y = 5
        cy = oy + 5

        def yr(a, b):
            lo, hi = sorted((cy + s * (a - 5), cy + s * (b - 5)))
            return (lo, hi)

        v = f"v{k + 1}"
        names.append(v)
        A, C, F, H, D = f"A{k}", f"C{k}", f"F{k}", f"H{k}", f"D{k}"
        lines += [f"region {A} = {_box((2, 3), yr(2.5, 3.5))}",
                  f"region {A}' = {A} at altitude [1.3, 1.7]",
                  f"region {F} = {_box((6.2, 7.0), yr(3.4, 4.2))}",
                  f"region {F}' = {F} at altitude [0.0, 0.3]",
                  f"region {H} = {_box((3.4, 4.2), yr(2.2, 3.0))}"]
        if second:
            lines.append(f"region {D} = {_box((3.5, 4.3), yr(3.8, 4.6))}")
        else:
            lines.append(f"region {C} = {_box((3.5, 4.3), yr(3.8, 4.6))}")
        sy = cy + s * (3.0 - 5)
        lines += [f"vehicle {v} : quad {{", f"    start (2.5, {sy:g}, 0.0)",
                  f"    task T{k}  : takeoff {{ always in {A} and eventually [0, 5 s] in {A}' }}"]
        if second:
            first = f"v{k}"
            lines += [f"    task S{k} : steer {{ eventually [0, 5 s] in {D} and {avoid}",
                      f"                      end in {D} }}",
                      f"    task W{k} : hover {{ always in {D} until not {first} in C{k - 1}",
                      "                      horizon 8 s }"]
        else:
            lines += [f"    task S{k} : steer {{ eventually [0, 5 s] in {C} and {avoid}",
                      f"                      end in {C} }}"]
        lines += [f"    task I{k} : steer {{ eventually [0, 10 s] in {F} and {avoid} }}",
                  f"    task G{k} : grasp {{ always in {F} and eventually [0, 10 s] in {F}' }}",
                  f"    task B{k} : steer {{ eventually [0, 10 s] in {H} and {avoid} }}",
                  f"    task L{k} : land {{ always in {H} }}", "}", ""]
    if len(names) > 1:
        lines.append("priority " + " > ".join(names))
    return "\n".join(lines) + "\n"


def crossing(vehicles: int = 4, deadline: float = 20.0) -> str:
    """The text of an interacting fleet (module docstring): ``vehicles`` even, half start
    west of the wall and land east of it, half the other way round; the crossing's
    ``eventually`` has ``deadline`` seconds."""
    if vehicles < 2 or vehicles % 2:
        raise ValueError("an even number of vehicles, at least 2")
    per_side = vehicles // 2
    lines = [f"mission crossing_{vehicles}v", "", "workspace [0, 10] x [0, 10] x [0, 3]",
             "timestep 5 Hz", "",
             "settings {", "    min_separation 0.5 m", "    solver cbc", "    time_limit 60 s",
             "}", "",
             f"region W  = {_box((4.8, 5.2), (0, 10), (0, 3))}",
             f"region E1 = {_box((4.5, 5.5), (2.4, 3.6), (1, 2))}",
             f"region E2 = {_box((4.5, 5.5), (6.4, 7.6), (1, 2))}",
             "region O  = W - (E1 | E2)", "obstacle O", "exclusive E1, E2", "",
             "model quad = quadrotor {", "    automaton standard", "    mass 0.5 kg",
             "    inertia (0.0023, 0.0023, 0.004) kg*m^2", "    gravity 9.81 m/s^2",
             "    max_thrust 9.81 N", "    max_torque 0.1 N*m",
             "    mode steer { max_speed 0.5 m/s  max_tilt 15 deg }", "}", ""]
    names = []
    for k in range(vehicles):
        side, i = divmod(k, per_side)  # side 0 starts west, 1 east; interleaved priorities
        y = 10.0 * (i + 0.5) / per_side
        x0, x1 = (2.0, 8.0) if side == 0 else (8.0, 2.0)
        v = f"v{k + 1}"
        names.append(v)
        P, G = f"P{k}", f"G{k}"
        lines += [f"region {P} = {_box((x0 - 0.4, x0 + 0.4), (y - 0.4, y + 0.4))}",
                  f"region {P}' = {P} at altitude [1.3, 1.7]",
                  f"region {G} = {_box((x1 - 0.4, x1 + 0.4), (y - 0.4, y + 0.4), (1.3, 1.7))}",
                  f"region {G}0 = {_box((x1 - 0.4, x1 + 0.4), (y - 0.4, y + 0.4))}",
                  f"vehicle {v} : quad {{", f"    start ({x0:g}, {y:g}, 0.0)",
                  f"    task up{k}    : takeoff {{ always in {P} and eventually [0, 5 s] in {P}' }}",
                  f"    task cross{k} : steer   {{ eventually [0, {deadline:g} s] in {G} and "
                  "always not in O }",
                  f"    task down{k}  : land    {{ always in {G}0 }}", "}", ""]
    order = [names[i // 2 + (i % 2) * per_side] for i in range(vehicles)]
    lines.append("priority " + " > ".join(order))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=2)
    ap.add_argument("--window-steps", type=int, default=50)
    ap.add_argument("--pillars", type=int, default=0)
    a = ap.parse_args()
    print(rescue(a.vehicles, a.window_steps, a.pillars), end="")
