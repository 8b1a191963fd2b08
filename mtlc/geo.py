"""The mission's local frame on the globe: an ENU frame (x east, y north, z up) at a geodetic
origin, converted with pymap3d (WGS-84, no flat-earth approximation of ours).

The origin comes from the mission file (``origin LAT, LON, ALT``) or from ``--origin`` on the
command line, which wins. ``ALT`` is the origin's altitude as the flight stack counts it
(QGroundControl's home altitude is above mean sea level); local ``z`` adds to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# What a plausible place to fly from is: the Dead Sea shore to well above any UAV's ceiling
ALT_RANGE = (-1000.0, 10000.0)


@dataclass(frozen=True)
class Origin:
    lat: float  # degrees, WGS-84
    lon: float  # degrees
    alt: float  # metres

    def to_json(self) -> dict:
        return {"lat": self.lat, "lon": self.lon, "alt": self.alt}


def origin_problem(lat: float, lon: float, alt: float) -> tuple[int, str] | None:
    """(index of the bad component, why) when ``(lat, lon, alt)`` is not a place, else None."""
    for i, (v, lo, hi, what) in enumerate(((lat, -90.0, 90.0, "latitude"),
                                           (lon, -180.0, 180.0, "longitude"),
                                           (alt, *ALT_RANGE, "altitude"))):
        if not (np.isfinite(v) and lo <= v <= hi):
            unit = "m" if i == 2 else "deg"
            return i, f"the origin's {what} {v:g} {unit} is not in [{lo:g}, {hi:g}] {unit}"
    return None


def parse_origin(text: str) -> Origin:
    """``--origin LAT,LON,ALT`` (degrees, degrees, metres) -> :class:`Origin`."""
    from mtlc.errors import UsageError

    parts = [p.strip() for p in text.split(",")]
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise UsageError(f"--origin `{text}` is not LAT,LON,ALT",
                         hint="three numbers: degrees, degrees, metres, e.g. "
                              "--origin 47.397742,8.545594,488") from None
    problem = origin_problem(lat, lon, alt)
    if problem is not None:
        raise UsageError(f"--origin: {problem[1]}",
                         hint="--origin LAT,LON,ALT: latitude in [-90, 90], longitude in "
                              "[-180, 180] degrees, altitude in metres")
    return Origin(lat, lon, alt)


def to_geodetic(origin: Origin, enu) -> np.ndarray:
    """Local ENU points ``(k, 3)`` in metres -> ``(k, 3)`` of latitude, longitude (degrees) and
    altitude (metres, the origin's plus the local height over the ellipsoid)."""
    import pymap3d

    p = np.atleast_2d(np.asarray(enu, float))
    lat, lon, alt = pymap3d.enu2geodetic(p[:, 0], p[:, 1], p[:, 2],
                                         origin.lat, origin.lon, origin.alt)
    return np.column_stack([lat, lon, alt])


def to_local(origin: Origin, geodetic) -> np.ndarray:
    """The inverse of :func:`to_geodetic`."""
    import pymap3d

    g = np.atleast_2d(np.asarray(geodetic, float))
    e, n, u = pymap3d.geodetic2enu(g[:, 0], g[:, 1], g[:, 2], origin.lat, origin.lon, origin.alt)
    return np.column_stack([e, n, u])
