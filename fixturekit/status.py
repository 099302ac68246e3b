"""Status constants of a layout, as written in ``layouts.csv``.

Every layout that a study evaluates ends with exactly one status; rejected layouts keep a human
reason beside it. The order of :data:`STATUSES` is the order in which the checks decide: the first
failing check names the status.
"""

from __future__ import annotations

__all__ = [
    "ABOVE_P_MAX",
    "BLOCKS_MACHINING",
    "COLLIDES",
    "CROSSES_BASEPLATE",
    "DESCRIPTIONS",
    "NOT_CLOSED",
    "NO_ACCESS",
    "OK",
    "ON_BOUNDARY",
    "SOLVER_FAILED",
    "STATUSES",
    "TOO_CLOSE",
]

#: accessible, force-closure, within every constraint: the only status that is ranked
OK = "OK"
#: the contacts cannot resist every load (category a, b or c of the ray-shooting test)
NOT_CLOSED = "NOT_CLOSED"
#: |p - 1| <= boundary tolerance: on the boundary of force closure, not force-closure
ON_BOUNDARY = "ON_BOUNDARY"
#: every LP solver failed on this layout (never an exception)
SOLVER_FAILED = "SOLVER_FAILED"
#: a fixel body interferes with the part beyond its tip contact
COLLIDES = "COLLIDES"
#: a fixel cannot be inserted along its axis over its stroke (pocket, overhang)
NO_ACCESS = "NO_ACCESS"
#: two fixels closer than the minimum fixel-to-fixel clearance
TOO_CLOSE = "TOO_CLOSE"
#: a fixel (other than one standing on it) crosses the baseplate
CROSSES_BASEPLATE = "CROSSES_BASEPLATE"
#: a fixel stands in the tool-access corridor of a face kept free for machining
BLOCKS_MACHINING = "BLOCKS_MACHINING"
#: force-closure and accessible, but p exceeds the configured p_max
ABOVE_P_MAX = "ABOVE_P_MAX"

STATUSES = (
    OK,
    COLLIDES,
    NO_ACCESS,
    CROSSES_BASEPLATE,
    BLOCKS_MACHINING,
    TOO_CLOSE,
    SOLVER_FAILED,
    NOT_CLOSED,
    ON_BOUNDARY,
    ABOVE_P_MAX,
)

DESCRIPTIONS = {
    OK: "accessible force-closure layout",
    NOT_CLOSED: "the contacts cannot resist every load",
    ON_BOUNDARY: "on the boundary of force closure (p = 1 within tolerance)",
    SOLVER_FAILED: "every LP solver failed on this layout",
    COLLIDES: "a fixel body interferes with the part",
    NO_ACCESS: "a fixel cannot reach its contact along its axis",
    TOO_CLOSE: "two fixels are closer than the minimum clearance",
    CROSSES_BASEPLATE: "a fixel crosses the baseplate",
    BLOCKS_MACHINING: "a fixel stands in the tool corridor of a face kept free",
    ABOVE_P_MAX: "force-closure, but p is above the configured p_max",
}
