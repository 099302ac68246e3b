"""The LP adapter: the one module that imports cvxpy (and DAQP); every LP of fixturekit goes through it.

Two kinds of linear program are solved here, both under one solver policy that comes from the
configuration (:class:`fixturekit.config.ClosureConfig`: ``lp_solver`` first, ``fallback_solver``
for what the first leaves unsolved), and both accepted only with a KKT certificate:

- :func:`solve_ray_lps`: K ray-shooting LPs ``min c.y  s.t.  A y <= 1`` of one shape (A (N, r)),
  the force-closure test's LP (15) in the coordinates of range(T);
- :func:`solve_lp`: one general LP in arrays, ``min c.x  s.t.  A_eq x = b_eq, A_ub x <= b_ub,
  lower <= x <= upper`` (the clamp-force LP), with the equality constraints' duals.

cvxpy is the modelling layer: the ray-shooting LP of a shape is one parametrised problem (DPP),
built once, and its canonical data come from cvxpy's ``get_problem_data``. The lean path
(:class:`DaqpSolver`) then calls DAQP directly on that data: the constant parts (the empty
Hessian, the bounds, the constraint senses) are preallocated once per shape and only the
layout's constraint matrix and cost vector change per call, so none of cvxpy's per-call
conversions run. The other solvers go through the cached parametrised problem's ``solve()``.

The seam: a solver is a :class:`Solver` object found by name in a registry (:func:`solver`).
:func:`use_solver` puts another object under a name for the duration of a ``with`` block, which
is how tests inject a solver that fails; nothing else about the adapter changes for them.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

import cvxpy as cp
import daqp
import numpy as np

from ..config import ClosureConfig
from ..errors import ConfigError

__all__ = ["DaqpSolver", "HighsSolver", "LPResult", "RayProgram", "Solver", "check_solver", "installed_solvers",
           "linprog_reference", "solve_lp", "solve_ray_lps", "solver", "use_solver"]

log = logging.getLogger(__name__)

#: solver settings for an exact LP: the whitened LP is scaled to order one, so these are relative
SOLVER_OPTIONS: dict[str, dict] = {
    # eps_prox > 0: DAQP solves an LP (no Hessian) by proximal-point iterations
    "DAQP": {"eps_prox": 1e-5, "primal_tol": 1e-10},
    "HIGHS": {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    "CLARABEL": {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11},
    "ECOS": {"abstol": 1e-11, "reltol": 1e-11, "feastol": 1e-11},
}

#: cvxpy statuses after which a solution is worth checking against its certificate
_SOLVED = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
_INFEASIBLE = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)

#: what a solver can raise on a bad problem (as opposed to a bug in this module)
SOLVER_ERRORS = (cp.error.SolverError, ValueError, ArithmeticError, np.linalg.LinAlgError)

#: DAQP exit flags that mean a solution (1 optimal, 2 soft optimal)
_DAQP_SOLVED = (1, 2)


# -- the ray-shooting LP of one shape -------------------------------------------------------------

class RayProgram:
    """``min c.y  s.t.  A y <= 1`` with A (N, r) and c (r,) as cvxpy parameters, built once per shape.

    Shared by every solver: :meth:`solve_one` sets the parameters and calls cvxpy's ``solve()``;
    :class:`DaqpSolver` compiles it once (:meth:`canonical_data`) and then bypasses cvxpy.
    """

    def __init__(self, n_rows: int, dim: int) -> None:
        self.n_rows, self.dim = n_rows, dim
        self.y = cp.Variable(dim)
        self.A = cp.Parameter((n_rows, dim))
        self.c = cp.Parameter(dim)
        self.constraint = self.A @ self.y <= 1
        self.problem = cp.Problem(cp.Minimize(self.c @ self.y), [self.constraint])
        self.lock = threading.RLock()

    def probe(self) -> tuple[np.ndarray, np.ndarray]:
        """Data shaped like a real layout's: orthonormal columns orthogonal to 1 (a bounded LP)."""
        rng = np.random.default_rng(0)
        X = rng.normal(size=(self.n_rows, self.dim))
        return np.linalg.qr(X - X.mean(axis=0))[0], 0.1 * rng.normal(size=self.dim)

    def canonical_data(self, solver_name: str, A: np.ndarray, c: np.ndarray):
        """cvxpy's compiled data of the problem for ``solver_name`` with parameters A, c."""
        with self.lock:
            self.A.value, self.c.value = A, c
            data, chain, _ = self.problem.get_problem_data(solver_name)
        return data, chain

    def solve_one(self, A: np.ndarray, c: np.ndarray, name: str, options: dict):
        """One LP through the parametrised problem. Returns y (r,), lam (N,), ok."""
        with self.lock:
            self.A.value, self.c.value = A, c
            try:
                # a solver's warnings are about this one layout: log them, the certificate decides
                with _quiet(name), warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    self.problem.solve(solver=name, **options)
            except SOLVER_ERRORS as exc:
                log.debug("%s failed on a layout: %s", name, exc)
                return None, None, False
            for w in caught:
                log.debug("%s: %s", name, w.message)
            if self.problem.status not in _SOLVED or self.y.value is None:
                return None, None, False
            return self.y.value.copy(), np.asarray(self.constraint.dual_value, float).copy(), True


@functools.cache
def ray_program(n_rows: int, dim: int) -> RayProgram:
    """The one :class:`RayProgram` of a shape (cached per process)."""
    return RayProgram(n_rows, dim)


# -- solvers --------------------------------------------------------------------------------------

class Solver:
    """One LP solver as the adapter calls it: by its cvxpy name, with fixturekit's exact options.

    Subclass and register with :func:`use_solver` to change how a named solver behaves (tests use
    that to inject failures). Both methods report failure as data, never by raising.
    """

    def __init__(self, name: str, options: dict | None = None) -> None:
        self.name = name
        self.options = dict(SOLVER_OPTIONS.get(name, {}) if options is None else options)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

    def solve_rays(self, A: np.ndarray, c: np.ndarray):
        """K LPs ``min c_k.y s.t. A_k y <= 1``: y (K, r), lam (K, N) (the constraints' duals), ok (K,)."""
        k, n_rows, dim = A.shape
        program = ray_program(n_rows, dim)
        y = np.full((k, dim), np.nan)
        lam = np.full((k, n_rows), np.nan)
        ok = np.zeros(k, dtype=bool)
        for i in range(k):
            yi, li, ok[i] = program.solve_one(A[i], c[i], self.name, self.options)
            if ok[i]:
                y[i], lam[i] = yi, li
        return y, lam, ok

    def solve_arrays(self, c, A_eq, b_eq, lower, upper):
        """``min c.x s.t. A_eq x = b_eq, lower <= x <= upper`` (A_eq dense or sparse).

        Returns ``(outcome, x, eq_duals)``: outcome "optimal" | "infeasible" | "failed", the duals
        as ``d value / d b_eq``. This default models the LP in cvxpy and calls :meth:`solve_problem`.
        """
        x = cp.Variable(len(c))
        cons, eq = [], None
        if A_eq is not None and A_eq.shape[0]:
            eq = A_eq @ x == b_eq
            cons.append(eq)
        for bound, sign in ((lower, 1), (upper, -1)):
            if bound is not None:
                finite = np.flatnonzero(np.isfinite(bound))
                if finite.size:
                    cons.append(sign * x[finite] >= sign * bound[finite])
        problem = cp.Problem(cp.Minimize(c @ x), cons)
        outcome = self.solve_problem(problem)
        if outcome != "optimal" or x.value is None:
            return ("infeasible" if outcome == "infeasible" else "failed"), None, None
        duals = None
        if eq is not None and eq.dual_value is not None:
            # cvxpy's dual of ``A x == b`` in a minimisation is -d value / d b
            duals = -np.asarray(eq.dual_value, dtype=float).reshape(-1)
        return "optimal", np.asarray(x.value, dtype=float), duals

    def solve_problem(self, problem: cp.Problem) -> str:
        """Solve a cvxpy problem in place; returns "optimal", "infeasible" or "failed"."""
        try:
            with _quiet(self.name), warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                problem.solve(solver=self.name, **self.options)
        except SOLVER_ERRORS as exc:
            log.debug("%s failed on an LP: %s", self.name, exc)
            return "failed"
        for w in caught:
            log.debug("%s: %s", self.name, w.message)
        if problem.status in _INFEASIBLE:
            return "infeasible"
        return "optimal" if problem.status in _SOLVED else "failed"


class HighsSolver(Solver):
    """HiGHS, with a lean path for the general LP: SciPy's own HiGHS called on the arrays (sparse or
    dense), none of cvxpy's modelling per call (a study solves thousands of clamp-force LPs).

    :meth:`solve_arrays` hands HiGHS the model and the options ``scipy.optimize.linprog(...,
    method="highs")`` hands it and reads back only x and the equality duals, so its answers are
    linprog's bit for bit (:func:`linprog_reference` is that call, kept for the test that says so)
    without linprog's per-call input checks and bound marginals (a loop over the columns).
    """

    def __init__(self, options: dict | None = None) -> None:
        super().__init__("HIGHS", options)

    def solve_arrays(self, c, A_eq, b_eq, lower, upper):
        try:
            return _highs_arrays(c, A_eq, b_eq, lower, upper)
        except SOLVER_ERRORS as exc:
            log.debug("HIGHS failed on an LP: %s", exc)
            return "failed", None, None


def linprog_reference(c, A_eq, b_eq, lower, upper):
    """:meth:`HighsSolver.solve_arrays` through ``scipy.optimize.linprog`` (the path it replaces):
    ``(outcome, x, eq_duals)``."""
    from scipy.optimize import linprog

    n = len(c)
    lo = np.full(n, -np.inf) if lower is None else lower
    hi = np.full(n, np.inf) if upper is None else upper
    try:
        res = linprog(c, A_eq=A_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]), method="highs")
    except SOLVER_ERRORS as exc:
        log.debug("HIGHS failed on an LP: %s", exc)
        return "failed", None, None
    if res.status == 2:
        return "infeasible", None, None
    if res.status != 0:
        log.debug("HIGHS failed on an LP: %s", res.message)
        return "failed", None, None
    duals = None if A_eq is None else np.asarray(res.eqlin.marginals, dtype=float)
    return "optimal", np.asarray(res.x, dtype=float), duals


@functools.cache
def _highs_options():
    """The options linprog(method="highs") sets (with none of its own given): presolve on, dual
    simplex, no output."""
    from scipy.optimize._highspy import _core

    options = _core.HighsOptions()
    options.presolve = "on"
    options.highs_debug_level = _core.HighsDebugLevel.kHighsDebugLevelNone
    options.log_to_console = False
    options.output_flag = False
    options.simplex_strategy = _core.simplex_constants.SimplexStrategy.kSimplexStrategyDual
    return options


#: linprog's check of a HiGHS solution: bounds and equalities within sqrt(tol) * 10, tol = 1e-9
_LINPROG_CHECK_TOL = np.sqrt(1e-9) * 10


def _highs_arrays(c, A_eq, b_eq, lower, upper):
    """``min c.x s.t. A_eq x = b_eq, lower <= x <= upper`` as linprog(method="highs") solves it:
    ``(outcome, x, eq_duals)`` with linprog's status rules (a model error is infeasible; a solution
    outside the constraints by more than linprog's tolerance is a failure)."""
    import scipy.sparse as sp
    from scipy.optimize._highspy import _core

    c = np.asarray(c, dtype=float)
    n = len(c)
    lo = np.full(n, -np.inf) if lower is None else np.array(lower, dtype=float)
    hi = np.full(n, np.inf) if upper is None else np.array(upper, dtype=float)
    if A_eq is None:
        A = sp.csc_array((0, n))
        b = np.zeros(0)
    else:
        A = sp.csc_array(A_eq)
        b = np.asarray(b_eq, dtype=float).reshape(-1)
    for bound in (lo, hi):           # linprog's inf is HiGHS's
        inf = np.isinf(bound)
        bound[inf] = np.sign(bound[inf]) * _core.kHighsInf
    lp = _core.HighsLp()
    lp.num_col_ = lp.a_matrix_.num_col_ = n
    lp.num_row_ = lp.a_matrix_.num_row_ = len(b)
    lp.a_matrix_.format_ = _core.MatrixFormat.kColwise
    lp.col_cost_ = c
    lp.col_lower_ = lo
    lp.col_upper_ = hi
    lp.row_lower_ = b
    lp.row_upper_ = b
    lp.a_matrix_.start_ = A.indptr
    lp.a_matrix_.index_ = A.indices
    lp.a_matrix_.value_ = A.data
    highs = _core._Highs()
    if highs.passOptions(_highs_options()) == _core.HighsStatus.kError:
        return "failed", None, None
    if highs.passModel(lp) == _core.HighsStatus.kError:
        return "infeasible", None, None          # linprog: a model error is status 2
    ran = highs.run() != _core.HighsStatus.kError
    status = highs.getModelStatus()
    if status in (_core.HighsModelStatus.kInfeasible, _core.HighsModelStatus.kModelError):
        return "infeasible", None, None
    if not ran or status != _core.HighsModelStatus.kOptimal:
        log.debug("HIGHS failed on an LP: %s", highs.modelStatusToString(status))
        return "failed", None, None
    solution = highs.getSolution()
    x = np.array(solution.col_value)
    con = b - np.asarray(solution.row_value)
    fun = highs.getInfo().objective_function_value
    tol = _LINPROG_CHECK_TOL
    if (np.isnan(x).any() or np.isnan(fun) or np.isnan(con).any() or np.any(x < lo - tol) or np.any(x > hi + tol)
            or np.any(np.abs(con) > tol)):
        log.debug("HIGHS failed on an LP: the solution is outside the constraints")
        return "failed", None, None
    duals = None if A_eq is None else np.array(solution.row_dual)
    return "optimal", x, duals


class DaqpSolver(Solver):
    """DAQP, with the lean path for the ray-shooting LPs: DAQP called on cvxpy's compiled data.

    Per shape, cvxpy compiles the parametrised problem once; the check that its canonical data
    are ``F = A``, ``q = c``, ``G = 1`` with no Hessian, equalities or variable bounds (the layout
    this path relies on) runs then, and so does a comparison with cvxpy's own ``solve()`` on a
    probe. Should either fail (a future cvxpy), the solver falls back to :class:`Solver`'s path.
    """

    def __init__(self, options: dict | None = None) -> None:
        super().__init__("DAQP", options)
        self._lean: dict[tuple[int, int], tuple | None] = {}
        self._lock = threading.Lock()

    def lean(self, n_rows: int, dim: int):
        """The preallocated DAQP arguments of a shape, or None where the lean path is unusable."""
        key = (n_rows, dim)
        if key not in self._lean:
            with self._lock:
                if key not in self._lean:
                    self._lean[key] = self._build(n_rows, dim)
        return self._lean[key]

    def _build(self, n_rows: int, dim: int):
        program = ray_program(n_rows, dim)
        A, c = program.probe()
        try:
            data, _ = program.canonical_data(cp.DAQP, A, c)
        except cp.error.SolverError as exc:
            log.warning("DAQP lean path unavailable (%s); using cvxpy's solve()", exc)
            return None
        expected = {"q": c, "G": np.ones(n_rows), "F": A, "P": np.zeros((dim, dim)),
                    "A": np.zeros((0, dim)), "b": np.zeros(0)}
        for key, want in expected.items():
            got = data.get(key)
            got = got.toarray() if hasattr(got, "toarray") else np.asarray(got)
            if got.shape != want.shape or not np.array_equal(got, want):
                log.warning("cvxpy's DAQP data layout is not the expected one (%s); using solve()", key)
                return None
        if data.get("lower_bounds") is not None or data.get("upper_bounds") is not None:
            return None
        # the arguments cvxpy's DAQP interface builds per call, built once: H from P, the bounds
        # [variable bounds (none); G] and the senses (inequalities) of [variable bounds; rows]
        H = np.ascontiguousarray(expected["P"], dtype=np.float64)
        upper = np.concatenate([np.full(dim, np.inf), np.asarray(data["G"], dtype=np.float64)])
        lower = np.concatenate([np.full(dim, -np.inf), np.full(n_rows, -np.inf)])
        sense = np.zeros(dim + n_rows, dtype=np.intc)
        lean = (H, upper, lower, sense)
        y, _, ok = self._solve_lean(A[None], c[None], lean)
        y_ref, _, ok_ref = program.solve_one(A, c, "DAQP", self.options)
        if not (ok[0] and ok_ref and abs(c @ y[0] - c @ y_ref) <= 1e-9 * (1 + abs(c @ y_ref))):
            log.warning("DAQP lean path disagrees with cvxpy's solve(); using solve()")
            return None
        return lean

    def _solve_lean(self, A: np.ndarray, c: np.ndarray, lean):
        H, upper, lower, sense = lean
        k, n_rows, dim = A.shape
        y = np.full((k, dim), np.nan)
        lam = np.full((k, n_rows), np.nan)
        ok = np.zeros(k, dtype=bool)
        A = np.ascontiguousarray(A, dtype=np.float64)
        c = np.ascontiguousarray(c, dtype=np.float64)
        options = self.options
        solve = daqp.solve
        for i in range(k):
            try:
                x, _, exitflag, info = solve(H, c[i], A[i], upper, lower, sense, **options)
            except SOLVER_ERRORS as exc:
                log.debug("DAQP failed on a layout: %s", exc)
                continue
            if exitflag in _DAQP_SOLVED:
                y[i] = x
                lam[i] = info["lam"][dim:]          # skip the (absent) variable-bound duals
                ok[i] = True
        return y, lam, ok

    def solve_rays(self, A: np.ndarray, c: np.ndarray):
        lean = self.lean(A.shape[1], A.shape[2])
        if lean is None:
            return super().solve_rays(A, c)
        return self._solve_lean(A, c, lean)


_registry: dict[str, Solver] = {}
_registry_lock = threading.Lock()


def solver(name: str) -> Solver:
    """The :class:`Solver` registered under ``name`` (created on first use for an installed one)."""
    with _registry_lock:
        if name not in _registry:
            if name not in _cvxpy_installed():
                raise ConfigError(f"LP solver {name!r} is not installed (installed: {', '.join(installed_solvers())})")
            _registry[name] = {"DAQP": DaqpSolver, "HIGHS": HighsSolver}.get(name, lambda: Solver(name))()
        return _registry[name]


@contextlib.contextmanager
def use_solver(obj: Solver) -> Iterator[Solver]:
    """Register ``obj`` under ``obj.name`` for the ``with`` block (the test seam), then restore."""
    with _registry_lock:
        previous = _registry.get(obj.name)
        _registry[obj.name] = obj
    try:
        yield obj
    finally:
        with _registry_lock:
            if previous is None:
                _registry.pop(obj.name, None)
            else:
                _registry[obj.name] = previous


@functools.cache
def _cvxpy_installed() -> tuple[str, ...]:
    return tuple(cp.installed_solvers())


def installed_solvers() -> tuple[str, ...]:
    """Solver names the adapter can use: cvxpy's installed ones and any registered object."""
    with _registry_lock:
        return tuple(dict.fromkeys([*_cvxpy_installed(), *_registry]))


def check_solver(name: str, field: str) -> None:
    """ConfigError naming ``closure.<field>`` when no solver of that name is available."""
    if name not in installed_solvers():
        raise ConfigError(f"closure.{field}: LP solver {name!r} is not installed "
                          f"(installed: {', '.join(installed_solvers())})")


def policy(config: ClosureConfig | None, first: str = "lp_solver") -> tuple[Solver, ...]:
    """The solvers to try in turn, from the configuration: the one the field ``first`` names
    (lp_solver for the force-closure LPs, clamp_solver for the clamp-force LP), then
    fallback_solver."""
    cfg = ClosureConfig() if config is None else config
    check_solver(getattr(cfg, first), first)
    names = [getattr(cfg, first)]
    if cfg.fallback_solver is not None:
        check_solver(cfg.fallback_solver, "fallback_solver")
        names.append(cfg.fallback_solver)
    return tuple(solver(n) for n in dict.fromkeys(names))


# -- the ray-shooting LPs -------------------------------------------------------------------------

def ray_certified(A, c, y, lam, tol) -> np.ndarray:
    """KKT certificate of ``min c.y s.t. A y <= 1`` per layout: (K,) bool."""
    with np.errstate(invalid="ignore"):
        primal = np.max((A @ y[:, :, None])[:, :, 0], axis=1) - 1.0
        dual = np.min(lam, axis=1)
        stationarity = np.max(np.abs(c + (lam[:, None, :] @ A)[:, 0, :]), axis=1)
        value = -np.sum(c * y, axis=1)
        gap = np.abs(value - np.sum(lam, axis=1))
        scale = 1.0 + np.max(np.abs(c), axis=1)
        return ((primal <= tol) & (dual >= -tol) & (stationarity <= tol * scale)
                & (gap <= tol * (1.0 + np.abs(value))))


def solve_ray_lps(A: np.ndarray, c: np.ndarray, config: ClosureConfig | None = None):
    """K ray-shooting LPs ``min c.y s.t. A y <= 1`` under the configured solver policy.

    Parameters
    ----------
    A : (K, N, r) float
    c : (K, r) float
    config : ClosureConfig, optional
        The policy (``lp_solver``, then ``fallback_solver`` on the layouts the first leaves without
        a certificate) and ``certificate_tol``.

    Returns
    -------
    value : (K,) float
        ``-c.y`` (the ray-shooting p), NaN where every solver failed.
    lam : (K, N) float
        The constraints' duals (clipped at 0), NaN where every solver failed.
    failed_with : (K,) str
        The solvers tried, comma-separated, where every one failed; '' where solved.
    y : (K, r) float
        The primal solution, NaN where every solver failed.
    """
    cfg = ClosureConfig() if config is None else config
    solvers = policy(cfg)
    k, n_rows, dim = A.shape
    y = np.full((k, dim), np.nan)
    lam = np.full((k, n_rows), np.nan)
    done = np.zeros(k, dtype=bool)
    tried: list[str] = []
    for s in solvers:
        todo = np.flatnonzero(~done)
        if todo.size == 0:
            break
        if tried:
            log.debug("%d layouts without an LP certificate; retrying with %s", todo.size, s.name)
        ys, ls, ok = s.solve_rays(A[todo], c[todo])
        ok = ok & ray_certified(A[todo], c[todo], ys, ls, cfg.certificate_tol)
        y[todo[ok]], lam[todo[ok]], done[todo[ok]] = ys[ok], ls[ok], True
        tried.append(s.name)
    value = np.where(done, -np.sum(c * np.where(done[:, None], y, 0.0), axis=1), np.nan)
    lam = np.where(done[:, None], np.maximum(lam, 0.0), np.nan)
    failed = np.where(done, "", ", ".join(tried))
    return value, lam, failed, np.where(done[:, None], y, np.nan)


# -- a general LP ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class LPResult:
    """The outcome of :func:`solve_lp`.

    Attributes
    ----------
    status : str
        "optimal", "infeasible" or "solver_failed" (every solver of the policy failed).
    x : (n,) float or None
        The solution (None unless optimal).
    value : float
        ``c.x`` (NaN unless optimal).
    eq_duals : (n_eq,) float or None
        Duals of the equality constraints, as sensitivities: ``d value / d b_eq``.
    solver : str
        The solver that answered ('' when every one failed).
    """

    status: str
    x: np.ndarray | None
    value: float
    eq_duals: np.ndarray | None
    solver: str


def solve_lp(c, *, A_eq=None, b_eq=None, A_ub=None, b_ub=None, lower=None, upper=None,
             config: ClosureConfig | None = None, first: str = "lp_solver",
             feasibility_tol: float = 1e-7) -> LPResult:
    """``min c.x  s.t.  A_eq x = b_eq,  A_ub x <= b_ub,  lower <= x <= upper`` under the solver policy.

    Parameters
    ----------
    c : (n,) float
    A_eq, b_eq : (n_eq, n), (n_eq,) float, optional
    A_ub, b_ub : (n_ub, n), (n_ub,) float, optional
    lower, upper : (n,) float, optional
        Bounds (``-inf`` / ``inf`` entries for none).
    config : ClosureConfig, optional
        The policy: the solver the field ``first`` names, then ``fallback_solver``.
    first : str
        "lp_solver" (the default) or "clamp_solver".
    feasibility_tol : float
        A solution is accepted only if it satisfies every constraint within this tolerance,
        relative to the size of the data; otherwise the next solver is tried.

    Returns
    -------
    LPResult
    """
    c = np.asarray(c, dtype=float)
    if A_ub is not None and len(A_ub):
        raise ValueError("solve_lp takes equality constraints and bounds (add slack variables)")
    lo = None if lower is None else np.asarray(lower, float)
    hi = None if upper is None else np.asarray(upper, float)
    beq = None if b_eq is None else np.asarray(b_eq, float)
    for s in policy(config, first):
        outcome, xv, duals = s.solve_arrays(c, A_eq, beq, lo, hi)
        if outcome == "infeasible":
            return LPResult("infeasible", None, float("nan"), None, s.name)
        if outcome != "optimal" or xv is None:
            continue
        if not _feasible(xv, A_eq, beq, None, None, lo, hi, feasibility_tol):
            log.debug("%s: LP solution violates its constraints; trying the next solver", s.name)
            continue
        return LPResult("optimal", xv, float(c @ xv), duals, s.name)
    return LPResult("solver_failed", None, float("nan"), None, "")


def _feasible(x, A_eq, b_eq, A_ub, b_ub, lower, upper, tol) -> bool:
    scale = 1.0 + float(np.max(np.abs(x), initial=0.0))
    if A_eq is not None and A_eq.shape[0]:
        b = np.asarray(b_eq, float)
        if np.max(np.abs(A_eq @ x - b)) > tol * (scale + np.max(np.abs(b), initial=0.0)):
            return False
    if A_ub is not None and len(A_ub):
        b = np.asarray(b_ub, float)
        if np.max(np.asarray(A_ub) @ x - b) > tol * (scale + np.max(np.abs(b), initial=0.0)):
            return False
    with np.errstate(invalid="ignore"):
        if lower is not None and np.any(x < np.asarray(lower, float) - tol * scale):
            return False
        if upper is not None and np.any(x > np.asarray(upper, float) + tol * scale):
            return False
    return True


# -- HiGHS's banner -------------------------------------------------------------------------------

_banner_lock = threading.Lock()
_banner_shown: set[str] = set()


@contextlib.contextmanager
def _quiet(name: str):
    """HiGHS writes a banner to stdout the first time a process creates a solver; swallow it.

    The library never prints. This redirects file descriptor 1 once per process, around the
    first HiGHS solve only.
    """
    if name != "HIGHS" or name in _banner_shown:
        yield
        return
    with _banner_lock:
        _banner_shown.add(name)
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as devnull:
                os.dup2(devnull.fileno(), 1)
                yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)
