"""Locating, clamping and placement tolerance against values derived by hand.

The box is [0, 100] x [0, 60] x [0, 40] (mm). A 3-2-1 layout: primary locators on the bottom
(z = 0, inward normal +z), secondary on the front (y = 0, +y), tertiary on the left (x = 0, +x).
Rows of J are [n, r x n]:
    bottom (x, y, 0), n = +z:  [0, 0, 1,  y, -x, 0]
    front  (x, 0, z), n = +y:  [0, 1, 0, -z,  0, x]
    left   (0, y, z), n = +x:  [1, 0, 0,  0,  z, -y]
In the variable order (v_z, w_x, w_y | v_y, w_z | v_x) J is block lower triangular, so
|det J| = |det[[1, y_i, -x_i]]| * |x_5 - x_4| * 1 = 2 * (area of the primary triangle) * |x_5 - x_4|.
"""

from __future__ import annotations

import numpy as np
import pytest

import fixturekit as fk
from fixturekit.fixture.clamping import clamping_forces
from fixturekit.fixture.locating import assign_roles, locating_analysis, twist_in_words
from fixturekit.fixture.placement import placement_tolerance

PRIMARY = np.array([[10.0, 10, 0], [90, 10, 0], [50, 50, 0]])
SECONDARY = np.array([[20.0, 0, 20], [80, 0, 20]])
TERTIARY = np.array([[0.0, 30, 20]])
P321 = np.vstack([PRIMARY, SECONDARY, TERTIARY])
N321 = np.array([[0, 0, 1.0]] * 3 + [[0, 1.0, 0]] * 2 + [[1.0, 0, 0]])


def test_public_names():
    assert fk.locating_analysis is locating_analysis
    assert fk.clamping_forces is clamping_forces
    assert fk.placement_tolerance is placement_tolerance


def test_321_on_a_box_has_full_rank_and_the_hand_determinant():
    a = locating_analysis(P321, N321)
    assert a.rank == 6 and a.deterministic and a.free_motions.shape == (0, 6)
    area = 0.5 * 80 * 40                       # triangle (10,10) (90,10) (50,50)
    assert a.det == pytest.approx(2 * area * 60, rel=1e-12)     # 192000 mm^3
    assert a.warning == "" and a.redundant == 0
    assert a.d_optimality > 0 and a.e_optimality > 0 and np.isfinite(a.a_optimality)
    # the loading direction lifts the part off every locator
    assert np.all(a.jacobian @ a.loading_direction > 0)


def test_collinear_primary_locators_leave_one_rocking_motion_about_their_line():
    # primary locators on the line y = 30, z = 0. A rotation w about an x-parallel line through
    # (0, y0, z0) moves (x, y, z) by w (0, -(z - z0), y - y0): the primary locators keep v_z = 0 iff
    # y0 = 30, the front locators at z = 20 keep v_y = 0 iff z0 = 20, the left one never moves in x
    p = P321.copy()
    p[:3] = [[10, 30, 0], [50, 30, 0], [90, 30, 0]]
    a = locating_analysis(p, N321)
    assert a.rank == 5 and not a.deterministic
    assert a.free_motions.shape == (1, 6)
    t = a.free_motions[0]
    # pure rotation about +x: omega = (w, 0, 0), v = -omega x a with a = (0, 30, 20)
    w = t[3]
    assert abs(w) > 0
    expected = np.array([*-np.cross([w, 0, 0], [0, 30, 20]), w, 0, 0])
    np.testing.assert_allclose(t, expected, atol=1e-12)
    assert a.free_motions_text == ("rocks about the line through (0, 30, 20) along +x",)
    assert "not deterministic" in a.warning


def test_raising_one_locator_gives_the_hand_twist():
    # raise the third primary locator (50, 50, 0) by dh: the part tilts about the line y = 10
    # through the other two; z = (y - 10) dh / 40, so w_x = dh / 40, v_z = -10 w_x; the front
    # locators at z = 20 then need v_y = 20 w_x; nothing moves in x or about y, z
    dh = 0.02
    a = locating_analysis(P321, N321)
    twist = a.position_error([0, 0, dh, 0, 0, 0])
    wx = dh / 40
    np.testing.assert_allclose(twist, [0, 20 * wx, -10 * wx, wx, 0, 0], atol=1e-15)
    # the locator itself rises by dh, the other two stay
    d = a.displacement([0, 0, dh, 0, 0, 0], PRIMARY)
    np.testing.assert_allclose(d[:, 2], [0, 0, dh], atol=1e-15)


def test_worst_case_error_bounds_every_sampled_error_and_is_reached(rng):
    tol = 0.01
    corners = np.array([[x, y, z] for x in (0, 100) for y in (0, 60) for z in (0, 40)], float)
    a = locating_analysis(P321, N321, tolerance=tol, feature_points=corners)
    signs = rng.choice([-1.0, 1.0], size=(500, 6))
    inner = rng.uniform(-1, 1, size=(500, 6))
    for dh in np.vstack([signs, inner]) * tol:
        assert np.max(np.linalg.norm(a.displacement(dh, corners), axis=1)) <= a.worst_error * (1 + 1e-12)
    # the worst case is at a vertex of the box of errors: one of the 64 sign patterns reaches it
    import itertools
    best = max(np.max(np.linalg.norm(a.displacement(np.array(s) * tol, corners), axis=1))
               for s in itertools.product((-1, 1), repeat=6))
    assert a.worst_error == pytest.approx(best, rel=1e-12)
    assert a.rss_error <= a.worst_error * np.sqrt(6)


def test_more_than_six_locators_least_squares_and_an_over_constraint_warning():
    p = np.vstack([P321, [[50, 10, 0]]])
    n = np.vstack([N321, [[0, 0, 1.0]]])
    a = locating_analysis(p, n)
    assert a.rank == 6 and a.redundant == 1 and "over-constrained" in a.warning
    assert a.det == pytest.approx(np.sqrt(np.linalg.det(a.jacobian.T @ a.jacobian)))
    dh = np.array([0, 0, 0, 0, 0, 0, 0.01])
    t = a.position_error(dh)
    np.testing.assert_allclose(t, np.linalg.lstsq(a.jacobian, dh, rcond=None)[0])


def test_criteria_do_not_change_under_rigid_motion_and_units():
    a = locating_analysis(P321, N321)
    rot = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]) @ np.array([[1, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]])
    b = locating_analysis((P321 @ rot.T + [5, -7, 3]) * 25.4, N321 @ rot.T)
    assert b.d_optimality == pytest.approx(a.d_optimality, rel=1e-9)
    assert b.a_optimality == pytest.approx(a.a_optimality, rel=1e-9)
    assert b.e_optimality == pytest.approx(a.e_optimality, rel=1e-9)


def test_twists_in_words():
    assert twist_in_words([0, 0, 2.0, 0, 0, 0]) == "slides along +z"
    assert twist_in_words([0, 0, 0, 0, 0, 1.0]) == "rocks about the line through (0, 0, 0) along +z"


def test_free_roles_make_the_best_locating_set_locators():
    # a 3-2-1 plus a top contact: the top one must be the clamp (the others locate uniquely)
    p = np.vstack([P321, [[50, 30, 40]]])[None]
    n = np.vstack([N321, [[0, 0, -1.0]]])[None]
    roles = assign_roles(p, n, 1)
    assert list(roles[0]) == ["locator"] * 6 + ["clamp"]


# -- clamping ---------------------------------------------------------------------------------

JAWS = np.array([[0, 0, 0], [0, 0, 10.0]])
JAW_NORMALS = np.array([[0, 0, 1.0], [0, 0, -1.0]])


@pytest.mark.parametrize("mu", [0.2, 0.5])
def test_opposed_jaws_hold_a_tangential_load_through_their_midpoint_iff_t_le_2_mu_n(mu):
    # the tangential load along y lies on a cone edge of both contacts' 8-sided cones (o = +-y),
    # so the linearised cone is exact there
    N = 100.0
    for T in (0.5 * 2 * mu * N, 0.999 * 2 * mu * N, 1.001 * 2 * mu * N, 1.5 * 2 * mu * N):
        load = np.array([0, T, 0, *np.cross([0, 0, 5.0], [0, T, 0])])
        res = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], load, mu=mu, ratings=N)
        assert res.holds == (T <= 2 * mu * N)
        if res.holds:
            assert res.clamp_forces[0] == pytest.approx(T / (2 * mu), rel=1e-6)
            assert res.locator_forces[0, 0] == pytest.approx(T / (2 * mu), rel=1e-6)
        assert res.capacity == pytest.approx(2 * mu * N / T, rel=1e-6)


def test_a_load_pushed_straight_into_a_locator_needs_no_clamp_force():
    load = np.array([0, 0, -500.0, 0, 0, 0])               # straight down onto the bottom jaw
    res = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], load, mu=0.3)
    assert res.holds and res.total_clamp_force == pytest.approx(0, abs=1e-6)
    assert res.locator_forces[0, 0] == pytest.approx(500, rel=1e-6) and res.carrying[0, 0]
    assert np.isnan(res.capacity)                          # no rating given


def test_frictionless_part_cannot_hold_a_load_pulling_it_off_an_unopposed_locator():
    # 3-2-1 locators plus one clamp on top; pull the part off the left locator (+x): only a clamp
    # opposing it, or friction, could hold that, and there is neither
    p = np.vstack([P321, [[50, 30, 40]]])
    n = np.vstack([N321, [[0, 0, -1.0]]])
    roles = ["locator"] * 6 + ["clamp"]
    centre = np.array([50, 30, 20.0])
    off = np.array([10.0, 0, 0])
    res = clamping_forces(p, n, roles, np.concatenate([off, np.cross(centre, off)]), mu=0.0)
    assert not res.holds and res.status == "infeasible"
    # pushing it onto that locator instead is held without clamp force
    on = -off
    res = clamping_forces(p, n, roles, np.concatenate([on, np.cross(centre, on)]), mu=0.0)
    assert res.holds and res.total_clamp_force == pytest.approx(0, abs=1e-6)
    # and the top clamp alone holds a lifting load through the centre, with clamp force = the load
    up = np.array([0, 0, 50.0])
    res = clamping_forces(p, n, roles, np.concatenate([up, np.cross(centre, up)]), mu=0.0)
    assert res.holds and res.clamp_forces[0] == pytest.approx(50, rel=1e-6)


def test_one_preload_holds_every_load_case():
    loads = np.array([[0, 0, -100.0, 0, 0, 0], [0, 60.0, 0, *np.cross([0, 0, 5.0], [0, 60, 0])]])
    res = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], loads, mu=0.3)
    assert res.holds and res.clamp_forces[0] == pytest.approx(100, rel=1e-6)   # the second case's need
    assert res.locator_forces.shape == (2, 1)


def test_clamping_validates_its_arguments():
    with pytest.raises(ValueError, match="roles"):
        clamping_forces(JAWS, JAW_NORMALS, ["locator", "support"], [0] * 6, mu=0.3)
    with pytest.raises(ValueError, match="loads"):
        clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], [0] * 5, mu=0.3)


# -- placement tolerance ----------------------------------------------------------------------

def test_placement_tolerance_is_certified_by_sampling(rng):
    # a box layout, every contact on a planar face: move every contact anywhere within r on its
    # face (normals unchanged) and force closure holds
    p = np.array([[10, 10, 0], [90, 50, 0], [50, 30, 40], [0, 30, 20], [100, 30, 20]], float)
    n = np.array([[0, 0, 1], [0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0]], float)
    r = placement_tolerance(p[None], n[None], mu=0.3)[0]
    assert 0 < r < 50
    for _ in range(300):
        moved = p.copy()
        for i in range(len(p)):
            tangent = rng.normal(size=3)
            tangent -= (tangent @ n[i]) * n[i]
            moved[i] += tangent / np.linalg.norm(tangent) * r * rng.uniform(0.5, 1.0)
        assert fk.ray_shooting_test(moved, n, mu=0.3).force_closure
    # a layout that is not force closure has no tolerance
    r_open = placement_tolerance(p[None, :2], n[None, :2], mu=0.3)[0]
    assert np.isnan(r_open) or r_open == 0


def test_placement_tolerance_on_a_cylinder_accounts_for_the_turning_normal(rng):
    # three contacts around a cylinder of radius 20 plus end faces: moving on the cylinder turns
    # the normal by arc / R
    R = 20.0
    ang = np.radians([0, 120, 240])
    p = np.vstack([np.column_stack([R * np.cos(ang), R * np.sin(ang), [10, 10, 10]]), [[0, 0, 0], [0, 0, 20]]])
    n = np.vstack([np.column_stack([-np.cos(ang), -np.sin(ang), [0, 0, 0]]), [[0, 0, 1], [0, 0, -1]]])
    kappa = np.array([1 / R, 1 / R, 1 / R, 0, 0])
    r = placement_tolerance(p[None], n[None], kappa[None], mu=0.3)[0]
    flat = placement_tolerance(p[None], n[None], mu=0.3)[0]
    assert 0 < r < flat
    for _ in range(200):
        moved, normals = p.copy(), n.copy()
        for i in range(3):
            da = rng.uniform(-1, 1) * r / R / np.sqrt(2)
            dz = rng.uniform(-1, 1) * r / np.sqrt(2)
            a = ang[i] + da
            moved[i] = [R * np.cos(a), R * np.sin(a), 10 + dz]
            normals[i] = [-np.cos(a), -np.sin(a), 0]
        for i in (3, 4):
            d = rng.normal(size=2)
            moved[i, :2] += d / np.linalg.norm(d) * r * rng.uniform()
        assert fk.ray_shooting_test(moved, normals, mu=0.3).force_closure


def test_frictionless_clamp_forces_agree_with_an_independent_linprog(rng):
    """mu = 0: each contact force is f_i n_i, so the LP is small enough to write out by hand."""
    from scipy.optimize import linprog

    p = np.vstack([P321, [[50, 30, 40], [50, 60, 20], [100, 30, 20]]])
    n = np.vstack([N321, [[0, 0, -1.0], [0, -1.0, 0], [-1.0, 0, 0]]])
    roles = ["locator"] * 6 + ["clamp"] * 3
    G = np.concatenate([n, np.cross(p, n)], axis=1).T                # (6, 9): wrench of a unit push
    for _ in range(20):
        L = 2
        loads = np.concatenate([rng.normal(size=(L, 3)) * 100, rng.normal(size=(L, 3)) * 2000], axis=1)
        res = clamping_forces(p, n, roles, loads, mu=0.0)
        # variables: P (3), then f (L x 9); f_l,clamp = P; G f_l = -w_l; everything >= 0
        nv = 3 + 9 * L
        A_eq, b_eq = [], []
        for case in range(L):
            for row in range(6):
                a = np.zeros(nv)
                a[3 + 9 * case: 3 + 9 * case + 9] = G[row]
                A_eq.append(a)
                b_eq.append(-loads[case, row])
            for k in range(3):
                a = np.zeros(nv)
                a[3 + 9 * case + 6 + k] = 1.0
                a[k] = -1.0
                A_eq.append(a)
                b_eq.append(0.0)
        ref = linprog(np.r_[np.ones(3), np.zeros(9 * L)], A_eq=np.array(A_eq), b_eq=b_eq,
                      bounds=[(0, None)] * nv, method="highs")
        assert res.holds == (ref.status == 0)
        if res.holds:
            assert res.total_clamp_force == pytest.approx(ref.fun, rel=1e-6, abs=1e-6)


def test_placement_tolerance_caps_the_cone_as_ranking_does():
    """The hull is built with at most max_cone_sides-sided cones (a 100-sided hull takes a minute in
    qhull): 100 sides capped at 8 give exactly the 8-sided radius, and that radius is still a
    certified one (the inscribed 8-sided cone lies inside the 100-sided one, so it is no larger)."""
    from fixturekit.fixture.placement import placement_tolerance

    p = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0.3]])
    n = -p / np.linalg.norm(p, axis=1, keepdims=True)
    capped = placement_tolerance(p[None], n[None], mu=0.5, cone_sides=100)[0]
    eight = placement_tolerance(p[None], n[None], mu=0.5, cone_sides=8)[0]
    fine = placement_tolerance(p[None], n[None], mu=0.5, cone_sides=16, max_cone_sides=16)[0]
    assert capped == eight
    assert 0 < eight <= fine * (1 + 1e-12)
    with pytest.raises(ValueError, match="max_cone_sides must be an integer >= 3"):
        placement_tolerance(p[None], n[None], mu=0.5, max_cone_sides=2)


def test_clamping_duals_are_the_sensitivity_of_the_total_preload_to_each_load():
    """d total / d w_l from the LP's duals against central differences of re-solved LPs."""
    p = np.vstack([P321, [[50, 30, 40], [20, 60, 25]]])
    n = np.vstack([N321, [[0, 0, -1.0], [0, -1.0, 0]]])
    roles = ["locator"] * 6 + ["clamp", "clamp"]
    loads = np.array([[30.0, 20, 80, 500, -300, 200], [0, 0, 120, 0, 0, 0]])
    res = clamping_forces(p, n, roles, loads, mu=0.3)
    assert res.holds and res.total_clamp_force > 0 and res.duals.shape == (2, 6)
    h = 1e-3
    for case in range(2):
        for j in range(6):
            step = np.zeros_like(loads)
            step[case, j] = h * (1.0 if j < 3 else 10.0)
            up = clamping_forces(p, n, roles, loads + step, mu=0.3).total_clamp_force
            down = clamping_forces(p, n, roles, loads - step, mu=0.3).total_clamp_force
            assert res.duals[case, j] == pytest.approx((up - down) / (2 * step[case, j]), abs=1e-4)


def test_clamping_uses_the_configured_solver_policy():
    """closure.clamp_solver (HiGHS on the arrays) first, then closure.fallback_solver."""
    from lp_doubles import BrokenSolver, replaced

    from fixturekit.config import ClosureConfig

    load = np.array([0, 60.0, 0, *np.cross([0, 0, 5.0], [0, 60, 0])])
    ref = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], load, mu=0.3)
    with replaced(BrokenSolver("HIGHS")):                   # the fallback (CLARABEL here) answers alone
        alone = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], load, mu=0.3,
                                config=ClosureConfig(fallback_solver="CLARABEL"))
        assert alone.total_clamp_force == pytest.approx(ref.total_clamp_force, rel=1e-6)
        res = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], load, mu=0.3,
                              config=ClosureConfig(fallback_solver=None))
    assert res.status == "solver_failed" and not res.holds and np.isnan(res.duals).all()
    other = clamping_forces(JAWS, JAW_NORMALS, ["locator", "clamp"], load, mu=0.3,
                            config=ClosureConfig(clamp_solver="CLARABEL", fallback_solver=None))
    assert other.total_clamp_force == pytest.approx(ref.total_clamp_force, rel=1e-6)


def test_side_locators_on_a_faceted_cylinder_leave_its_spin_free():
    """Three locators on a shaft's end face and three on its faceted mantle: every mantle normal is
    a facet's, a fraction of a degree off radial, so the Jacobian has full rank in exact arithmetic,
    but a locator error of the tolerance would spin the part by kilometres. It is not deterministic:
    the free motion is the turn about the shaft's axis."""
    import trimesh

    shaft = trimesh.creation.cylinder(radius=15.0, height=120.0, sections=128)
    shaft.apply_translation((0.0, 0.0, 60.0))
    ends = np.array([[-8.0, -9.0, 0.0], [12.0, -4.0, 0.0], [0.0, 12.0, 0.0]])
    # three mantle points at 212°, 215° and 165° around the axis, on their facets
    angles = np.radians([212.0, 215.0, 165.0])
    heights = np.array([28.0, 12.0, 67.0])
    targets = np.column_stack([16.0 * np.cos(angles), 16.0 * np.sin(angles), heights])
    side, _, tri = trimesh.proximity.closest_point(shaft, targets)
    inward = -shaft.face_normals[tri]
    assert np.all(np.abs(inward[:, 2]) < 1e-9)
    radial = -side[:, :2] / np.linalg.norm(side[:, :2], axis=1, keepdims=True)
    off = np.degrees(np.arccos(np.clip(np.sum(inward[:, :2] * radial, axis=1), -1, 1)))
    assert np.all(off < 1.5) and np.any(off > 0.01)          # facet normals, not quite radial
    la = locating_analysis(np.vstack([ends, side]), np.vstack([np.tile([0.0, 0.0, 1.0], (3, 1)), inward]),
                           tolerance=0.1)
    assert la.rank == 5 and not la.deterministic and np.isnan(la.worst_error)
    (twist,) = la.free_motions
    omega = twist[3:] / np.linalg.norm(twist[3:])
    assert abs(omega[2]) > 0.999                              # a turn about the axis (+z)
    assert "+z" in la.free_motions_text[0]


def _clamp_lps(rng, count: int):
    """The LPs a clamping solves (the wedge test, the preloads, the capacity) for ``count`` random
    3-2-1-like layouts with three clamps and 13 load cases: (c, A_eq, b_eq, lower, upper)."""
    from fixturekit.fixture.clamping import _ClampLP

    out = []
    for _ in range(count):
        p = rng.uniform(0, 100, (9, 3))
        n = rng.normal(size=(9, 3)) + np.repeat([[0, 0, 2.0], [0, 2.0, 0], [2.0, 0, 0], [0, 0, -2.0]],
                                                [3, 2, 1, 3], axis=0)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        roles = np.array(["locator"] * 6 + ["clamp"] * 3, dtype=object)
        w = rng.normal(scale=50.0, size=(13, 6))
        lp_ = _ClampLP(p, n, roles, w, 0.3, 8, np.full(3, 5.0), None)
        cols = (lp_.loc_idx[:, None] * lp_.sides + np.arange(lp_.sides)).ravel()
        wedge = np.vstack([lp_.W[:, cols], np.ones((1, len(cols)))])
        out.append((np.zeros(len(cols)), wedge, np.r_[np.zeros(6), 1.0], np.zeros(len(cols)), None))
        for with_t in (False, True):
            A, b = lp_._matrices(with_t)
            n_var = A.shape[1]
            cost = np.r_[np.zeros(n_var - 1), -1.0] if with_t else np.r_[np.zeros(n_var - 3), np.ones(3)]
            upper = np.full(n_var, np.inf)
            upper[-1] = 1e6 if with_t else np.inf
            out.append((cost, A, b, np.zeros(n_var), upper))
    return out


def test_the_lean_highs_path_answers_as_linprog_bit_for_bit(rng):
    """HighsSolver's direct call of SciPy's HiGHS equals scipy.optimize.linprog(method="highs"):
    the same outcome, and x and the equality duals identical to the last bit (dense and sparse
    constraints, feasible and infeasible LPs)."""
    from fixturekit.closure.lp import HighsSolver, linprog_reference

    outcomes = set()
    for c, A, b, lower, upper in _clamp_lps(rng, 12):
        fast = HighsSolver().solve_arrays(c, A, b, lower, upper)
        slow = linprog_reference(c, A, b, lower, upper)
        outcomes.add(slow[0])
        assert fast[0] == slow[0]
        if slow[0] == "optimal":
            assert np.array_equal(fast[1], slow[1]) and np.array_equal(fast[2], slow[2])
    assert outcomes == {"optimal", "infeasible"}
