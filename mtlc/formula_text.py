"""A formula as the user wrote it, for messages: its source text where the mission has
one, else printed from the model (``part_str``)."""

from __future__ import annotations

from mtlc.model import Formula, Mission, Op


def part_text(part: Formula, mission: Mission) -> str:
    """The part as the user wrote it, or printed from the model when there is no source."""
    if mission.source is not None and part.span is not None and part.span.line:
        from mtlc.checker import _source_text
        text = _source_text(mission.source.text, part.span)
        if text:
            return text
    return part_str(part, mission.dt)


def part_str(f: Formula, dt: float) -> str:
    op = f.op
    if op is Op.IN:
        return f"in {f.region}" if f.vehicle is None else f"{f.vehicle} in {f.region}"
    if op in (Op.TRUE, Op.FALSE):
        return op.value
    iv = ""
    if op in (Op.EVENTUALLY, Op.ALWAYS, Op.UNTIL) and not (f.lo == 0 and f.hi is None):
        hi = "inf" if f.hi is None else f"{f.hi * dt:g}"
        iv = f"[{f.lo * dt:g}, {hi} s] "
    args = [part_str(a, dt) for a in f.args]
    args = [f"({a})" if " " in a and not a.startswith("in ") else a for a in args]
    if op in (Op.NOT, Op.NEXT):
        return f"{op.value} {args[0]}"
    if op in (Op.EVENTUALLY, Op.ALWAYS):
        return f"{op.value} {iv}{args[0]}"
    if op is Op.UNTIL:
        return f"{args[0]} until {iv}{args[1]}"
    return f" {op.value} ".join(args)
