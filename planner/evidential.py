"""Evidential maps (paper Appendix): masses ``m(E), m(F), m(U)`` per cell, fused by Dempster's rule.

Frame of discernment ``{E, F}`` (cell empty / full); ``U = {E, F}`` is ignorance, and
``m(U)`` plays the role of the uncertainty ``z``. A sensor reading is a BPA: a detection puts
``m_f`` on F (A13-A14), a non-detection puts ``m_e`` on E (A15-A17); each is combined with the
cell's masses by Dempster's rule, Eqs. A18-A20. Several readings of one cell in one step are
first combined with each other (Dempster's rule is associative and commutative), then with
the map. With no detections and ``m_e = 1 - eta`` (:meth:`SensorBPA.simplified`) the update of
``m(U)`` is exactly the ``eta`` rule ``z <- eta**m z`` (Eqs. 2-3, A21-A25).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.uncertainty import check_eta
from planner.viability import Area

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SensorBPA:
    """Belief assignment of one reading: ``m_f`` on F after a detection, ``m_e`` on E after none.

    ``u_f = 1 - m_f`` and ``u_e = 1 - m_e`` are the masses left on U; they are stored so that
    :meth:`simplified` keeps ``u_e == eta`` exactly.
    """

    m_f: float
    m_e: float
    u_f: float
    u_e: float

    def __post_init__(self) -> None:
        for name in ("m_f", "m_e"):
            v = getattr(self, name)
            if not 0.0 <= v < 1.0:
                raise ValueError(f"{name} must lie in [0, 1), got {v}")
        if abs(self.m_f + self.u_f - 1.0) > 1e-12 or abs(self.m_e + self.u_e - 1.0) > 1e-12:
            raise ValueError("each reading's masses must sum to 1 (u_f = 1 - m_f, u_e = 1 - m_e)")

    @classmethod
    def of(cls, m_f: float, m_e: float) -> SensorBPA:
        """Sensor BPA with belief ``m_f`` per detection and ``m_e`` per non-detection."""
        return cls(float(m_f), float(m_e), 1.0 - float(m_f), 1.0 - float(m_e))

    @classmethod
    def simplified(cls, eta: float) -> SensorBPA:
        """Build the Appendix's simplified BPA: every reading a non-detection, ``m_e = 1 - eta``."""
        eta = check_eta(eta)
        if eta == 1.0:
            raise ValueError("eta = 1 carries no evidence; the simplified BPA needs eta < 1")
        return cls(0.0, 1.0 - eta, 1.0, eta)


@dataclass(frozen=True)
class EvidentialMap:
    """Masses per searched cell, each (lx, ly) float64, ``E + F + U = 1``; ``U`` is ``z``."""

    E: Array
    F: Array
    U: Array

    @property
    def belief_target(self) -> Array:
        """``Bel(F) = m(F)``: belief that a target is in the cell."""
        return self.F


def initial_evidence(area: Area, z0: Array | None = None) -> EvidentialMap:
    """Map of total ignorance (``U = 1``), or ``U = z0`` with the rest on E (no interest: empty)."""
    U = np.ones((area.lx, area.ly)) if z0 is None else np.array(z0, dtype=np.float64)
    if U.shape != (area.lx, area.ly):
        raise ValueError(f"z0 must have shape {(area.lx, area.ly)}, got {U.shape}")
    return EvidentialMap(E=1.0 - U, F=np.zeros_like(U), U=U)


def dempster(
    a: tuple[Array, Array, Array], b: tuple[Array, Array, Array]
) -> tuple[Array, Array, Array]:
    """Dempster's rule on the frame ``{E, F}`` (Eqs. A6, A18-A20) for masses ``(E, F, U)``.

    The conflict ``m_a(E) m_b(F) + m_a(F) m_b(E)`` is normalised away (A7).
    """
    ea, fa, ua = a
    eb, fb, ub = b
    norm = 1.0 - ea * fb - fa * eb
    e = (ea * eb + ea * ub + ua * eb) / norm
    f = (fa * fb + fa * ub + ua * fb) / norm
    u = ua * ub / norm
    return e, f, u


def readings_bpa(
    detections: NDArray[np.int64], misses: NDArray[np.int64], bpa: SensorBPA
) -> tuple[Array, Array, Array]:
    """Combine ``detections`` detection and ``misses`` no-detection readings per cell into one BPA.

    ``d`` detections alone give ``(0, 1 - u_f**d, u_f**d)``; ``e`` misses ``(1 - u_e**e, 0,
    u_e**e)``; the two are combined by Dempster's rule.
    """
    uf = np.power(bpa.u_f, detections)
    ue = np.power(bpa.u_e, misses)
    zero = np.zeros(np.shape(uf))
    return dempster((zero, 1.0 - uf, uf), (1.0 - ue, zero, ue))


def update(
    ev: EvidentialMap,
    detections: NDArray[np.int64],
    misses: NDArray[np.int64],
    bpa: SensorBPA,
) -> EvidentialMap:
    """Fuse one step's readings (per cell counts, (lx, ly)) into the map (Eqs. A18-A20)."""
    e, f, u = dempster((ev.E, ev.F, ev.U), readings_bpa(detections, misses, bpa))
    return EvidentialMap(E=e, F=f, U=u)
