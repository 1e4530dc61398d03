"""Other labs' angle and Mueller-matrix conventions, in this project's terms (docs/frames.md).

* Azimuth: many instruments put the source at φi = 180° and report the detector's φr, so the
  forward (specular) direction is φr = 0°. Here φ = φr − φi with the source at φi = 0°, the
  specular plane at φ = 180°. Only the difference matters, so ``φ = (φr − 180°) mod 360°``.
* Mueller-matrix tables (1-based M_jk, unpolarised input): the reflected Stokes vector is
  the first column, so ``DoLP = √(M21² + M31²) / M11`` and ``BRDF (F00) = M11``. A rotation
  of the detector's s/p frame only turns (M21, M31), so DoLP needs no frame conversion; nor
  does the sign of S3 (M41 is not used).
* NIST's Mueller-matrix BRDF tables (Germer, "Full four-dimensional and reciprocal Mueller
  matrix bidirectional reflectance distribution function of sintered
  polytetrafluoroethylene", Appl. Opt. 56(33), 9333–9340 (2017); the data files beside
  SCATMECH's ZernikeExpansion_BRDF_Model): `read_nist_mueller_brdf`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


def phi_from_incidence_at_180(phi_r_deg: float | np.ndarray) -> float | np.ndarray:
    """This project's φ (deg, [0, 360)) from a detector azimuth φr measured with the source
    at φi = 180° (φr = 0° forward)."""
    phi = np.mod(np.asarray(phi_r_deg, dtype=float) - 180.0, 360.0)
    return float(phi) if phi.ndim == 0 else phi


def dolp_brdf_from_mueller(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(DoLP, BRDF) from Mueller matrices shaped [..., 4, 4] (or [..., 3, 3], the linear
    part), not normalised: BRDF is M11 in whatever unit the table uses (sr⁻¹ here)."""
    m = np.asarray(m, dtype=float)
    if m.ndim < 2 or m.shape[-2] < 3 or m.shape[-1] < 1:
        raise ValueError(f"expected Mueller matrices shaped [..., 4, 4], got {m.shape}")
    m11, m21, m31 = m[..., 0, 0], m[..., 1, 0], m[..., 2, 0]
    if np.any(m11 <= 0):
        raise ValueError("M11 must be > 0 (it is the unpolarised BRDF)")
    return np.hypot(m21, m31) / m11, m11


@dataclass(frozen=True)
class MeasuredTable:
    """Measured (DoLP, BRDF) at geometries in this project's angles (degrees)."""

    theta_i: np.ndarray
    theta_r: np.ndarray
    phi: np.ndarray
    dolp: np.ndarray
    brdf: np.ndarray


def read_nist_mueller_brdf(path: str | Path, wavelength_um: float) -> MeasuredTable:
    """The rows of a NIST Mueller-matrix BRDF table (CSV) at one wavelength.

    Columns: lambda (µm), thetai, phi (the source's azimuth, 0), thetar, phir (degrees),
    f_r11 (sr⁻¹), then the normalised elements f_r12/f_r11 … f_r44/f_r11. θi is written
    negative: the source lies at azimuth 180° (the forward-scattering peak is at φr ≈ 0°), so
    θi = |thetai| and φ = (φr − φi − 180°) mod 360°; DoLP = √(m21² + m31²) of the normalised
    elements, BRDF = f_r11. Raises ValueError naming what is missing.
    """
    table = np.genfromtxt(path, delimiter=",", names=True)
    needed = ("lambda", "thetai", "phi", "thetar", "phir", "f_r11", "f_r21f_r11",
              "f_r31f_r11")
    missing = [name for name in needed if name not in (table.dtype.names or ())]
    if missing:
        raise ValueError(f"{path}: not a NIST Mueller-matrix BRDF table (no column "
                         f"{', '.join(missing)})")
    rows = table[np.isclose(table["lambda"], wavelength_um)]
    if rows.size == 0:
        found = sorted({float(w) for w in np.round(table["lambda"], 4)})
        raise ValueError(f"{path}: no rows at λ = {wavelength_um} µm (it has {found})")
    return MeasuredTable(
        theta_i=np.abs(rows["thetai"]), theta_r=rows["thetar"],
        phi=np.asarray(phi_from_incidence_at_180(rows["phir"] - rows["phi"])),
        dolp=np.hypot(rows["f_r21f_r11"], rows["f_r31f_r11"]), brdf=rows["f_r11"],
    )
