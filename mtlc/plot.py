"""Trajectory plots in the spirit of the paper's figures, drawn from the JSON result.

Left: the workspace in 3-D, every region drawn and coloured by the vehicle whose sub-tasks
use it (grey when shared, dark for obstacles), each vehicle's path coloured by sub-task and
a ring for every step spent waiting in hover; a sub-task planned with a clearance (or for
robustness) is wrapped in the tube of that radius, which the obstacles never enter. Right: altitude and speed over mission time
with sub-task boundaries. Both ``mtlc solve --plot`` and ``mtlc plot`` call :func:`plot`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from mtlc.errors import UsageError  # noqa: E402
from mtlc.geometry import piece_vertices  # noqa: E402

VEHICLE_COLOURS = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
FORMATS = {".png", ".svg", ".pdf"}


def _owners(result: dict) -> dict[str, set[str]]:
    owners: dict[str, set[str]] = {}

    def walk(tree, vehicle):
        if tree.get("op") == "in":
            owners.setdefault(tree["region"], set()).add(tree.get("vehicle", vehicle))
        for a in tree.get("args", []):
            walk(a, vehicle)

    for v in result["vehicles"]:
        for st in v["subtasks"]:
            walk(st["tree"], v["name"])
    return owners


def _piece_faces(A, b, lo, hi):
    """Faces of {p: A p <= b} within the workspace box, as lists of 3-D vertices."""
    pts = piece_vertices(A, b, lo, hi)
    if not len(pts):
        return []
    hull = ConvexHull(pts)
    return [pts[s] for s in hull.simplices]


def _speeds(vehicle: dict, P: np.ndarray, dt: float) -> np.ndarray:
    """Speed at each step: from the velocity states where the model has them (quadrotor,
    double integrator: `vx`, `vy`, `vz`), else the mean speed of the step after it from
    the positions (a `linear` model's states are whatever its matrices say)."""
    names = vehicle.get("state_names") or []
    axes = [names.index(a) for a in ("vx", "vy", "vz")[:P.shape[1]] if a in names]
    if len(axes) == P.shape[1]:
        return np.linalg.norm(np.array([r["state"] for r in vehicle["trajectory"]])[:, axes], axis=1)
    step = np.linalg.norm(np.diff(P, axis=0), axis=1) / dt
    return np.append(step, step[-1] if len(step) else 0.0)


def _flown(result: dict, name: str) -> dict | None:
    sim = result.get("simulation")
    return next((v for v in sim["vehicles"] if v["name"] == name), None) if sim else None


def subtask_margin(st: dict) -> float | None:
    """The clearance a sub-task's plan keeps, in metres: its required clearance, or the
    robustness it achieved when it maximized robustness; None for plain effort."""
    if st.get("objective_kind") == "clearance":
        return st.get("clearance")
    if st.get("objective_kind") == "robustness":
        return st.get("milp_robustness")
    return None


def _frame(P: np.ndarray):
    """Unit tangents and two normals along a polyline (rests reuse the last direction)."""
    T = np.gradient(P, axis=0) if len(P) > 1 else np.zeros_like(P)
    last = np.eye(P.shape[1])[0]
    for k in range(len(T)):
        n = np.linalg.norm(T[k])
        T[k] = last if n < 1e-9 else T[k] / n
        last = T[k]
    if P.shape[1] == 2:
        return T, np.c_[-T[:, 1], T[:, 0]], None
    ref = np.where(np.abs(T[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    N1 = np.cross(T, ref)
    N1 /= np.linalg.norm(N1, axis=1, keepdims=True)
    return T, N1, np.cross(T, N1)


def draw_tube(ax, P: np.ndarray, r: float, colour, three_d: bool) -> None:
    """The set of points within ``r`` of the path (drawn as a tube in 3-D, a band in 2-D)."""
    if r is None or r <= 0 or len(P) == 0:
        return
    _, N1, N2 = _frame(P)
    if three_d:
        th = np.linspace(0, 2 * np.pi, 17)
        ring = (np.cos(th)[None, :, None] * N1[:, None, :] + np.sin(th)[None, :, None] * N2[:, None, :])
        S = P[:, None, :] + r * ring
        ax.plot_surface(S[..., 0], S[..., 1], S[..., 2], color=colour, alpha=0.12,
                        linewidth=0, shade=False)
    else:
        from matplotlib.patches import Circle, Polygon
        band = np.vstack([P + r * N1, (P - r * N1)[::-1]])
        ax.add_patch(Polygon(band, facecolor=colour, alpha=0.15, edgecolor="none"))
        for q in (P[0], P[-1]):
            ax.add_patch(Circle(q, r, facecolor=colour, alpha=0.15, edgecolor="none"))


def plot(result: dict, path: str | Path) -> Path:
    """Draw the result (the dict of ``--json``) to ``path`` (.png, .svg or .pdf)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise UsageError(f"cannot draw to `{path.name}`", hint="use a .png, .svg or .pdf file name")
    lo = np.array(result["workspace"]["min"], float)
    hi = np.array(result["workspace"]["max"], float)
    three_d = len(lo) == 3
    fig = plt.figure(figsize=(16, 8))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.5, 1))
    ax = fig.add_subplot(grid[:, 0], projection="3d" if three_d else None)
    colour = {v["name"]: VEHICLE_COLOURS[i % len(VEHICLE_COLOURS)]
              for i, v in enumerate(result["vehicles"])}
    owners = _owners(result)
    obstacles = set(result.get("obstacles", []))
    for name, pieces in result["regions"].items():
        if name not in owners and name not in obstacles:
            continue
        if name in obstacles:
            face, alpha = "dimgray", 0.25
        else:
            who = owners[name]
            face, alpha = (colour[next(iter(who))] if len(who) == 1 else "gray"), 0.12
        for piece in pieces:
            if three_d:
                faces = _piece_faces(piece["A"], piece["b"], lo, hi)
                if faces:
                    ax.add_collection3d(Poly3DCollection(faces, facecolor=face, alpha=alpha,
                                                         edgecolor="none"))
                    c = np.mean(np.vstack(faces), axis=0)
            else:
                from matplotlib.patches import Polygon
                faces = _piece_faces(piece["A"], piece["b"], lo, hi)
                if not faces:
                    continue
                pts = np.unique(np.vstack(faces), axis=0)
                hull = ConvexHull(pts)
                ax.add_patch(Polygon(pts[hull.vertices], facecolor=face, alpha=alpha * 2))
                c = pts.mean(axis=0)
        if pieces and name not in obstacles and three_d:
            ax.text(*c, name, fontsize=8, color="black")
        elif pieces and name not in obstacles:
            ax.annotate(name, c, fontsize=8)
    ax2 = fig.add_subplot(grid[0, 1])
    ax3 = fig.add_subplot(grid[1, 1], sharex=ax2)
    dt = result["dt"]
    for v in result["vehicles"]:
        traj = v["trajectory"]
        if not traj:
            continue
        P = np.array([r["position"] for r in traj])
        names = [st["name"] for st in v["subtasks"]]
        # each vehicle in its own colour (as in the time plots), darker sub-task by sub-task:
        # two colour maps for every vehicle drew the second and third of a fleet alike
        base = np.array(matplotlib.colors.to_rgb(colour[v["name"]]))
        for i, st in enumerate(v["subtasks"]):
            seg = P[st["start_step"]:st["end_step"] + 1]
            c = tuple(base * (1.0 - 0.6 * i / max(len(names) - 1, 1)))
            ax.plot(*seg.T, color=c, lw=2, label=f"{v['name']}/{st['name']}")
            draw_tube(ax, seg, subtask_margin(st), c, three_d)  # the clearance it keeps
        # waiting: one ring per step spent hovering at (almost) rest
        speed = _speeds(v, P, dt)
        waiting = [i for i, r in enumerate(traj) if r["mode"] == "hover" and r["subtask"]
                   and speed[i] < 0.02]
        if waiting:
            W = P[waiting]
            ax.scatter(*W.T, s=[30 + 6 * j for j in range(len(W))], facecolors="none",
                       edgecolors=colour[v["name"]], linewidths=0.5)
        t = np.array([r["t"] for r in traj])
        if three_d:
            ax2.plot(t, P[:, 2], color=colour[v["name"]], label=v["name"])
        flown = _flown(result, v["name"])
        if flown is None:
            ax3.plot(t, speed, color=colour[v["name"]], label=v["name"])
        else:  # the flown path beside the plan, and its error against each sub-task's margin
            F = np.array([r["position"] for r in flown["trajectory"]])
            ax.plot(*F.T[:len(lo)], color="black", lw=0.8, ls="--", alpha=0.8)
            ax3.plot(t, np.linalg.norm(F - P, axis=1), color=colour[v["name"]],
                     label=f"{v['name']} flown off the plan")
            for st in flown["subtasks"]:
                plan_st = next(s for s in v["subtasks"] if s["name"] == st["name"])
                if st["planned_robustness"] is not None:
                    ax3.hlines(st["planned_robustness"], plan_st["start_step"] * dt,
                               plan_st["end_step"] * dt, color=colour[v["name"]], ls=":", lw=1.2)
        for st in v["subtasks"]:
            for a in (ax2, ax3):
                a.axvline(st["start_step"] * dt, color=colour[v["name"]], alpha=0.25, lw=0.8)
        if three_d:
            for st in v["subtasks"]:
                ax2.text(st["start_step"] * dt, 0.98, st["name"], fontsize=6,
                         transform=ax2.get_xaxis_transform(), color=colour[v["name"]],
                         rotation=90, va="top")
    if three_d:
        ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_zlim(lo[2], hi[2])
        ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.set_zlabel("z [m]")
        ax.set_box_aspect((hi - lo) / np.max(hi - lo))
        ax2.set_ylabel("altitude [m]")
    else:
        ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_aspect("equal")
        ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]")
        ax2.set_visible(False)
    flying = "simulation" in result
    ax.set_title(f"{result['mission']}: trajectories by sub-task (rings: steps waiting in hover"
                 + ("; dashed: flown on the nonlinear model)" if flying else ")"))
    _legend(ax, fontsize=6, loc="upper left", ncol=2)
    ax3.set_xlabel("mission time [s]")
    ax3.set_ylabel("tracking error [m] (dotted: each sub-task's planned margin)" if flying
                   else "speed [m/s]")
    _legend(ax3, fontsize=8)
    if three_d:
        _legend(ax2, fontsize=8)
    fig.tight_layout()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=130)
    except OSError as e:
        raise UsageError(f"cannot write {path}: {e.strerror or e}",
                         hint="choose a path in a folder you can write to") from None
    finally:
        plt.close(fig)
    return path


def _legend(ax, **kw) -> None:
    """The axes' legend, when it has anything labelled (a plan that failed before its first
    sub-task has no path: matplotlib would warn on stderr for an empty legend)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)
