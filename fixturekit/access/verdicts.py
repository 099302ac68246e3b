"""What the access checks found: per-candidate and per-layout verdicts (:mod:`.checks` computes them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CandidateAccess", "CandidateVerdicts", "LayoutAccess"]


@dataclass(frozen=True)
class CandidateVerdicts:
    """Each candidate's own checks (:func:`~fixturekit.access.checks.candidate_verdicts`), before the
    tables that need every candidate at once.

    Attributes
    ----------
    status : (n,) object
        As :attr:`CandidateAccess.status`.
    reason : (n,) object
        As :attr:`CandidateAccess.reason`.
    clearance : (n,) float
        As :attr:`CandidateAccess.clearance`.
    covered, blocked : (n, w) uint64
        As :attr:`CandidateAccess.covered` and :attr:`CandidateAccess.blocked`.
    """

    status: np.ndarray
    reason: np.ndarray
    clearance: np.ndarray
    covered: np.ndarray
    blocked: np.ndarray

    def __len__(self) -> int:
        return len(self.status)

    @classmethod
    def concat(cls, pieces: list[CandidateVerdicts]) -> CandidateVerdicts:
        """The verdicts of candidates checked in pieces, in the pieces' order."""
        return cls(**{name: np.concatenate([getattr(p, name) for p in pieces])
                      for name in ("status", "reason", "clearance", "covered", "blocked")})


@dataclass(frozen=True)
class CandidateAccess:
    """Per-candidate access verdicts and the tables the layout check looks up.

    Attributes
    ----------
    status : (n,) str
        ``OK``, ``COLLIDES``, ``NO_ACCESS``, ``CROSSES_BASEPLATE`` or ``BLOCKS_MACHINING``.
    reason : (n,) object
        One human sentence per rejected candidate, ``""`` for OK ones.
    clearance : (n,) float
        Least distance between the fixel body (above the tip zone) and the part, part units;
        0 where they meet or where the body lies (partly) inside the part.
    points : (n, 3) float
        The contacts checked.
    normals : (n, 3) float
        Their unit inward normals.
    transforms : (n, 4, 4) float
        Fixel poses (:func:`~fixturekit.fixels.fixel_transforms`).
    pair_clearance : (n, n) float or None
        Least distance between the fixels of two candidates (symmetric, 0 on the diagonal).
        Exact (FCL) where below ``pair_exact_below``; elsewhere a lower bound (bounding
        capsules) that is at least ``pair_exact_below``. None when the table holds only some
        pairs (``pairs`` of :func:`check_candidates`); :meth:`pair_distance` reads either.
    pair_keys : (P,) int64 or None
        With ``pairs``: the sorted keys ``i * n + j`` (i < j) of the pairs tabulated.
    pair_values : (P,) float or None
        Their distances, as ``pair_clearance``.
    pair_exact_below : float
        See ``pair_clearance``: ``max(access.fixel_clearance, max(clearance))``, so the bound
        never decides a layout's ``min_clearance`` or ``TOO_CLOSE``.
    reachable : (w,) uint64
        Bit set of the surface samples a tool can reach with no fixel in place.
    covered : (n, w) uint64
        Bit sets of the samples in each candidate's footprint.
    blocked : (n, w) uint64
        Bit sets of the samples whose tool ray each candidate's fixel blocks.
    sample_points : (S, 3) float
        The area-weighted surface samples behind the bit sets.
    sample_normals : (S, 3) float
        Their outward unit normals.
    units : str
        Units of every length (for reasons).
    """

    status: np.ndarray
    reason: np.ndarray
    clearance: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    transforms: np.ndarray
    pair_clearance: np.ndarray | None
    pair_exact_below: float
    reachable: np.ndarray
    covered: np.ndarray
    blocked: np.ndarray
    sample_points: np.ndarray
    sample_normals: np.ndarray
    units: str
    pair_keys: np.ndarray | None = None
    pair_values: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.status)

    def pair_distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fixel-fixel distances of candidate pairs (a[k], b[k]), any shape (as ``pair_clearance``).

        Raises
        ------
        ValueError
            A pair the table was not built for (``pairs`` of :func:`check_candidates`).
        """
        a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
        if self.pair_clearance is not None:
            return self.pair_clearance[a, b]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        keys = lo * len(self) + hi
        pos = np.searchsorted(self.pair_keys, keys).clip(max=max(len(self.pair_keys) - 1, 0))
        found = (lo == hi) | (self.pair_keys[pos] == keys) if len(self.pair_keys) else lo == hi
        if not np.all(found):
            raise ValueError("layouts hold candidate pairs that check_candidates(pairs=...) did not tabulate")
        return np.where(lo == hi, 0.0, self.pair_values[pos] if len(self.pair_values) else 0.0)


@dataclass(frozen=True)
class LayoutAccess:
    """Per-layout access verdicts.

    Attributes
    ----------
    status : (K,) str
        The first failing candidate's status (in :data:`~fixturekit.status.STATUSES` order),
        else ``TOO_CLOSE`` when two fixels are closer than ``access.fixel_clearance``, else ``OK``.
    reason : (K,) object
        One human sentence naming the candidate(s) at fault, ``""`` for OK layouts.
    min_clearance : (K,) float
        Least of the layout's candidates' part clearances and fixel-fixel distances.
    fixel_clearance : (K,) float
        Least fixel-fixel distance of the layout (inf for one fixel).
    accessibility : (K,) float
        Area share of the reachable surface outside the contacts that a tool can still reach
        with the layout's fixels in place (see the module's documentation), in [0, 1].
    """

    status: np.ndarray
    reason: np.ndarray
    min_clearance: np.ndarray
    fixel_clearance: np.ndarray
    accessibility: np.ndarray

    def __len__(self) -> int:
        return len(self.status)
