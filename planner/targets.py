"""Ground-truth targets, a detection model, target belief and time to confirmation.

Optional in a scenario: targets sit in searched cells; every scan of a cell is one reading,
a detection with probability ``p_detect`` if a target is there and ``p_false_alarm``
otherwise (readings independent). Readings are fused into an evidential map
(:mod:`planner.evidential`); the belief that a cell holds a target is ``m(F)``. A target is
*confirmed* at the first step at which its cell's belief reaches ``confirm_belief``
(default 0.9: with ``m_f = 0.5`` that takes at least four uncontradicted detections,
``1 - 0.5**4 = 0.9375``). Cells without a target whose belief reaches the threshold are
counted as false confirmations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planner.evidential import EvidentialMap, SensorBPA, initial_evidence, update
from planner.viability import Area

DEFAULT_CONFIRM_BELIEF = 0.9
"""Belief ``m(F)`` at which a target counts as confirmed."""


@dataclass(frozen=True)
class DetectionModel:
    """Per-reading probability of a detection with (``p_detect``) and without a target."""

    p_detect: float = 0.9
    p_false_alarm: float = 0.05

    def __post_init__(self) -> None:
        for name in ("p_detect", "p_false_alarm"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {v}")


def target_mask(area: Area, tx: NDArray[np.int64], ty: NDArray[np.int64]) -> NDArray[np.bool_]:
    """(lx, ly) mask of cells holding a target; targets must lie in searched cells."""
    tx, ty = np.asarray(tx, dtype=np.int64), np.asarray(ty, dtype=np.int64)
    if not np.all(area.inside(tx, ty)):
        bad = [(int(a), int(b)) for a, b in zip(tx, ty, strict=True) if not area.inside(a, b)]
        raise ValueError(
            f"targets must lie in the searched area 0 <= x < {area.lx}, 0 <= y < {area.ly}; "
            f"got {bad}"
        )
    mask = np.zeros((area.lx, area.ly), dtype=bool)
    mask[tx, ty] = True
    return mask


def sense(
    counts: NDArray[np.int64],
    targets: NDArray[np.bool_],
    model: DetectionModel,
    rng: np.random.Generator,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Draw one step's readings: (detections, misses) per cell, each (lx, ly), from ``counts``."""
    p = np.where(targets, model.p_detect, model.p_false_alarm)
    detections = rng.binomial(np.asarray(counts, dtype=np.int64), p).astype(np.int64)
    return detections, counts - detections


@dataclass
class TargetTracker:
    """Evidential map of one search with its targets, and each target's first confirmation step.

    ``first_confirmed`` (n_targets,) int64: step of confirmation, -1 while unconfirmed.
    ``false_confirmed`` (lx, ly) bool: target-free cells whose belief has reached the threshold.
    """

    area: Area
    tx: NDArray[np.int64]
    ty: NDArray[np.int64]
    model: DetectionModel
    bpa: SensorBPA
    confirm_belief: float = DEFAULT_CONFIRM_BELIEF
    z0: NDArray[np.float64] | None = None
    evidence: EvidentialMap = field(init=False)
    first_confirmed: NDArray[np.int64] = field(init=False)
    false_confirmed: NDArray[np.bool_] = field(init=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.confirm_belief < 1.0:
            raise ValueError(f"confirm_belief must lie in (0, 1), got {self.confirm_belief}")
        self.tx = np.asarray(self.tx, dtype=np.int64).ravel()
        self.ty = np.asarray(self.ty, dtype=np.int64).ravel()
        self._mask = target_mask(self.area, self.tx, self.ty)
        self.evidence = initial_evidence(self.area, self.z0)
        self.first_confirmed = np.full(self.tx.shape, -1, dtype=np.int64)
        self.false_confirmed = np.zeros((self.area.lx, self.area.ly), dtype=bool)

    @property
    def belief(self) -> NDArray[np.float64]:
        """(lx, ly) belief ``m(F)`` that each cell holds a target."""
        return self.evidence.belief_target

    def observe(self, counts: NDArray[np.int64], step: int, rng: np.random.Generator) -> None:
        """Sense the cells scanned at ``step`` (``counts`` (lx, ly)), fuse, record confirmations."""
        detections, misses = sense(counts, self._mask, self.model, rng)
        self.evidence = update(self.evidence, detections, misses, self.bpa)
        confirmed = self.evidence.F >= self.confirm_belief
        newly = (self.first_confirmed < 0) & confirmed[self.tx, self.ty]
        self.first_confirmed[newly] = step
        self.false_confirmed |= confirmed & ~self._mask
