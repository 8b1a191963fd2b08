"""Autopilot missions: QGroundControl's ``.plan`` and MAVLink's ``QGC WPL 110`` text format.

Both carry the same items (:func:`mission_items`): a take-off, waypoints, timed loiters where
the plan waits, and a landing. A mission item has no clock: the autopilot flies from one item
to the next at its cruise speed, so these files keep the plan's path (every straight segment
between two items within the tolerance of it) and its waits, not its timing. For a timed
flight use ``setpoints`` or ``crazyswarm``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from mtlc.export.flight import MIN_WAIT_SECONDS, Flight, chord_deviation, simplify
from mtlc.export.shapes import footprint
from mtlc.geo import Origin, to_geodetic

NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF = 16, 19, 21, 22
FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT = 0, 3
MAV_TYPE_QUADROTOR = 2
FIRMWARE = {"px4": 12, "ardupilot": 3}  # MAV_AUTOPILOT
NAN = float("nan")  # a yaw of NaN: keep the current heading (the plan does not turn)


@dataclass(frozen=True)
class Item:
    command: int
    params: tuple[float, float, float, float]
    position: np.ndarray  # local (x, y, z) in metres; z is sent relative to home


@dataclass(frozen=True)
class Mission:
    """One vehicle's items and how closely they follow its plan."""

    vehicle: str
    home: np.ndarray  # local position of the vehicle's start
    items: list[Item]
    deviation: float  # metres: the largest distance of the planned path from the items' path
    speed: float  # m/s: the plan's largest horizontal speed
    waits: int


def mission_items(flight: Flight, tolerance: float, rate: float) -> Mission:
    """The items that fly ``flight`` within ``tolerance`` metres (the planned path sampled at
    ``rate`` Hz; each waypoint's acceptance radius is the tolerance)."""
    S = flight.sample(rate)
    P, t = S.p, S.t
    idx = lambda k: int(np.searchsorted(t, k * flight.dt - 1e-9))  # noqa: E731
    end = idx(flight.last_active_step())
    modes = S.mode
    home = P[0].copy()
    items: list[Item] = []
    deviation = 0.0

    def horizontal_span(i, j, centre):
        return float(np.max(np.linalg.norm(P[i:j + 1, :2] - centre[:2], axis=1)))

    # take-off: straight up from the start while the plan stays over it
    first = 0
    if modes[0] == "takeoff":
        last_to = 0
        while last_to + 1 <= end and modes[last_to + 1] == "takeoff":
            last_to += 1
        first = 0
        while first + 1 <= last_to and horizontal_span(0, first + 1, home) <= tolerance:
            first += 1
        deviation = max(deviation, horizontal_span(0, first, home))
        items.append(Item(NAV_TAKEOFF, (0.0, 0.0, 0.0, NAN),
                          np.array([home[0], home[1], P[first, 2]])))
    # landing: straight down onto the final point once the plan is over it
    last = end
    land = modes[end] == "land"
    if land:
        first_land = end
        while first_land - 1 > first and modes[first_land - 1] == "land":
            first_land -= 1
        while last - 1 >= max(first_land, first) and horizontal_span(last - 1, end, P[end]) <= tolerance:
            last -= 1
        deviation = max(deviation, horizontal_span(last, end, P[end]))
    # waypoints between take-off, waits and landing
    cuts = []
    for k0, k1 in flight.waits(tolerance):  # the parts of each wait after take-off, before landing
        i0, i1 = max(idx(k0), first), min(idx(k1), last)
        if t[i1] - t[i0] >= MIN_WAIT_SECONDS - 1e-9:
            cuts.append((i0, i1))
    starts = [first] + [i1 for _, i1 in cuts]
    stops = [i0 for i0, _ in cuts] + [last]
    # where the vehicle is when each stretch begins: over the start after the take-off, at
    # the loiter point after a loiter
    anchors = [items[-1].position if items else None] + [P[i0] for i0, _ in cuts]
    for n, (a, b) in enumerate(zip(starts, stops)):
        keep = simplify(P, a, b, tolerance, anchors[n])
        for i, j in zip(keep, keep[1:]):
            deviation = max(deviation, chord_deviation(P, i, j, anchors[n] if i == a else None))
        keep = keep[1:]  # the segment starts where the take-off, a loiter or the start left it
        items += [Item(NAV_WAYPOINT, (0.0, tolerance, 0.0, NAN), P[i].copy()) for i in keep]
        if n < len(cuts):
            i0, i1 = cuts[n]
            items.append(Item(NAV_LOITER_TIME, (round(float(t[i1] - t[i0]), 6), 0.0, 0.0, NAN),
                              P[i0].copy()))
            deviation = max(deviation, float(np.max(np.linalg.norm(P[i0:i1 + 1] - P[i0], axis=1))))
    if land:
        items.append(Item(NAV_LAND, (0.0, 0.0, 0.0, NAN), P[end].copy()))
    if not items:  # a plan that never moves: one waypoint where it is
        items.append(Item(NAV_WAYPOINT, (0.0, tolerance, 0.0, NAN), P[end].copy()))
    speed = float(np.max(np.linalg.norm(S.v[:, :2], axis=1))) if len(S.v) else 0.0
    return Mission(flight.name, home, items, deviation, speed, len(cuts))


def _geodetic(origin: Origin, mission: Mission):
    """(home lat, lon, AMSL alt), and per item (lat, lon, altitude relative to home)."""
    pts = np.array([mission.home] + [it.position for it in mission.items])
    geo = to_geodetic(origin, pts)
    rel = [float(it.position[2] - mission.home[2]) for it in mission.items]
    return geo[0], [(g[0], g[1], r) for g, r in zip(geo[1:], rel)]


def _json_number(v: float):
    return None if isinstance(v, float) and math.isnan(v) else v


def qgc_plan(mission: Mission, origin: Origin, fences: list[np.ndarray], firmware: str) -> dict:
    """A QGroundControl plan (file format version 1, mission version 2)."""
    home, where = _geodetic(origin, mission)
    items = []
    for n, (it, (lat, lon, alt)) in enumerate(zip(mission.items, where), 1):
        items.append({"type": "SimpleItem", "autoContinue": True, "command": it.command,
                      "doJumpId": n, "frame": FRAME_GLOBAL_RELATIVE_ALT,
                      "params": [_json_number(p) for p in it.params]
                      + [float(lat), float(lon), round(alt, 4)]})
    polygons = []
    for ring in fences:
        geo = to_geodetic(origin, np.c_[ring, np.zeros(len(ring))])
        polygons.append({"inclusion": False, "version": 1,
                         "polygon": [[float(g[0]), float(g[1])] for g in geo]})
    speed = max(round(mission.speed, 2), 0.1)
    return {
        "fileType": "Plan", "version": 1, "groundStation": "mtlc",
        "mission": {"version": 2, "firmwareType": FIRMWARE[firmware],
                    "vehicleType": MAV_TYPE_QUADROTOR, "globalPlanAltitudeMode": 1,
                    "cruiseSpeed": speed, "hoverSpeed": speed, "items": items,
                    "plannedHomePosition": [float(home[0]), float(home[1]), round(float(home[2]), 4)]},
        "geoFence": {"version": 2, "circles": [], "polygons": polygons},
        "rallyPoints": {"version": 2, "points": []},
    }


def wpl_text(mission: Mission, origin: Origin) -> str:
    """MAVLink's plain-text mission: ``QGC WPL 110``, row 0 the home position (absolute
    altitude), then the items with altitudes relative to home; tab-separated."""
    home, where = _geodetic(origin, mission)
    rows = ["QGC WPL 110",
            _wpl_row(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0), home)]
    for n, (it, g) in enumerate(zip(mission.items, where), 1):
        rows.append(_wpl_row(n, 0, FRAME_GLOBAL_RELATIVE_ALT, it.command, it.params, g))
    return "\n".join(rows) + "\n"


def _wpl_row(index, current, frame, command, params, geo) -> str:
    fields = [str(index), str(current), str(frame), str(command)]
    fields += ["nan" if math.isnan(p) else f"{p:.8g}" for p in params]
    fields += [f"{geo[0]:.10f}", f"{geo[1]:.10f}", f"{geo[2]:.4f}", "1"]
    return "\t".join(fields)


def fence_rings(doc: dict) -> tuple[list[np.ndarray], list[str]]:
    """The obstacles' pieces that are vertical prisms over the whole flight altitude, as
    horizontal rings (a geofence has no altitude), and a note per obstacle left partly out."""
    lo, hi = doc["workspace"]["min"], doc["workspace"]["max"]
    rings, notes = [], []
    for name in doc["obstacles"]:
        pieces = [fp for fp in (footprint(p, lo, hi) for p in doc["regions"][name]) if fp]
        prisms = [fp.polygon for fp in pieces if fp.prism]
        rings += prisms
        if len(prisms) < len(pieces):
            notes.append(f"obstacle {name}: {len(prisms)} of its {len(pieces)} pieces are in the "
                         f"geofence; the others do not span the whole flight altitude")
    return rings, notes


def dumps_plan(plan: dict) -> str:
    return json.dumps(plan, indent=4, allow_nan=False) + "\n"


def _mission(job, flight) -> Mission:
    return job.shared(("mission", flight.name), lambda: mission_items(
        flight, job.options.tolerance, job.options.rate))


def _note(ms: Mission) -> str:
    from mtlc.export import plural

    return (f"{plural(len(ms.items), 'item')}, {plural(ms.waits, 'loiter')}, path within "
            f"{ms.deviation * 1000:.1f} mm of the plan")


def write_qgc(job) -> None:
    from mtlc.export import file_stem, plural

    rings, notes = fence_rings(job.doc)
    for f in job.flights:
        ms = _mission(job, f)
        plan = qgc_plan(ms, job.origin, rings, job.options.firmware)
        job.put(f"{file_stem(f.name)}.plan", dumps_plan(plan),
                _note(ms) + (f"; {plural(len(rings), 'geofence polygon')}" if rings else ""))
    for n in notes:
        job.note(n)


def write_wpl(job) -> None:
    from mtlc.export import file_stem

    for f in job.flights:
        ms = _mission(job, f)
        job.put(f"{file_stem(f.name)}.waypoints", wpl_text(ms, job.origin), _note(ms))
