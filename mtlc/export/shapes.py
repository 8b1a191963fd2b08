"""Regions as map shapes: the horizontal footprint of a convex piece, and whether a piece is
a vertical prism over the whole flight altitude (what a 2-D geofence can say exactly)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from mtlc.geometry import piece_vertices

_FLAT = 1e-9


@dataclass(frozen=True)
class Footprint:
    polygon: np.ndarray  # (k, 2) x, y, counter-clockwise, not closed
    z: tuple[float, float]  # the piece's altitude range (0, 0 in a 2-D workspace)
    prism: bool  # every face vertical or horizontal, spanning the workspace's whole height


def footprint(piece: dict, lo, hi) -> Footprint | None:
    """The piece ``{p : A p <= b}`` of a result file, cut to the workspace ``[lo, hi]``,
    seen from above; None when it has no interior there."""
    A = np.asarray(piece["A"], float)
    pts = piece_vertices(A, piece["b"], lo, hi)
    if not len(pts):
        return None
    xy = pts[:, :2]
    hull = ConvexHull(xy)
    poly = xy[hull.vertices]  # scipy orders 2-D hull vertices counter-clockwise
    if len(lo) < 3:
        return Footprint(poly, (0.0, 0.0), True)
    z = (float(pts[:, 2].min()), float(pts[:, 2].max()))
    upright = all(abs(r[2]) < _FLAT or np.hypot(r[0], r[1]) < _FLAT for r in A)
    full = z[0] <= lo[2] + 1e-9 and z[1] >= hi[2] - 1e-9
    return Footprint(poly, z, upright and full)
