"""The configuration's sections: one frozen dataclass per stage, documented field by field.

Each section checks its own fields (with the helpers of :mod:`.values`) when it is made; a bad
value is a one-line :class:`~fixturekit.errors.ConfigError` naming ``section.field``.
"""

from __future__ import annotations

from dataclasses import dataclass

from .values import check, check_int, check_range, parse_direction, parse_face_selector, positive_or_none

__all__ = [
    "MATERIALS",
    "RANK_BY",
    "SCHEMES",
    "AccessConfig",
    "CadConfig",
    "CandidateConfig",
    "ClosureConfig",
    "FaceConfig",
    "FixelConfig",
    "FixtureConfig",
    "HardwareConfig",
    "RankingConfig",
    "ReportConfig",
    "SearchConfig",
    "SetupConfig",
]


@dataclass(frozen=True)
class ClosureConfig:
    """The force-closure test (Zheng & Qian's enhanced ray shooting)."""

    #: CVXPY solver name for the LP p(-w_c); "DAQP", "HIGHS", "CLARABEL", "ECOS" or "GLPK". DAQP
    #: has the fast path (compiled once, data refilled per layout); the others go through the
    #: cached parametrised problem's solve() at about 1 ms per layout
    lp_solver: str = "DAQP"
    #: solver tried per layout when the first one fails on it (None: no second solver)
    fallback_solver: str | None = "HIGHS"
    #: the solver of the clamp-force LP (then fallback_solver): HiGHS is called on the LP's arrays
    #: directly (the lean path), which a study needs for its hundreds of clamping LPs
    clamp_solver: str = "HIGHS"
    #: relative tolerance on singular values for rank(T): s_k > rank_rtol * s_max counts
    rank_rtol: float = 1e-9
    #: relative tolerance of the range test: -w_c is in range(T) when ||w_c - T T^+ w_c|| is at most
    #: range_rtol times the size of the data, max(||w_c||, RMS norm of the primitive wrenches)
    range_rtol: float = 1e-9
    #: |p - 1| <= boundary_tol is "on the boundary", not force-closure (p < 1 - tol is closure)
    boundary_tol: float = 1e-6
    #: an LP solution is accepted only with a KKT certificate (primal and dual feasibility,
    #: stationarity, duality gap) within this relative tolerance; otherwise it is retried
    certificate_tol: float = 1e-8
    #: relative tolerance with which the reason names why a hull is flat (shared normal direction,
    #: collinear contacts); it changes only the words of the reason, never a verdict
    diagnose_rtol: float = 1e-6
    #: when every solver fails on more than this share of the layouts that reach the LP, the
    #: solver is broken as a tool (a crash, a bad install): the study raises SolverFailed instead
    #: of reporting "no layout found"; a smaller share is data (status SOLVER_FAILED, counted)
    max_failed_share: float = 0.5

    #: solvers whose 1e-6 to 5e-5 errors flip verdicts near p = 1 (first-order or loose methods)
    INEXACT_SOLVERS = ("OSQP", "SCS", "CVXOPT")

    def __post_init__(self) -> None:
        check_range(self.max_failed_share, "closure.max_failed_share", "[0, 1)")
        for name in ("rank_rtol", "range_rtol", "boundary_tol", "certificate_tol", "diagnose_rtol"):
            check_range(getattr(self, name), f"closure.{name}", "(0, 0.01)")
        check(isinstance(self.lp_solver, str) and self.lp_solver != "", "closure.lp_solver",
              f"must be a solver name, got {self.lp_solver!r}")
        check(self.fallback_solver is None or (isinstance(self.fallback_solver, str) and self.fallback_solver != ""),
              "closure.fallback_solver", f"must be a solver name or omitted, got {self.fallback_solver!r}")
        check(isinstance(self.clamp_solver, str) and self.clamp_solver != "", "closure.clamp_solver",
              f"must be a solver name, got {self.clamp_solver!r}")
        for name in ("lp_solver", "fallback_solver", "clamp_solver"):
            v = getattr(self, name)
            check(v not in self.INEXACT_SOLVERS, f"closure.{name}",
                  f"must be an exact LP solver (DAQP, HIGHS, CLARABEL, ECOS, GLPK), not {v}: its "
                  "1e-6 to 5e-5 errors flip verdicts near p = 1")

@dataclass(frozen=True)
class FaceConfig:
    """Segmentation of the mesh into smooth faces."""

    #: an edge whose dihedral angle (between face normals) exceeds this, in degrees, is sharp
    dihedral_deg: float = 30.0
    #: a face fits a surface kind when the RMS fit error is below this fraction of the diagonal
    fit_rtol: float = 1e-3
    #: faces smaller than this fraction of the part's surface area get no candidates
    min_area_fraction: float = 1e-3
    #: in a face that fits no single surface (planes joined by tangent fillets), a planar patch
    #: holding at least this fraction of the face's area becomes a planar face of its own
    #: (0 < f <= 1; 1 disables the split)
    split_fraction: float = 0.1
    #: a cylinder, cone or sphere fits a face only if every triangle's normal is within this many
    #: degrees of the fitted surface's normal at the triangle's centroid (facets of a tessellated
    #: surface are exact there; a wall fused to a fillet is not)
    normal_tol_deg: float = 10.0

    def __post_init__(self) -> None:
        check_range(self.dihedral_deg, "faces.dihedral_deg", "(0, 180)", unit="degrees")
        check_range(self.fit_rtol, "faces.fit_rtol", "(0, 0.1)")
        check_range(self.min_area_fraction, "faces.min_area_fraction", "[0, 1)")
        check_range(self.split_fraction, "faces.split_fraction", "(0, 1]")
        check_range(self.normal_tol_deg, "faces.normal_tol_deg", "(0, 90)", unit="degrees")

@dataclass(frozen=True)
class CadConfig:
    """Tessellation of STEP and IGES parts (their faces are the B-rep faces, not segmented)."""

    #: linear deflection of the tessellation (greatest distance of a triangle from the surface)
    #: as a fraction of the part's bounding-box diagonal
    linear_rtol: float = 5e-4
    #: angular deflection of the tessellation: greatest angle between neighbouring facets of a
    #: curved face, degrees
    angular_deg: float = 20.0

    def __post_init__(self) -> None:
        check_range(self.linear_rtol, "cad.linear_rtol", "[1e-6, 0.1]")
        check_range(self.angular_deg, "cad.angular_deg", "[1, 60]", unit="degrees")

@dataclass(frozen=True)
class CandidateConfig:
    """Candidate contact points on the usable faces."""

    #: spacing of candidate points on a face (length; None: diagonal / 12)
    spacing: float | None = None
    #: inset from a face's boundary beyond the fixel tip radius (length; None: diagonal / 200)
    inset_margin: float | None = None
    #: at most this many candidates per face (evenly thinned, deterministic); a body of
    #: revolution's round side gets its rings besides (a candidate every 15 degrees on up to 3
    #: rings, where a V locates it)
    max_per_face: int = 32
    #: a face gets room for at least this many candidates: on a small face the spacing shrinks to
    #: sqrt(face area / min_per_face)
    min_per_face: int = 8
    #: on a curved face, neighbouring candidates' normals differ by at most this (degrees): the
    #: spacing shrinks to this angle times the face's radius of curvature
    max_angle_deg: float = 20.0
    #: faces kept free for machining: face ids ("12") or outward-normal selectors ("+z", "-x"),
    #: a selector naming every planar face whose outward normal is within 5 degrees of the axis
    keep_free: tuple[str, ...] = ()
    #: also place candidates on smooth faces that fit no plane, cylinder, cone or sphere (kind
    #: "other", e.g. the paper's jar); their normals come from the face's own vertex normals
    other_faces: bool = True

    def __post_init__(self) -> None:
        positive_or_none(self.spacing, "candidates.spacing")
        positive_or_none(self.inset_margin, "candidates.inset_margin")
        check_int(self.max_per_face, "candidates.max_per_face", low=1)
        check_int(self.min_per_face, "candidates.min_per_face", low=1)
        check_range(self.max_angle_deg, "candidates.max_angle_deg", "(0, 90]", unit="degrees")
        check(isinstance(self.keep_free, tuple) and all(isinstance(s, str) for s in self.keep_free),
              "candidates.keep_free", f"must be a list of face ids or selectors, got {self.keep_free!r}")
        for selector in self.keep_free:
            parse_face_selector(selector)
        check(isinstance(self.other_faces, bool), "candidates.other_faces",
              f"must be true or false, got {self.other_faces!r}")

@dataclass(frozen=True)
class FixelConfig:
    """The fixture elements' bodies (every contact gets one)."""

    #: "pin" (locator pin), "rest" (support) or "clamp" (pad plus body along its approach)
    kind: str = "pin"
    #: tip shape: "sphere" or "flat"
    tip: str = "sphere"
    #: tip radius (length; None: diagonal / 100)
    tip_radius: float | None = None
    #: body radius behind the tip (length; None: diagonal / 50)
    body_radius: float | None = None
    #: body length along the approach axis, out from the contact (length; None: diagonal / 4)
    length: float | None = None
    #: insertion stroke along the axis that must be free of the part (length; None: diagonal / 4)
    stroke: float | None = None
    #: radius of the flat pad of a rest or clamp (length; None: diagonal / 30)
    pad_radius: float | None = None
    #: thickness of the pad of a rest or clamp along the axis (length; None: diagonal / 200)
    pad_thickness: float | None = None
    #: facets around the axis of the fixel's solid of revolution (model resolution)
    segments: int = 32

    def __post_init__(self) -> None:
        check(self.kind in ("pin", "rest", "clamp"), "fixel.kind",
              f"must be 'pin', 'rest' or 'clamp', got {self.kind!r}")
        check(self.tip in ("sphere", "flat"), "fixel.tip", f"must be 'sphere' or 'flat', got {self.tip!r}")
        for name in ("tip_radius", "body_radius", "length", "stroke", "pad_radius", "pad_thickness"):
            positive_or_none(getattr(self, name), f"fixel.{name}")
        check_int(self.segments, "fixel.segments", low=8, high=256)

@dataclass(frozen=True)
class AccessConfig:
    """Collision and access checks of the fixels."""

    #: least distance between a fixel body and the part away from its tip (length; None: diag / 500)
    part_clearance: float | None = None
    #: least distance between two fixels (length; None: diagonal / 100)
    fixel_clearance: float | None = None
    #: place a baseplate plane under the part that fixels must not cross (None: yes for the
    #: 3-2-1 / N-2-1 schemes, which set the part on a baseplate, no for "free")
    baseplate: bool | None = None
    #: the baseplate's outward normal direction: "" (below the set-up pose: -setup.up), a
    #: selector ("-z") or three numbers
    baseplate_side: str = ""
    #: how far the baseplate's top face lies beyond the part's lowest point: the height of the
    #: locators the part rests on (length; None: fixel.length)
    plate_gap: float | None = None
    #: length a machining tool sweeps out from a face kept free (length; None: diagonal / 2)
    tool_length: float | None = None
    #: the fixel's tip zone is lifted this far off its contact when tested for digging into the
    #: part, and tool rays start this far off the surface (length; None: diagonal / 2000)
    contact_allowance: float | None = None
    #: a fixel stands on the baseplate when its outward contact normal is within this angle of the
    #: baseplate side and its contact lies within contact_allowance of the plate (degrees)
    standing_angle_deg: float = 5.0
    #: points along a fixel's axis tested for lying inside the part (a buried fixel)
    inside_samples: int = 16
    #: area-weighted surface samples behind the accessibility figure (more: finer, slower)
    accessibility_samples: int = 2048

    def __post_init__(self) -> None:
        for name in ("part_clearance", "fixel_clearance", "tool_length", "contact_allowance"):
            positive_or_none(getattr(self, name), f"access.{name}")
        check_range(self.plate_gap, "access.plate_gap", "[0, inf)", what="a length", optional=True)
        check_range(self.standing_angle_deg, "access.standing_angle_deg", "[0, 90)", unit="degrees")
        check_int(self.inside_samples, "access.inside_samples", low=2, high=1_000_000)
        check_int(self.accessibility_samples, "access.accessibility_samples", low=8, high=1_000_000)
        check(self.baseplate is None or isinstance(self.baseplate, bool), "access.baseplate",
              f"must be true or false, got {self.baseplate!r}")
        if str(self.baseplate_side).strip():
            parse_direction(self.baseplate_side, "access.baseplate_side")

@dataclass(frozen=True)
class SearchConfig:
    """Layout search."""

    #: "auto" (exhaustive when small enough, else budgeted), "exhaustive" or "budgeted"
    strategy: str = "auto"
    #: at most this many layouts of candidates are scored by the discrete search (the refinement
    #: of the best ones has its own limits: refine_top layouts, refine_rounds rounds each)
    max_layouts: int = 20000
    #: wall-clock budget of the search, seconds
    max_seconds: float = 20.0
    #: exhaustive search is used by "auto" when the number of combinations is at most this
    exhaustive_limit: int = 20000
    #: also search layouts with fewer fixels, down to this many (3 to ``contacts``; None: only
    #: ``contacts``); the budget is shared evenly by the sizes, and rank_by = "fixels" prefers fewer
    min_contacts: int | None = None
    #: local searches started from different face multisets (after any warm starts)
    starts: int = 8
    #: candidates of each face (the first, best spread ones) that a local search may swap in from
    #: any face; a contact may always move to any candidate of its own face
    coarse_per_face: int = 3
    #: best layouts (from different face multisets first) refined continuously on the surface
    #: (eq. 37); 0 turns the refinement off
    refine_top: int = 8
    #: at most this many refinement rounds per layout
    refine_rounds: int = 40
    #: refinement of a layout stops when its step is below this fraction of the part's diagonal
    refine_min_step: float = 1e-4

    def __post_init__(self) -> None:
        check(self.strategy in ("auto", "exhaustive", "budgeted"), "search.strategy",
              f"must be 'auto', 'exhaustive' or 'budgeted', got {self.strategy!r}")
        for name in ("max_layouts", "exhaustive_limit", "starts", "coarse_per_face"):
            check_int(getattr(self, name), f"search.{name}", low=1)
        check_int(self.min_contacts, "search.min_contacts", low=3, high=8, optional=True)
        for name in ("refine_rounds", "refine_top"):
            check_int(getattr(self, name), f"search.{name}", low=0)
        check_range(self.refine_min_step, "search.refine_min_step", "(0, 0.1)")
        check_range(self.max_seconds, "search.max_seconds", "(0, inf]", what="a number of seconds")

@dataclass(frozen=True)
class RankingConfig:
    """How accessible force-closure layouts are ranked."""

    #: "fixture" (the fixture engineer's order: deterministic locating, holding every load case,
    #: the least total clamp preload in N, the smallest position error, the largest epsilon),
    #: "p" (the paper's stability index, smaller is better), "accessibility", "fixels" (fewest),
    #: "clearance" (largest), "clamp_force" (the least total clamp preload of the layouts analysed
    #: by p), or "auto": "fixture" for the 3-2-1 / N-2-1 schemes, "p" for "free"
    rank_by: str = "auto"
    #: optional constraint p <= p_max; layouts above it get status ABOVE_P_MAX
    p_max: float | None = None
    #: the report shows this many ranked layouts in full (the CSV files hold all of them)
    report_top: int = 50
    #: p values at or below this tie (p saturates at 0 once the primitive wrenches are centred on
    #: the origin): tied layouts are ranked by the Ferrari-Canny margin of their wrench hull,
    #: larger first (0 turns the tie rule off)
    p_tie: float = 1e-3
    #: the margin is computed for at most this many tied layouts (smallest p first; each is a
    #: 6-D convex hull, 20 to 50 ms), the others rank after them by p
    tie_limit: int = 64
    #: the margin's hull uses friction cones of at most this many sides (a 6-D hull of 8 contacts
    #: with 16-sided cones takes 0.4 s; the tie-break needs no finer cone)
    margin_cone_sides: int = 8

    def __post_init__(self) -> None:
        check(self.rank_by in RANK_BY, "ranking.rank_by",
              f"must be one of {', '.join(map(repr, RANK_BY))}, got {self.rank_by!r}")
        check_range(self.p_max, "ranking.p_max", "(0, 1]", optional=True)
        check_int(self.report_top, "ranking.report_top", low=1)
        check_range(self.p_tie, "ranking.p_tie", "[0, 1)")
        check_int(self.tie_limit, "ranking.tie_limit", low=0)
        check_int(self.margin_cone_sides, "ranking.margin_cone_sides", low=3, high=256)

#: the fixture schemes: "free" (the searched layouts, roles assigned), "3-2-1" and "N-2-1"
SCHEMES = ("free", "3-2-1", "N-2-1")

#: the ranking criteria (RankingConfig.rank_by)
RANK_BY = ("auto", "fixture", "p", "accessibility", "fixels", "clearance", "clamp_force")

#: densities of common workpiece materials, kg/m^3 (nominal handbook values), for the part's weight
MATERIALS = {"steel": 7850.0, "stainless": 7950.0, "cast-iron": 7200.0, "aluminium": 2700.0,
             "aluminum": 2700.0, "titanium": 4430.0, "brass": 8500.0, "copper": 8960.0,
             "pom": 1410.0, "nylon": 1150.0}


@dataclass(frozen=True)
class FixtureConfig:
    """The fixture's roles, scheme and analysis (locating, clamping, placement tolerance)."""

    #: "free": the searched layouts of ``contacts`` fixels, each contact assigned a role
    #: (locator or clamp); "3-2-1": 6 locators (3 on a primary datum face, 2 on a secondary, 1 on
    #: a tertiary; the three faces mutually non-parallel) plus ``clamps`` clamps; "N-2-1": as
    #: 3-2-1 with ``locators - 3`` primary locators (large or flexible parts). The schemes set the
    #: part on a baseplate in its set-up pose (``[setup]``): the primary datum faces the plate
    scheme: str = "3-2-1"
    #: clamps per layout (None: 1 for "free", 3 for the schemes: one opposing each datum face).
    #: With "free" the clamps are the contacts whose removal leaves the best locating set
    clamps: int | None = None
    #: locators of an "N-2-1" layout (7 to 12: N = locators - 3 on the primary face)
    locators: int = 7
    #: datum faces of a scheme, as face ids ("12") or outward-normal selectors ("-z"); "" lets
    #: the search choose
    primary: str = ""
    secondary: str = ""
    tertiary: str = ""
    #: datum faces' normals must be at least this far from parallel, degrees
    datum_angle: float = 30.0
    #: locator tolerance (|dh| of every locator along its normal) for the position error, length
    #: (None: diagonal / 1000)
    tolerance: float | None = None
    #: the largest preload one clamp can apply, N (None: unrated; load_capacity is then NaN)
    clamp_rating: float | None = None
    #: the part's mass, kg, for its weight (along -setup.up through the centre of mass); or
    mass: float | None = None
    #: its density, kg/m^3 (the mass then comes from the mesh's volume; None: setup.material's)
    density: float | None = None
    #: gravitational acceleration, m/s^2
    gravity: float = 9.81
    #: the fixture analysis (locating, clamping, placement tolerance, epsilon) is computed for at
    #: most this many ranked layouts, best first (rank_by = "fixture" and "clamp_force" re-rank these)
    analysis_top: int = 20
    #: a layout whose worst-case position error exceeds this many locator tolerances locates
    #: poorly (its locators are close to leaving a motion free): the fixture ranking puts it
    #: after the layouts that locate well
    error_limit: float = 50.0

    def __post_init__(self) -> None:
        check(self.scheme in SCHEMES, "fixture.scheme", f"must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        check_int(self.clamps, "fixture.clamps", low=0, high=6, optional=True)
        check_int(self.locators, "fixture.locators", low=7, high=12)
        for name in ("primary", "secondary", "tertiary"):
            v = getattr(self, name)
            check(isinstance(v, (str, int)) and not isinstance(v, bool), f"fixture.{name}",
                  f"must be a face id or a selector such as '-z', got {v!r}")
            if str(v).strip():
                parse_face_selector(v, f"fixture.{name}")
        check_range(self.datum_angle, "fixture.datum_angle", "(0, 90]", unit="degrees")
        positive_or_none(self.tolerance, "fixture.tolerance")
        for name in ("clamp_rating", "mass", "density"):
            check_range(getattr(self, name), f"fixture.{name}", "(0, inf)", optional=True)
        check(self.mass is None or self.density is None, "fixture.mass", "and fixture.density cannot both be given")
        check_range(self.gravity, "fixture.gravity", "[0, inf)")
        check_range(self.error_limit, "fixture.error_limit", "(0, inf]", what="a positive number of tolerances")
        check_int(self.analysis_top, "fixture.analysis_top", low=0)

    def n_clamps(self) -> int:
        """The number of clamps per layout (the default resolved for the scheme)."""
        return self.clamps if self.clamps is not None else (1 if self.scheme == "free" else 3)

    def n_locators(self) -> int:
        """Locators per scheme layout (6 for 3-2-1, ``locators`` for N-2-1; unused for free)."""
        return 6 if self.scheme == "3-2-1" else self.locators


@dataclass(frozen=True)
class ReportConfig:
    """What the report files hold: their length unit and how many layouts (``[report]``)."""

    #: the length unit of every length in the report files (CSV, summary.json, report.html):
    #: "mm", "m" or "in", whatever the part file's unit (``units``); the study computes in the
    #: part's unit and converts when it writes (summary.json records both)
    units: str = "mm"
    #: write every evaluated layout to layouts.csv and contacts.csv; by default they hold the
    #: ranked layouts and the rejected ones the report shows, and summary.json counts the rest
    all_layouts: bool = False

    def __post_init__(self) -> None:
        check(self.units in ("mm", "m", "in"), "report.units", f"must be one of mm, m, in, got {self.units!r}")
        check(isinstance(self.all_layouts, bool), "report.all_layouts", f"must be true or false, got {self.all_layouts!r}")


@dataclass(frozen=True)
class HardwareConfig:
    """Realising contacts with catalogue elements on a baseplate grid (:mod:`fixturekit.hardware`).

    Lengths here are in mm, the unit of the catalogue and of plate coordinates (not the part's
    units): they describe hardware, whatever unit the part file is in.
    """

    #: the catalogue file (TOML, see fixturekit/hardware/default_catalog.toml); "" is the default
    #: catalogue shipped in the package
    catalog: str = ""
    #: an element's push direction must be within this angle of its contact's inward normal, degrees
    angle_tol_deg: float = 10.0
    #: a contact's height and reach may lie this far outside an element's ranges (rounding), mm
    position_tol: float = 0.01
    #: in the collision and loading checks an element is backed off its contact by this much,
    #: against its push direction, so that a tip that only touches its contact is not a collision, mm
    backoff: float = 0.05
    #: least distance between two elements' bodies, mm
    element_clearance: float = 1.0
    #: the loading check lowers the part from this far above its seat, mm (None: the part's height
    #: plus the tallest element's top, so the part starts clear of every element)
    loading_lift: float | None = None
    #: the best this many ranked fixtures of a 3-2-1 / N-2-1 study are realised with the
    #: catalogue (0: none); the buildable ones rank first
    build_top: int = 10
    #: the best this many fixtures are also placed on the grid with their contacts snapped to where
    #: catalogue elements reach (each contact stays on its face), and scored again as new layouts
    #: (origin "snapped"; 0: none)
    snap_top: int = 8

    def __post_init__(self) -> None:
        check(isinstance(self.catalog, str), "hardware.catalog", f"must be a file name or '', got {self.catalog!r}")
        check_range(self.angle_tol_deg, "hardware.angle_tol_deg", "[0, 90)", unit="degrees")
        for name in ("position_tol", "backoff", "element_clearance"):
            check_range(getattr(self, name), f"hardware.{name}", "[0, inf)", what="a length", unit="mm")
        check_int(self.build_top, "hardware.build_top", low=0)
        check_int(self.snap_top, "hardware.snap_top", low=0)
        positive_or_none(self.loading_lift, "hardware.loading_lift")


@dataclass(frozen=True)
class SetupConfig:
    """The set-up: how the part sits on the baseplate, what it is made of, what disturbs it.

    The 3-2-1 / N-2-1 schemes place the part on a baseplate with ``up`` pointing away from the
    plate: the primary datum is a face looking down (its locators push up, against gravity), the
    secondary and tertiary are side faces, and the first clamp presses down. A study without
    ``[[loads]]`` holds the part's weight (from ``material``) and a disturbance set: forces of
    ``disturbance_force`` N along +-x, +-y and +-z of the set-up frame through the centre of mass,
    and moments of ``disturbance_force`` times ``disturbance_lever`` about the same axes. 200 N is
    light milling: the Kienzle cutting force F = kc * b * h with steel's specific cutting force
    kc ~ 2000 N/mm^2 (Sandvik Coromant's kc1 tables) on a chip of b = 1 mm by h = 0.1 mm.
    """

    #: the part's up direction in its own coordinates: "auto" (among the part's stable resting
    #: poses, trimesh.poses.compute_stable_poses, the one whose fixture ranks best), a selector
    #: ("+z") or three numbers ("0,0,1")
    up: str = "auto"
    #: stable poses "auto" tries, most probable first
    poses: int = 3
    #: a stable pose the part seldom rests in (probability under a quarter of the most probable
    #: pose's: on its side) is set up only when its best fixture's total clamp force (or p) is at
    #: most 1 - this share of the best pose it rests in often (0: the least force wins)
    seldom_pose_margin: float = 0.2
    #: poses refined and built in turn, best first, until one builds from the catalogue (1: only
    #: the best; each more costs a refinement, a snap and a build where the first builds nothing)
    build_poses: int = 1
    #: the workpiece material whose density gives the part's weight (one of MATERIALS);
    #: fixture.density or fixture.mass override it
    material: str = "steel"
    #: the default disturbance force, N (0: only the weight)
    disturbance_force: float = 200.0
    #: the lever of the default disturbance moments, length (None: the part's largest vertex
    #: distance from its centre of mass, where a cutting force has the most leverage)
    disturbance_lever: float | None = None
    #: a primary datum face's outward normal lies within this angle of -up (degrees; as
    #: hardware.angle_tol_deg, so that catalogue elements can push on it)
    primary_angle_deg: float = 10.0
    #: a secondary or tertiary datum face's normal lies within this angle of horizontal (degrees)
    side_angle_deg: float = 10.0

    def __post_init__(self) -> None:
        if str(self.up).strip().lower() != "auto":
            parse_direction(self.up, "setup.up")
        check_int(self.poses, "setup.poses", low=1, high=12)
        check_range(self.seldom_pose_margin, "setup.seldom_pose_margin", "[0, 1)")
        check_int(self.build_poses, "setup.build_poses", low=1, high=12)
        check(self.material in MATERIALS, "setup.material",
              f"must be one of {', '.join(MATERIALS)}, got {self.material!r}")
        check_range(self.disturbance_force, "setup.disturbance_force", "[0, inf)", what="a force", unit="in N")
        positive_or_none(self.disturbance_lever, "setup.disturbance_lever")
        for name in ("primary_angle_deg", "side_angle_deg"):
            check_range(getattr(self, name), f"setup.{name}", "(0, 90)", unit="degrees")

    def up_vector(self) -> tuple[float, float, float] | None:
        """The up direction as a unit vector (None for "auto", which the study resolves)."""
        if str(self.up).strip().lower() == "auto":
            return None
        return parse_direction(self.up, "setup.up")
