"""Locating analysis: does a set of locators fix the part's position, and how well?

For locators at points r_i with unit inward normals n_i, a small rigid motion of the part, the
twist ``(v, omega)`` (v the velocity of the part's origin, omega its angular velocity), moves the
part's material at r_i by ``v + omega x r_i``; the locator feels the normal part of it,

    (J @ twist)_i = n_i . v + (r_i x n_i) . omega,      J rows [n_i, r_i x n_i]   (Asada & By 1985)

rank J = 6 is *deterministic location*: no motion keeps every locator in touch. The null space of J
holds the motions the locators leave free. A locator whose tip is off by dh_i along its normal moves
the part by the twist solving ``J @ twist = dh`` (least squares with more than six locators), and a
point x of the part then moves by ``v + omega x x``.

The optimality criteria are computed on a dimensionless Jacobian: moments about the locators'
centroid divided by the locators' RMS distance from that centroid (the characteristic length of
:func:`fixturekit.wrenches.characteristic_length`), so they do not change under a rigid motion or a
change of units.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from .wrenches import characteristic_length

__all__ = ["LocatingAnalysis", "assign_roles", "locating_analysis", "locator_jacobian", "twist_in_words"]

#: a singular value below this fraction of the largest is zero (rank, null space)
_RANK_RTOL = 1e-9
#: at most this many locators get the exact worst case (a vertex search over 2**m sign patterns);
#: more get the sum-of-columns bound, which is never below it
_EXACT_WORST_CASE = 12


def locator_jacobian(points, normals) -> np.ndarray:
    """The locator Jacobian J with rows ``[n_i, r_i x n_i]``.

    Parameters
    ----------
    points : (..., m, 3) array_like
        Locator contact points (length units).
    normals : (..., m, 3) array_like
        Inward normals (normalised here).

    Returns
    -------
    (..., m, 6) float
        ``J @ (v, omega)`` is each locator's normal velocity (v: velocity of the origin).
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return np.concatenate([n, np.cross(p, n)], axis=-1)


#: a free motion's rotation below this fraction of its translation over the part's size is a
#: slide; a pitch, or a coordinate, below this fraction of the size is zero (SVD noise)
_WORDS_RTOL = 1e-6


def _fmt(x: np.ndarray, zero: float) -> str:
    x = np.where(np.abs(x) < zero, 0.0, x)
    return "(" + ", ".join(f"{v:.4g}" for v in x) + ")"


_AXES = {0: "x", 1: "y", 2: "z"}


def _direction(d: np.ndarray) -> str:
    d = d / np.linalg.norm(d)
    i = int(np.argmax(np.abs(d)))
    if abs(abs(d[i]) - 1.0) < _WORDS_RTOL:
        return ("+" if d[i] > 0 else "-") + _AXES[i]
    return _fmt(d, _WORDS_RTOL)


def twist_in_words(twist, *, length: float = 1.0) -> str:
    """A rigid motion in words: "slides along +x", "rocks about the line through (..) along (..)".

    Parameters
    ----------
    twist : (6,) array_like
        ``(v, omega)``, v the velocity of the origin.
    length : float
        The part's size: a rotation with ``|omega| * length`` below ``1e-6 |v|`` is a slide, and a
        pitch or a coordinate below ``1e-6 * length`` is zero.

    Returns
    -------
    str
    """
    t = np.asarray(twist, dtype=float)
    v, w = t[:3], t[3:]
    nw, nv = float(np.linalg.norm(w)), float(np.linalg.norm(v))
    if nw * length <= _WORDS_RTOL * nv or nw == 0.0:
        return f"slides along {_direction(v)}"
    axis = w / nw
    point = np.cross(w, v) / nw**2            # the point of the screw axis nearest the origin
    pitch = float(np.dot(w, v)) / nw**2
    # a free motion's sign is arbitrary: show the axis with its largest component positive
    axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
    where = _fmt(point, _WORDS_RTOL * length)
    if abs(pitch) <= _WORDS_RTOL * length:
        return f"rocks about the line through {where} along {_direction(axis)}"
    return f"screws about the line through {where} along {_direction(axis)} (pitch {pitch:.4g})"


@dataclass(frozen=True)
class LocatingAnalysis:
    """What a set of locators does to the part's position (:func:`locating_analysis`).

    Attributes
    ----------
    jacobian : (m, 6) float
        J, rows ``[n_i, r_i x n_i]`` (moments about the origin).
    rank : int
    deterministic : bool
        rank J == 6.
    free_motions : (6 - rank, 6) float
        Unit twists (v, omega) the locators leave free: ``J @ twist == 0``. Pure translations come
        first.
    free_motions_text : tuple of str
        Each free motion in words (:func:`twist_in_words`).
    det : float
        ``|det J|`` for 6 locators, ``sqrt(det(J^T J))`` for more (length**3); 0 unless
        deterministic.
    length : float
        The characteristic length of the scaled criteria: the locators' RMS distance from their
        centroid.
    d_optimality : float
        ``det(Js^T Js)`` of the scaled Jacobian (moments about the locators' centroid over
        ``length``); larger is better, 0 unless deterministic.
    a_optimality : float
        ``trace((Js^T Js)^-1)``; smaller is better, inf unless deterministic.
    e_optimality : float
        The smallest eigenvalue of ``Js^T Js``; larger is better, 0 unless deterministic.
    loading_direction : (6,) float or None
        A unit twist that lifts the part off every locator (``J @ twist > 0``): the way to push the
        part onto all its locators is against it. None when no such motion exists (for example
        when locators face each other).
    redundant : int
        Locators beyond the rank (``m - rank``).
    warning : str
        "" or one sentence (over-constrained, or not deterministic).
    tolerance : float or None
        The locator tolerance the error figures use (|dh_i| <= tolerance).
    worst_error : float
        The largest displacement of any feature point over every locator error |dh_i| <= tolerance
        (NaN without a tolerance or unless deterministic).
    rss_error : float
        The largest root-sum-square displacement of a feature point, ``tolerance * |M|_F`` with M
        the 3 x m map from dh to the point's displacement.
    worst_point : (3,) float
        The feature point that moves most (NaN without a tolerance).
    """

    jacobian: np.ndarray
    rank: int
    deterministic: bool
    free_motions: np.ndarray
    free_motions_text: tuple[str, ...]
    det: float
    length: float
    d_optimality: float
    a_optimality: float
    e_optimality: float
    loading_direction: np.ndarray | None
    redundant: int
    warning: str
    tolerance: float | None = None
    worst_error: float = float("nan")
    rss_error: float = float("nan")
    worst_point: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))

    def position_error(self, dh) -> np.ndarray:
        """The part's twist for locator normal errors ``dh``.

        Parameters
        ----------
        dh : (m,) array_like
            Each locator's tip error along its inward normal (length units; positive: the locator
            stands further into the part's side, pushing the part along its normal).

        Returns
        -------
        (6,) float
            ``(v, omega)`` solving ``J @ twist = dh`` (least squares with more than six locators,
            the minimum-norm solution when not deterministic).
        """
        dh = np.asarray(dh, dtype=float)
        if dh.shape != (self.jacobian.shape[0],):
            raise ValueError(f"dh must have shape ({self.jacobian.shape[0]},), got {dh.shape}")
        return np.linalg.lstsq(self.jacobian, dh, rcond=None)[0]

    def displacement(self, dh, points) -> np.ndarray:
        """(n, 3) displacement ``v + omega x x`` of each of ``points`` (n, 3) for errors ``dh``."""
        t = self.position_error(dh)
        x = np.asarray(points, dtype=float).reshape(-1, 3)
        return t[:3] + np.cross(t[3:], x)


def _axis_aligned(B: np.ndarray, key: np.ndarray) -> np.ndarray:
    """(6, k) a basis of span(B) whose ``key`` parts (3, k) line up with coordinate axes where possible.

    The coordinate axis closest to span(key) is taken first (its projection), then the next
    closest orthogonal to it, and so on; ``key`` must have full column rank.
    """
    k = B.shape[1]
    q, _ = np.linalg.qr(key)                              # orthonormal basis of span(key)
    chosen: list[np.ndarray] = []
    axes = list(np.eye(3))
    for _ in range(k):
        best, best_norm = None, -1.0
        for e in axes:
            d = q @ (q.T @ e)
            for c in chosen:
                d = d - (c @ d) * c
            if np.linalg.norm(d) > best_norm + 1e-12:
                best, best_norm = d, float(np.linalg.norm(d))
        if best is None or best_norm < 1e-9:
            # fewer axes than freedoms: fall back to the remaining directions of span(key)
            rest = q - sum(np.outer(c, c @ q) for c in chosen) if chosen else q
            best = np.linalg.svd(rest)[0][:, 0]
        best = best / np.linalg.norm(best)
        chosen.append(best)
    target = np.stack(chosen, axis=1)                     # (3, k) in span(key)
    coeffs = np.linalg.lstsq(key, target, rcond=None)[0]   # key @ coeffs = target
    return B @ coeffs


def _null_space(basis: np.ndarray) -> np.ndarray:
    """(k, 6) unit twists spanning the null space given by ``basis`` (6, k): slides first, then
    turns, each along coordinate axes where possible."""
    null, _ = np.linalg.qr(basis)                        # orthonormal (6, k)
    # slides: combinations with zero omega (the kernel of null's omega rows)
    _, s, wt = np.linalg.svd(null[3:], full_matrices=True)
    r_w = int(np.sum(s > _RANK_RTOL))                  # null is orthonormal: s <= 1
    slides, turns = null @ wt[r_w:].T, null @ wt[:r_w].T
    parts = []
    if slides.shape[1]:
        parts.append(_axis_aligned(slides, slides[:3]))
    if turns.shape[1]:
        if slides.shape[1]:
            # take the slides out of the turns' velocity, so each turn's axis is where it turns
            turns = turns - slides @ np.linalg.pinv(slides[:3]) @ turns[:3]
        parts.append(_axis_aligned(turns, turns[3:]))
    out = np.concatenate(parts, axis=1).T
    out = out / np.linalg.norm(out, axis=1, keepdims=True)
    sign = np.sign(out[np.arange(len(out)), np.argmax(np.abs(out), axis=1)])
    return out * sign[:, None]


def _from_scaled(ts: np.ndarray, centroid: np.ndarray, length: float) -> np.ndarray:
    """(k, 6) twists about the origin from twists (v', w') of the scaled Jacobian.

    ``J (v, w) = Js (v + w x c, L w)``, so ``w = w' / L`` and ``v = v' - w x c``.
    """
    w = ts[:, 3:] / length
    return np.concatenate([ts[:, :3] - np.cross(w, centroid), w], axis=1)


def _loading_direction(Js: np.ndarray, centroid: np.ndarray, length: float) -> np.ndarray | None:
    """A unit twist with ``J t > 0`` (lifting the part off every locator), or None."""
    m = Js.shape[0]
    # a twist with Js t >= 1; the box keeps the LP bounded (the scaled numbers are of order one)
    res = linprog(np.zeros(6), A_ub=-Js, b_ub=-np.ones(m), bounds=[(-1e6, 1e6)] * 6, method="highs")
    if res.status != 0:
        return None
    t = _from_scaled(np.asarray(res.x, dtype=float)[None], centroid, length)[0]
    return t / np.linalg.norm(t)


def locating_analysis(points, normals, *, tolerance: float | None = None, feature_points=None) -> LocatingAnalysis:
    """Analyse the locators of a fixture (Asada & By 1985).

    Parameters
    ----------
    points : (m, 3) array_like
        Locator contact points (length units), m >= 1.
    normals : (m, 3) array_like
        Their inward normals (into the part's material; normalised here).
    tolerance : float, optional
        Locator tolerance (length units): every locator's tip may be off by up to this along its
        normal. Gives ``worst_error`` and ``rss_error``.
    feature_points : (n, 3) array_like, optional
        The points of the part whose displacement matters (default: the locators themselves;
        :func:`fixturekit.run_study` passes the part's vertices).

    Returns
    -------
    LocatingAnalysis

    Raises
    ------
    ValueError
        Bad shapes or non-finite values, naming the argument; a negative tolerance.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    for name, a in (("points", p), ("normals", n)):
        if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
            raise ValueError(f"{name} must have shape (m, 3) with m >= 1, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
    if p.shape != n.shape:
        raise ValueError(f"points and normals must have the same shape, got {p.shape} and {n.shape}")
    if np.any(np.linalg.norm(n, axis=1) == 0):
        raise ValueError("normals must not be zero")
    if tolerance is not None and not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance must be a length >= 0, got {tolerance!r}")
    m = len(p)
    J = locator_jacobian(p, n)
    centroid, length = characteristic_length(p[None])
    centroid, length = centroid[0], float(length[0]) or 1.0
    Js = np.concatenate([J[:, :3], np.cross(p - centroid, J[:, :3]) / length], axis=1)
    s = np.linalg.svd(Js, compute_uv=False)
    rank = int(np.sum(s > _RANK_RTOL * s[0])) if len(s) and s[0] > 0 else 0
    # rank and null space from the scaled Jacobian (its numbers are of order one)
    deterministic = rank == 6
    free = np.zeros((0, 6))
    if not deterministic:
        _, _, vt = np.linalg.svd(Js)
        null = _from_scaled(vt[rank:], centroid, length)
        free = _null_space(null.T)
    size = float(np.max(np.linalg.norm(p, axis=1))) or 1.0
    words = tuple(twist_in_words(t, length=max(length, size)) for t in free)
    if deterministic:
        gram = Js.T @ Js
        eig = np.linalg.eigvalsh(gram)
        d_opt = float(np.prod(eig))
        a_opt = float(np.sum(1.0 / eig))
        e_opt = float(eig[0])
        det = float(abs(np.linalg.det(J))) if m == 6 else float(np.sqrt(max(np.linalg.det(J.T @ J), 0.0)))
    else:
        d_opt, a_opt, e_opt, det = 0.0, float("inf"), 0.0, 0.0
    loading = _loading_direction(Js, centroid, length)
    redundant = m - rank
    if not deterministic:
        warning = (f"not deterministic: the locators leave {6 - rank} motion(s) free "
                   f"({'; '.join(words)})")
    elif redundant:
        warning = (f"over-constrained: {m} locators for 6 freedoms ({redundant} redundant); "
                   "locator errors then fight each other instead of moving the part")
    else:
        warning = ""
    out = LocatingAnalysis(J, rank, deterministic, free, words, det, length, d_opt, a_opt, e_opt,
                           loading, redundant, warning)
    if tolerance is None:
        return out
    feats = p if feature_points is None else np.asarray(feature_points, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(feats)):
        raise ValueError("feature_points must be finite")
    worst, rss, at = float("nan"), float("nan"), np.full(3, np.nan)
    if deterministic and len(feats):
        worst, rss, at = _error_figures(J, feats, float(tolerance))
    return LocatingAnalysis(J, rank, deterministic, free, words, det, length, d_opt, a_opt, e_opt,
                            loading, redundant, warning, float(tolerance), worst, rss, at)


def _error_figures(J: np.ndarray, feats: np.ndarray, tol: float) -> tuple[float, float, np.ndarray]:
    """Worst-case and RSS displacement of feature points for |dh_i| <= tol."""
    pinv = np.linalg.pinv(J)                               # (6, m)
    v_part, w_part = pinv[:3], pinv[3:]                    # (3, m)
    # M_x = V - [x]_x W: the 3 x m map from dh to the displacement of x
    M = v_part[None] - np.cross(feats[:, :, None], w_part[None], axis=1)    # (n, 3, m)
    rss = tol * np.sqrt(np.sum(M**2, axis=(1, 2)))
    m = J.shape[0]
    if m <= _EXACT_WORST_CASE:
        # a convex function's maximum over the box is at a vertex
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=m)))        # (2**m, m)
        worst = np.empty(len(feats))
        for start in range(0, len(feats), 2048):
            block = M[start:start + 2048]                                      # (b, 3, m)
            disp = np.einsum("bkm,sm->bsk", block, signs)
            worst[start:start + 2048] = tol * np.sqrt(np.max(np.sum(disp**2, axis=2), axis=1))
    else:
        worst = tol * np.sum(np.linalg.norm(M, axis=1), axis=1)
    i = int(np.argmax(worst))
    return float(worst[i]), float(np.max(rss)), feats[i].copy()


def assign_roles(points, normals, clamps: int = 1) -> np.ndarray:
    """Locator or clamp for every contact of free layouts: clamps leave the best locating set.

    The rule: of every way to pick ``clamps`` of the m contacts as clamps, take the one whose other
    contacts (the locators) have the largest Jacobian rank, then the largest product of the scaled
    Jacobian's non-zero singular values (the D-optimality of what they fix); among equals, the
    clamps that press down most (the most negative inward n_z: a clamp from above presses the part
    onto its rests), then the lowest contact index.

    Parameters
    ----------
    points, normals : (K, m, 3) array_like
    clamps : int
        Clamps per layout, ``0 <= clamps < m``.

    Returns
    -------
    (K, m) str
        "locator" or "clamp".
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    K, m, _ = p.shape
    roles = np.full((K, m), "locator", dtype=object)
    if clamps <= 0 or K == 0:
        return roles
    clamps = min(clamps, m - 1)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    best_key = np.full((K, 3), -np.inf)
    best = np.zeros((K, clamps), dtype=np.int64)
    for subset in itertools.combinations(range(m), clamps):
        keep = [i for i in range(m) if i not in subset]
        lp, ln = p[:, keep], n[:, keep]
        centroid, length = characteristic_length(lp)
        length = np.where(length > 0, length, 1.0)
        Js = np.concatenate([ln, np.cross(lp - centroid[:, None], ln) / length[:, None, None]], axis=2)
        s = np.linalg.svd(Js, compute_uv=False)                       # (K, min(m-c, 6))
        nonzero = s > _RANK_RTOL * np.maximum(s[:, :1], np.finfo(float).tiny)
        rank = nonzero.sum(axis=1)
        volume = np.prod(np.where(nonzero, s, 1.0), axis=1)
        down = -np.sum(n[:, list(subset), 2], axis=1)
        key = np.stack([rank, np.round(volume, 9), np.round(down, 9)], axis=1)
        better = np.zeros(K, dtype=bool)
        undecided = np.ones(K, dtype=bool)
        for c in range(3):
            better |= undecided & (key[:, c] > best_key[:, c])
            undecided &= key[:, c] == best_key[:, c]
        best_key[better] = key[better]
        best[better] = subset
    roles[np.arange(K)[:, None], best] = "clamp"
    return roles
