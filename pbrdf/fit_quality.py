"""Does the model describe the data at the stated noise? χ², its p-value, a runs test.

Two independent checks, each a classical test at level ``ALPHA``:

* χ² goodness of fit, only when every observable came with its noise sigmas: the whitened
  residuals' ``χ² = Σ r²`` against the χ² distribution with ``dof = N − p``; the model is
  rejected when ``P(χ²_dof ≥ χ²) < ALPHA`` (too large a misfit for the stated noise).
  Without sigmas the noise level is estimated from the same residuals, so χ²/dof is 1 by
  construction and says nothing: no p-value then.
* Wald–Wolfowitz runs test on the signs of the residuals ordered by geometry (θi, then φ,
  then θr, i.e. neighbours on the instrument's grid): independent noise flips sign at
  random, a model that misses a systematic feature leaves long runs of one sign. It needs
  no sigmas, so it is the check that remains without them. One-sided (too few runs).

``adequate`` is False when either test rejects. A χ² far *below* its dof (sigmas
overstated) does not make the model inadequate; it makes the intervals too wide, and
``chi2_dof`` shows it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import special

ALPHA = 1e-3


@dataclass(frozen=True)
class FitQuality:
    """Goodness of fit of one inversion."""

    chi2: float  # Σ r² of the whitened residuals (estimated noise when no sigmas)
    dof: int  # N − p
    p_value: float | None  # P(χ²_dof ≥ χ²), only when the sigmas were given
    runs_p_value: float | None  # runs test on residual signs; None below 10 points
    adequate: bool
    sigmas_given: bool
    reason: str  # one sentence: why adequate or not

    @property
    def chi2_dof(self) -> float:
        return _per_dof(self.chi2, self.dof)

    def to_dict(self) -> dict[str, Any]:
        return {
            "chi2": _num(self.chi2),
            "dof": self.dof,
            "chi2_dof": _num(self.chi2_dof),
            "p_value": _num(self.p_value),
            "runs_p_value": _num(self.runs_p_value),
            "adequate": self.adequate,
            "sigmas_given": self.sigmas_given,
            "alpha": ALPHA,
            "reason": self.reason,
        }


def _per_dof(chi2: float, dof: int) -> float:
    return chi2 / dof if dof > 0 else math.inf


def _num(value: float | None) -> float | None:
    if value is None:
        return None
    return float(value) if math.isfinite(value) else None


def runs_test(residuals: np.ndarray) -> float | None:
    """One-sided p-value of seeing this few sign runs among independent signs (normal approx.).

    Exact zeros are dropped (they carry no sign). None when fewer than 10 signs remain or
    all have one sign (then the test has nothing to compare against).
    """
    signs = np.sign(np.asarray(residuals, dtype=float))
    signs = signs[signs != 0]
    n_pos = int(np.sum(signs > 0))
    n_neg = int(np.sum(signs < 0))
    n = n_pos + n_neg
    if n < 10 or n_pos == 0 or n_neg == 0:
        return None
    runs = 1 + int(np.sum(signs[1:] != signs[:-1]))
    mean = 2.0 * n_pos * n_neg / n + 1.0
    var = (mean - 1.0) * (mean - 2.0) / (n - 1.0)
    if var <= 0:
        return None
    # Continuity correction: runs is an integer.
    z = (runs + 0.5 - mean) / math.sqrt(var)
    return float(special.ndtr(z))  # the standard normal CDF


def geometry_order(theta_i: np.ndarray, theta_r: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Indices sorting points by θi, then φ, then θr (neighbours on a measurement grid)."""
    return np.lexsort((theta_r, phi, theta_i))


def assess(
    whitened: np.ndarray,
    n_params: int,
    *,
    sigmas_given: bool,
    ordered_blocks: list[np.ndarray],
) -> FitQuality:
    """Fit quality from the whitened residual vector and each block's residuals in geometry
    order (the runs test runs per block: signs of different observables are not neighbours).
    """
    r = np.asarray(whitened, dtype=float)
    dof = int(r.size - n_params)
    chi2 = float(r @ r)
    chi2_dof = _per_dof(chi2, dof)
    # P(χ²_dof ≥ chi2), the chi-square survival function
    p_value = float(special.chdtrc(dof, chi2)) if sigmas_given and dof > 0 else None
    runs = [p for p in (runs_test(b) for b in ordered_blocks) if p is not None]
    # Several blocks: Bonferroni, so the family keeps level ALPHA.
    runs_p = min(1.0, min(runs) * len(runs)) if runs else None
    reasons = []
    if p_value is not None and p_value < ALPHA:
        reasons.append(
            f"χ²/dof = {chi2_dof:.3g} is too large for the stated sigmas (p = {p_value:.2g})"
        )
    if runs_p is not None and runs_p < ALPHA:
        reasons.append(
            f"the residuals keep their sign over neighbouring geometries (runs test p = "
            f"{runs_p:.2g}): a systematic misfit"
        )
    adequate = not reasons
    if adequate:
        checked = "χ² and residual runs" if p_value is not None else "residual runs"
        if runs_p is None and p_value is None:
            reason = "too few points or no sigmas: adequacy could not be tested"
        else:
            reason = f"consistent with the model at level {ALPHA:g} ({checked})"
    else:
        reason = "; ".join(reasons)
    return FitQuality(chi2=chi2, dof=dof, p_value=p_value, runs_p_value=runs_p,
                      adequate=adequate, sigmas_given=sigmas_given, reason=reason)
