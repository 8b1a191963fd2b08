"""The plan on a map: a GeoJSON (RFC 7946) FeatureCollection with one LineString per vehicle
(longitude, latitude, altitude at every plan step) and every region as a MultiPolygon of its
pieces' footprints, with names and altitude ranges as properties."""

from __future__ import annotations

import numpy as np

from mtlc.export.flight import Flight
from mtlc.export.shapes import footprint
from mtlc.geo import Origin, to_geodetic


def _lonlat(origin: Origin, pts: np.ndarray, altitude: bool) -> list:
    g = to_geodetic(origin, pts)
    if altitude:
        return [[float(b), float(a), round(float(h), 4)] for a, b, h in g]
    return [[float(b), float(a)] for a, b, _ in g]


def feature_collection(doc: dict, flights: list[Flight], origin: Origin) -> dict:
    lo, hi = doc["workspace"]["min"], doc["workspace"]["max"]
    features = []
    for f in flights:
        S = f.sample()
        features.append({"type": "Feature",
                         "geometry": {"type": "LineString",
                                      "coordinates": _lonlat(origin, S.p, altitude=True)},
                         "properties": {"kind": "vehicle", "name": f.name,
                                        "duration_s": round(f.duration, 6),
                                        "subtasks": [st["name"] for st in f.subtasks]}})
    for name, pieces in doc["regions"].items():
        rings, altitudes = [], []
        for piece in pieces:
            fp = footprint(piece, lo, hi)
            if fp is None:
                continue
            ring = np.c_[fp.polygon, np.zeros(len(fp.polygon))]
            coords = _lonlat(origin, ring, altitude=False)
            rings.append([coords + [coords[0]]])  # RFC 7946: closed, counter-clockwise
            altitudes.append([round(fp.z[0], 6), round(fp.z[1], 6)])
        if not rings:
            continue
        features.append({"type": "Feature",
                         "geometry": {"type": "MultiPolygon", "coordinates": rings},
                         "properties": {"kind": "obstacle" if name in doc["obstacles"] else "region",
                                        "name": name, "exclusive": name in doc["exclusive"],
                                        "altitudes": altitudes}})
    return {"type": "FeatureCollection", "name": doc["mission"], "features": features}


def write(job) -> None:
    import json

    from mtlc.export import file_stem, plural

    fc = feature_collection(job.doc, job.flights, job.origin)
    n = len(job.flights)
    job.put(f"{file_stem(job.doc['mission'])}.geojson", json.dumps(fc, allow_nan=False) + "\n",
            f"{plural(n, 'path')}, {plural(len(fc['features']) - n, 'region')}")
