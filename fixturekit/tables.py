"""The schema of the study tables: documented columns of layouts.csv, contacts.csv, faces.csv.

This module is the one place the files' schema is written down. Computation
(:mod:`fixturekit.study`) builds DataFrames with these columns first, in this order, then any
extras; the writers and readers in :mod:`fixturekit.report` use the same dtypes.

How the files are written (:func:`fixturekit.report.writers.write_table`):

- every float with :data:`FLOAT_DIGITS` significant digits ("%.6g"), except the columns a fixture
  is rebuilt and re-checked from (:data:`EXACT_COLUMNS`: contact points, normals, forces; the least
  clamp preload), which keep :data:`EXACT_DIGITS`, so that preloads read back still hold their load
  cases as the study found (a tight case would not at 6 digits); never ``-0``, and values
  below 1e-12 of their column's largest magnitude written as 0 (rounding noise such as 6e-15);
  NaN and <NA> as an empty cell; booleans as True / False; a boolean that can be missing
  (:data:`FIXTURE_COLUMNS`' "boolean" dtype) as 1 / 0 / empty, so pandas reads one dtype however
  long the file; an empty text cell is empty (``read_layouts`` / ``read_contacts`` keep it ''):
  a long ``--all-layouts`` file whose text column is empty over a long run of rows (the category
  of pruned layouts, the fixture analysis' words) may need ``pd.read_csv(..., low_memory=False)``
  or those readers, as plain pandas guesses each chunk's dtype on its own;
- every length in the report's unit (``report.units``, mm by default; summary.json records it
  as ``report_units`` beside the part file's ``units``): :data:`LENGTH_POWERS` says which columns
  are lengths (1), areas (2) or volumes (3);
- layouts.csv holds the ranked layouts the report lists (``ranking.report_top``) and the
  rejected ones it lists (at most :data:`REJECTED_PER_STATUS` per status); contacts.csv their
  contacts; summary.json's "counts", "statuses" and "categories" count every layout evaluated,
  and "written" says how many rows the files hold. ``report.all_layouts`` (``--all-layouts``)
  writes every layout;
- columns of :data:`NOT_WRITTEN` stay in the study's tables but not in the files (they repeat
  a written column).
"""

from __future__ import annotations

__all__ = [
           "CONTACT_COLUMNS",
           "CONTACT_EXTRAS",
           "EXACT_COLUMNS",
           "EXACT_DIGITS",
           "FACE_COLUMNS",
           "FIXTURE_COLUMNS",
           "FLOAT_DIGITS",
           "GIVEN_CONTACT_COLUMNS",
           "LAYOUT_COLUMNS",
           "LAYOUT_EXTRAS",
           "LENGTH_POWERS",
           "NOT_WRITTEN",
           "REJECTED_PER_STATUS",
]

#: significant digits of every float in the CSV files, and of the columns a fixture is rebuilt from
FLOAT_DIGITS = 6
EXACT_DIGITS = 17

#: rejected layouts per status that the files keep (the report lists as many)
REJECTED_PER_STATUS = 100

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

#: contacts.csv: m rows per layout; (nx, ny, nz) is the unit INWARD normal used for scoring; ``role``
#: is "locator" (passive: fixes the position) or "clamp" (presses the part onto the locators);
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
#: columns that define a layout; ``contact`` (the order within a layout) and ``role`` ("locator" or
#: "clamp"; assigned as for the free scheme when absent) are optional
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
#: "seed" (a warm start given to the study), "scheme" (a 3-2-1 / N-2-1 layout, fixture.scheme) or
#: "given" (a layout scored by ``check``); ``epsilon``, the part-referenced Ferrari-Canny quality
#: (the largest ball about the origin in conv{[f_ij; (x_i - c) x f_ij / r]}, c the part's centre of
#: mass, r its largest vertex distance from c: dimensionless, larger is better), computed for the
#: analysed layouts and those whose p ties below ``ranking.p_tie`` (NaN elsewhere); and
#: ``p_is_bound``: True where p fell below the LP's certified accuracy, so ``p`` holds that
#: accuracy as an upper bound (p <= it) and ``safety_factor`` a lower bound (>= 1/it)
LAYOUT_EXTRAS: dict[str, str] = {
    "candidates": "str",
    "closure_reason": "str",
    "origin": "str",
    "epsilon": "float64",
    "p_is_bound": "bool",
}

#: layouts.csv columns of the fixture analysis (after LAYOUT_EXTRAS), computed for the best
#: ``fixture.analysis_top`` ranked layouts (every layout of ``check``) and NaN / <NA> / "" for the
#: others. Locating uses the layout's locators (contacts.csv ``role``): ``locating_rank`` is the
#: rank of their Jacobian J (rows [n_i, r_i x n_i]), ``deterministic`` rank 6 (Asada & By);
#: ``d_optimality`` det(Js^T Js) (larger better), ``a_optimality`` trace((Js^T Js)^-1) (smaller
#: better), ``e_optimality`` the least eigenvalue of Js^T Js (larger better), Js being J with
#: moments about the locators' centroid over their RMS distance from it (dimensionless);
#: ``position_error`` the largest displacement of any part vertex over every locator error
#: |dh_i| <= fixture.tolerance (length; worst case), ``rss_position_error`` its root-sum-square
#: figure; ``free_motions`` the motions the locators leave free, in words (';'-joined);
#: ``free_spin`` a body of revolution's spin about its axis that the locators leave free, in words
#: ("" when they stop it or the part is not round): it moves no surface, so it is not counted;
#: ``locating_warning`` over-constraint or non-determinism in words. Clamping (needs load cases):
#: ``clamp_holds`` whether preloads (within fixture.clamp_rating) hold every load case,
#: ``min_clamp_force`` the least total clamp preload that does (N), ``load_capacity`` the largest
#: factor on the loads the rated clamps hold (NaN without a rating). ``placement_tolerance``: a
#: certified radius (length) within which every contact may move on its face with force closure
#: kept (0 unless force closure; NaN on faces of unknown curvature)
FIXTURE_COLUMNS: dict[str, str] = {
    "locating_rank": "Int64",
    "deterministic": "boolean",
    "d_optimality": "float64",
    "a_optimality": "float64",
    "e_optimality": "float64",
    "position_error": "float64",
    "rss_position_error": "float64",
    "free_motions": "str",
    "free_spin": "str",
    "locating_warning": "str",
    "clamp_holds": "boolean",
    "min_clamp_force": "float64",
    "load_capacity": "float64",
    "placement_tolerance": "float64",
}

#: contacts.csv columns after the documented ones: ``clamp_force``, a clamp's preload in the
#: least-preload solution for the load cases (N; NaN for locators and layouts not analysed)
CONTACT_EXTRAS: dict[str, str] = {
    "clamp_force": "float64",
}

#: the columns that carry a length dimension, per file, and its power (1 length, 2 area, 3
#: volume): the writers convert them from the part's unit to the report's (faces.csv's
#: "x y z" vector cells included)
LENGTH_POWERS: dict[str, dict[str, int]] = {
    "layouts": {"min_clearance": 1, "position_error": 1, "rss_position_error": 1, "placement_tolerance": 1},
    "contacts": {"x": 1, "y": 1, "z": 1},
    "faces": {"area": 2, "centroid": 1, "radius": 1, "axis_point": 1, "fit_rms": 1, "minor_radius": 1},
}

#: columns of the study's tables that the files leave out: layouts.csv's ``closure_reason`` is
#: ``reason`` wherever no access check gave the status (and the report does not show it)
NOT_WRITTEN: dict[str, tuple[str, ...]] = {
    "layouts": ("closure_reason",),
    "contacts": (),
    "faces": (),
}

#: columns written with :data:`EXACT_DIGITS`: what a fixture is rebuilt and re-checked from
EXACT_COLUMNS: dict[str, tuple[str, ...]] = {
    "layouts": ("min_clamp_force",),
    "contacts": ("x", "y", "z", "nx", "ny", "nz", "normal_force", "clamp_force"),
    "faces": (),
}
