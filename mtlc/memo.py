"""The geometry and reachability answers one mission asks for again and again, memoized.

A :class:`Memo` lives with one mission (the Composer or the monolithic build makes one and
hands it down), so nothing in memory outlives it: there is no module-level cache. Keys are values
(the polytopes' bytes, margins, steps); answers are immutable (tuples of polytopes, bools,
floats) or copied on the way out (arrays), so no caller can change what a later one reads.
The per-mode bounds are also kept between runs (mtlc.cache): the one thing that outlives a
mission, a pure function of the mode's arrays.
"""

from __future__ import annotations

import numpy as np

from mtlc import geometry, reach
from mtlc.cache import Bounds
from mtlc.geometry import Polytope, Region


def _mode_arrays(mode) -> list:
    """Every array of a mode the per-mode bounds read: its model (continuous, if it has
    one), its position axes, its input box and its invariant's phases."""
    m = mode.dynamics
    out = [np.array(m.position, float), mode.du_lo, mode.du_hi]
    out += [a for a in (m.A, m.B, m.c) if a is not None]
    for G, h in mode.phases:
        out += [G, h]
    return out


def _key(*polys: Polytope) -> tuple:
    return tuple((p.A.tobytes(), p.b.tobytes(), p.A.shape) for p in polys)


class Memo:
    """Memoized :mod:`mtlc.geometry`, :func:`mtlc.reach.max_step` and
    :func:`mtlc.reach.max_shift` for one mission."""

    def __init__(self):
        self._cells: dict = {}
        self._apart: dict = {}
        self._disjoint: dict = {}
        self._depth: dict = {}
        self._box: dict = {}
        self._step: dict = {}
        self._chord: dict = {}
        self._points: dict = {}
        self._shift: dict = {}
        self._kept = Bounds()  # the per-mode bounds earlier runs kept (mtlc.cache)

    def outside_cells(self, region: Region, bounds: Polytope, margin: float):
        key = (_key(*region.pieces), _key(bounds), margin)
        if key not in self._cells:
            self._cells[key] = geometry.outside_cells(region, bounds, margin)
        return self._cells[key]

    def cells_apart(self, P: Polytope, Q: Polytope, step, bounds: Polytope, margin: float) -> bool:
        step = np.asarray(step, float)
        key = (_key(P, Q, bounds), step.tobytes(), margin)
        if key not in self._apart:
            self._apart[key] = geometry.cells_apart(P, Q, step, bounds, margin)
        return self._apart[key]

    def disjoint(self, P: Polytope, Q: Polytope, bounds: Polytope, margin_p: float,
                 margin_q: float) -> bool:
        key = (_key(P, Q, bounds), margin_p, margin_q)
        if key not in self._disjoint:
            self._disjoint[key] = geometry.disjoint(P, Q, bounds, margin_p, margin_q)
        return self._disjoint[key]

    def depth(self, P: Polytope, lo, hi) -> float:
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        key = (_key(P), lo.tobytes(), hi.tobytes())
        if key not in self._depth:
            self._depth[key] = geometry.depth(P, lo, hi)
        return self._depth[key]

    def bounding_box(self, region: Region, bounds: Polytope) -> tuple[np.ndarray, np.ndarray]:
        key = (_key(*region.pieces), _key(bounds))
        if key not in self._box:
            self._box[key] = geometry.bounding_box(region, bounds)
        lo, hi = self._box[key]
        return lo.copy(), hi.copy()

    def chord(self, mode, dt: float) -> np.ndarray:
        """:func:`mtlc.milp.chord_deviation` per mode (zeros where it has no bound)."""
        from mtlc.milp import chord_deviation

        model = mode.dynamics
        key = (model.Ad.tobytes(), mode.du_lo.tobytes(), mode.du_hi.tobytes(), dt,
               tuple((G.tobytes(), h.tobytes()) for G, h in mode.phases))
        if key not in self._chord:
            inputs = _mode_arrays(mode) + [dt]
            found, d = self._kept.get(chord_deviation, inputs)
            if not found:
                d = chord_deviation(mode, dt)
                self._kept.put(chord_deviation, inputs, d)
            self._chord[key] = np.zeros(len(model.position)) if d is None else d
        return self._chord[key].copy()

    def control_points(self, model, dt: float, a) -> list[np.ndarray] | None:
        """:func:`mtlc.milp.face_control_points` per model, step and face normal."""
        from mtlc.milp import face_control_points

        a = np.asarray(a, float)
        key = (model.Ad.tobytes(), model.Bd.tobytes(), model.cd.tobytes(), dt, a.tobytes())
        if key not in self._points:
            self._points[key] = face_control_points(model, dt, a)
        pts = self._points[key]
        return None if pts is None else [w.copy() for w in pts]

    def max_step(self, model, mode) -> np.ndarray:
        key = (model.Ad.tobytes(), model.Bd.tobytes(), model.cd.tobytes(),
               mode.du_lo.tobytes(), mode.du_hi.tobytes(),
               tuple((G.tobytes(), h.tobytes()) for G, h in mode.phases))
        if key not in self._step:
            inputs = _mode_arrays(mode) + [model.Ad, model.Bd, model.cd]
            found, step = self._kept.get(reach.max_step, inputs)
            if not found or step is None:
                step = reach.max_step(model, mode)
                self._kept.put(reach.max_step, inputs, step)
            self._step[key] = step
        return self._step[key].copy()

    def max_shift(self, model, mode, steps: int, rest_end: bool, threads: int = 1,
                  by: int | None = None) -> np.ndarray:
        """:func:`mtlc.reach.max_shift`, kept between runs as the other per-mode bounds."""
        if by is not None and not rest_end:
            steps, by = min(by, steps), None  # (the same bound: one entry)
        inputs = _mode_arrays(mode) + [model.Ad, model.Bd, model.cd, steps, float(rest_end),
                                       -1 if by is None else by]
        key = tuple(np.ascontiguousarray(a, float).tobytes() for a in inputs)
        if key not in self._shift:
            found, shift = self._kept.get(reach.max_shift, inputs)
            if not found or shift is None:
                shift = reach.max_shift(model, mode, steps, rest_end, threads, by)
                self._kept.put(reach.max_shift, inputs, shift)
            self._shift[key] = np.asarray(shift, float).reshape(len(model.position), 2)
        return self._shift[key].copy()
