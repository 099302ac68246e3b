"""The schema of the study tables: documented columns of layouts.csv, contacts.csv, faces.csv.

Computation (:mod:`fixturekit.study`) builds DataFrames with these columns first, in this order,
then any extras; the writers and readers in :mod:`fixturekit.report` use the same dtypes.
"""

from __future__ import annotations

__all__ = ["CONTACT_COLUMNS", "FACE_COLUMNS", "GIVEN_CONTACT_COLUMNS", "LAYOUT_COLUMNS", "LAYOUT_EXTRAS"]

#: layouts.csv: documented columns and their dtypes. ``rank`` is 1 for the best accessible
#: force-closure layout and <NA> for rejected ones; ``category`` is '' and ``wrench_rank`` -1 for
#: layouts pruned before the LP (their ``reason`` says why they cannot close); ``p``,
#: ``safety_factor``, ``sigma`` are NaN where undefined (a bound where ``p_is_bound``: p <= the
#: certified accuracy, safety factor >= its inverse; ``sigma`` inf unless force-closure); ``faces`` joins face ids with ';'.
LAYOUT_COLUMNS: dict[str, str] = {
    "rank": "Int64",
    "layout_id": "int64",
    "status": "str",
    "category": "str",
    "force_closure": "bool",
    "on_boundary": "bool",
    "accessible": "bool",
    "p": "float64",
    "safety_factor": "float64",
    "sigma": "float64",
    "residual": "float64",
    "wrench_rank": "int64",
    "min_clearance": "float64",
    "accessibility": "float64",
    "n_contacts": "int64",
    "faces": "str",
    "reason": "str",
}

#: contacts.csv: m rows per layout; (nx, ny, nz) is the unit INWARD normal used for scoring;
#: ``normal_force`` (from the LP's dual) and ``xi_bound`` (eq. 36) are NaN where undefined.
CONTACT_COLUMNS: dict[str, str] = {
    "layout_id": "int64",
    "contact": "int64",
    "face_id": "int64",
    "x": "float64",
    "y": "float64",
    "z": "float64",
    "nx": "float64",
    "ny": "float64",
    "nz": "float64",
    "role": "str",
    "normal_force": "float64",
    "xi_bound": "float64",
}

#: the columns a user's layouts file needs (``fixturekit check --layouts``): the contacts.csv
#: columns that define a layout; ``contact`` (the order within a layout) is optional
GIVEN_CONTACT_COLUMNS: tuple[str, ...] = ("layout_id", "x", "y", "z", "nx", "ny", "nz")

#: faces.csv: one row per smooth face; ``centroid`` and ``normal`` are "x y z" strings and
#: ``normal`` is the OUTWARD normal of a planar face ("" (empty) for curved faces).
FACE_COLUMNS: dict[str, str] = {
    "face_id": "int64",
    "kind": "str",
    "area": "float64",
    "n_triangles": "int64",
    "centroid": "str",
    "normal": "str",
    "candidates": "int64",
}

#: layouts.csv columns after the documented ones: the candidate indices of the layout (';'-joined;
#: empty for layouts whose contacts are not candidates), the closure verdict in words (kept even
#: when an access check gave the status), and where the layout came from: "search" (the discrete
#: search over the candidates), "refined" (its contacts moved over their faces to lower p),
#: "seed" (a warm start given to the study) or "given" (a layout scored by ``check``); the
#: Ferrari-Canny margin that ranks layouts whose p ties below ``ranking.p_tie`` (NaN elsewhere); and
#: ``p_is_bound``: True where p fell below the LP's certified accuracy, so ``p`` holds that
#: accuracy as an upper bound (p <= it) and ``safety_factor`` a lower bound (>= 1/it)
LAYOUT_EXTRAS: dict[str, str] = {
    "candidates": "str",
    "closure_reason": "str",
    "origin": "str",
    "margin": "float64",
    "p_is_bound": "bool",
}
