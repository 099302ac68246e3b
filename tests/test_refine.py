"""The planner finds the best layout: the LP's sensitivity, refinement on the surface, warm starts.

The reference values are independent of the search: the paper's optimum layout of Example 2
(u15) scored on the same jar mesh, finite differences of p, and the surface geometry itself.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import trimesh
from configs import GRASP

from fixturekit import load_part, ray_shooting_batch, run_study, segment_faces
from fixturekit.closure.ray_shooting import ray_shooting_gradient
from fixturekit.closure.wrenches import primitive_wrenches
from fixturekit.io.part import part_from_mesh
from fixturekit.planning.refine import FaceSurface, refine_layouts
from fixturekit.study.check import check_layouts_given

PI = math.pi


def _random_layouts(rng, k, m):
    """Contacts on a unit sphere with inward normals: full rank, mostly force-closure."""
    p = rng.normal(size=(k, m, 3))
    p /= np.linalg.norm(p, axis=2, keepdims=True)
    return p, -p


def test_the_lp_sensitivity_is_the_derivative_of_p():
    """dp/dW from the LP's primal and dual matches central differences of p itself."""
    rng = np.random.default_rng(3)
    P, N = _random_layouts(rng, 6, 4)
    batch, grad, centroid, length = ray_shooting_gradient(P, N, mu=0.3, cone_sides=8)
    W0 = primitive_wrenches(P, N, mu=0.3, cone_sides=8, reference=centroid, length=length)
    h = 1e-6
    checked = 0
    for k in range(len(P)):
        if not batch.force_closure[k]:
            continue
        for i in range(4):
            for d in range(3):
                Pp, Pm = P[k:k + 1].copy(), P[k:k + 1].copy()
                Pp[0, i, d] += h
                Pm[0, i, d] -= h
                fd = (ray_shooting_batch(Pp, N[k:k + 1], mu=0.3, cone_sides=8).p[0]
                      - ray_shooting_batch(Pm, N[k:k + 1], mu=0.3, cone_sides=8).p[0]) / (2 * h)
                Wp = primitive_wrenches(Pp, N[k:k + 1], mu=0.3, cone_sides=8, reference=centroid[k:k + 1],
                                        length=length[k:k + 1])
                predicted = float(np.sum(grad[k] * (Wp[0] - W0[k]))) / h
                assert predicted == pytest.approx(fd, rel=1e-3, abs=1e-5)
                checked += 1
    assert checked >= 24


def _jar_u(u):
    """Contacts of the paper's jar parametrisation u = [v1 phi1 v2 phi2 rho theta] (on S, S, P)."""
    v1, f1, v2, f2, rho, th = u
    pts, nrm = [], []
    for v, f in ((v1, f1), (v2, f2)):
        R = 10 * math.cos(PI * v / 30) + 20
        dR = -10 * PI / 30 * math.sin(PI * v / 30)
        pts.append([R * math.cos(f), R * math.sin(f), v])
        # outward normal of the surface of revolution: (cos f, sin f, -dR) / |.|; inward is minus
        n = np.array([math.cos(f), math.sin(f), -dR])
        nrm.append(-n / np.linalg.norm(n))
    pts.append([rho * math.cos(th), rho * math.sin(th), -20.0])
    nrm.append([0.0, 0.0, 1.0])
    return np.array(pts), np.array(nrm)


def test_the_jar_of_example_2_reaches_the_papers_optimum(parts_dir):
    """Default settings, 3 contacts, mu 0.3, n 8: best p within 2% of the paper's u15 on the mesh.

    The paper's optimum layout is projected onto the same mesh (its contacts snapped to the
    faceted surface, with the mesh's normals there) and scored by `check`: that is the value the
    study must reach (or beat).
    """
    path = parts_dir / "jar.stl"
    config = GRASP.replace(contacts=3, mu=0.3, cone_sides=8)
    pts, _ = _jar_u([5.9022, 0.0160 * PI, 5.8499, 1.0238 * PI, 0.0008, 0.0990 * PI])
    mesh = load_part(path).mesh
    on_mesh, _, tri = mesh.nearest.on_surface(pts)
    given = pd.DataFrame({"layout_id": 1, "x": on_mesh[:, 0], "y": on_mesh[:, 1], "z": on_mesh[:, 2],
                          "nx": -mesh.face_normals[tri, 0], "ny": -mesh.face_normals[tri, 1],
                          "nz": -mesh.face_normals[tri, 2]})
    paper = check_layouts_given(path, given, config)
    p_paper = float(paper.layouts["p"].iloc[0])
    assert paper.layouts["status"].iloc[0] == "OK" and 0.01 < p_paper < 0.05

    result = run_study(path, config)
    assert result.best["p"] <= 1.02 * p_paper
    assert result.summary["search"]["stop"] in ("complete", "converged")


def test_refinement_keeps_contacts_on_their_faces(parts_dir):
    """Refined contacts lie on the mesh, on their own face, inset from its edge, with its normal."""
    part = load_part(parts_dir / "jar.stl")
    faces = segment_faces(part)
    inset = 1.0
    surface = FaceSurface(part.mesh, faces, inset)
    pts, _ = _jar_u([30, 0.9 * PI, 25, 1.9 * PI, 5, 0])
    snapped, _, tri = part.mesh.nearest.on_surface(pts)
    face = faces.triangle_face[tri]
    start_p, start_n, ok = surface.project(snapped, face)
    assert ok.all()
    out = refine_layouts(surface, start_p[None], start_n[None], face[None], mu=0.3, cone_sides=8,
                         closure_config=GRASP.closure, step=5.0, min_step=0.01, iterations=30)
    assert out.p[0] < out.p_start[0]
    _, dist, tri = part.mesh.nearest.on_surface(out.points[0])
    assert np.all(dist < 1e-6)
    assert np.array_equal(faces.triangle_face[tri], face)
    # the normals are the mesh's own (unit, inward, within the facets' spread of the triangle's)
    assert np.allclose(np.linalg.norm(out.normals[0], axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", out.normals[0], -part.mesh.face_normals[tri]) > math.cos(math.radians(10)))
    # and the reported p is the layout's own
    again = ray_shooting_batch(out.points, out.normals, mu=0.3, cone_sides=8).p[0]
    assert again == pytest.approx(out.p[0], rel=1e-9, abs=1e-12)


def test_a_seeded_study_never_reports_a_worse_best(parts_dir):
    """A study shown a good layout reports a best at least as good, however small its budget."""
    path = parts_dir / "l_bracket.stl"
    good = run_study(path, GRASP.replace(contacts=4, max_layouts=3000, analysis_top=5))
    best = good.layout_contacts(int(good.best["layout_id"]))
    poor = GRASP.replace(contacts=4, max_layouts=50, starts=1, refine_top=0)
    seeded = run_study(path, poor, seed_layouts=best)
    assert seeded.best["p"] <= good.best["p"] + 1e-9
    assert (seeded.layouts["origin"] == "seed").sum() == 1
    assert seeded.summary["search"]["seed_layouts"] == 1


def test_the_search_is_deterministic_and_says_why_it_stopped(parts_dir):
    # a smaller budget than the default: the same search, and less likely to stop on the clock
    config = GRASP.replace(contacts=4, seed=3, max_layouts=5000, refine_top=2, analysis_top=5)
    a = run_study(parts_dir / "flange.stl", config)
    b = run_study(parts_dir / "flange.stl", config)
    pd.testing.assert_frame_equal(a.layouts, b.layouts)
    s = a.summary["search"]
    assert s["stop"] in ("complete", "converged", "budget", "time") and s["stop_reason"]
    history = np.array([(n, np.inf if p is None else p) for n, p in s["history"]])
    assert np.all(np.diff(history[:, 0]) > 0) and np.all(np.diff(history[:, 1]) <= 0)


def test_friction_never_makes_the_best_worse_when_seeded(parts_dir):
    """p of a fixed layout never rises with mu, so a study seeded with the lower-mu best cannot
    report a worse best at higher mu."""
    path = parts_dir / "l_bracket.stl"
    bests = []
    seed = None
    for mu in (0.2, 0.4, 0.6):
        result = run_study(path, GRASP.replace(mu=mu, max_layouts=3000, refine_top=2, analysis_top=5),
                           seed_layouts=seed)
        bests.append(float(result.best["p"]))
        seed = result.layout_contacts(int(result.best["layout_id"]))
    assert bests[0] >= bests[1] >= bests[2]


def test_ties_at_p_zero_are_ranked_by_epsilon(tmp_path):
    """Two opposed pairs on a cube reach p = 0 (an independent optimiser finds 1.8e-6, the old
    search reported 0.0071); such ties are ranked by epsilon (the part-referenced Ferrari-Canny
    quality), larger first, and each epsilon is the depth of the origin in the wrench hull with
    moments about the part's centre of mass over its radius: no direction's support is below it,
    and some hull facet touches the ball of that radius."""
    path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(20, 20, 20)).export(path)
    result = run_study(path, GRASP.replace(contacts=4))
    ranked = result.ranked
    assert result.best["p"] <= 1e-3
    tied = ranked[ranked["p"] <= result.config.ranking.p_tie].head(20)
    assert len(tied) >= 2 and tied["epsilon"].notna().all()
    assert tied["epsilon"].is_monotonic_decreasing
    rng = np.random.default_rng(0)
    u = rng.normal(size=(20000, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for _, row in tied.head(3).iterrows():
        c = result.layout_contacts(int(row["layout_id"]))
        pts, nrm = c[["x", "y", "z"]].to_numpy(), c[["nx", "ny", "nz"]].to_numpy()
        # epsilon's reference: the part's centre of mass and its largest vertex distance from it
        centre = np.asarray(result.part.mesh.center_mass)
        radius = np.max(np.linalg.norm(result.part.mesh.vertices - centre, axis=1))
        W = primitive_wrenches(pts, nrm, mu=0.3, cone_sides=8, reference=centre, length=radius)
        support = np.max(u @ W, axis=1)
        assert support.min() >= row["epsilon"] - 1e-9
        assert support.min() <= row["epsilon"] * 1.5


def test_pull_in_takes_a_point_by_a_faces_edge_to_the_inset_and_leaves_the_others():
    """A 100 x 60 x 40 box: a point on its bottom face 0.3 insets from one edge goes in to 1.05
    insets (the projection then takes it); one by a corner ends in from both edges; one well inside,
    and one on a face without a boundary segment near, do not move."""
    part = part_from_mesh(trimesh.creation.box((100.0, 60.0, 40.0)), name="box")
    faces = segment_faces(part)
    inset = 4.0
    surface = FaceSurface(part.mesh, faces, inset)
    pts = np.array([[10.0, -30.0 + 0.3 * inset, -20.0],            # by the y = -30 edge
                    [-50.0 + 1.0, -30.0 + 2.0, -20.0],             # by the corner (-50, -30)
                    [0.0, 0.0, -20.0]])                            # well inside
    _, _, tri = part.mesh.nearest.on_surface(pts)
    face = faces.triangle_face[tri]
    assert len(set(face.tolist())) == 1
    _, _, ok = surface.project(pts, face)
    assert ok.tolist() == [False, False, True]
    pulled = surface.pull_in(pts, face)
    _, _, ok = surface.project(pulled, face)
    assert ok.all()
    np.testing.assert_allclose(pulled[0], [10.0, -30.0 + 1.05 * inset, -20.0], atol=1e-9)
    assert pulled[1][0] >= -50.0 + inset - 1e-9 and pulled[1][1] >= -30.0 + inset - 1e-9 and pulled[1][2] == -20.0
    np.testing.assert_array_equal(pulled[2], pts[2])
