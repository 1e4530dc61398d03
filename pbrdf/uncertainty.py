"""Parameter uncertainty from the Jacobian of the residuals at a least-squares optimum.

Linearised (Gauss–Newton) covariance: with whitened residuals ``r`` (each divided by its
noise standard deviation) and their Jacobian ``J``, ``cov = (JᵀJ)⁻¹``. When the noise level
is not known, the residuals are in data units and ``cov = s² (JᵀJ)⁻¹`` with
``s² = Σr² / (N − p)``; intervals then use Student's t with ``N − p`` degrees of freedom
rather than the normal quantile, which matters for short data sets.

A parameter is *undetermined* when the data cannot pin it:

* the information matrix is near-singular along a direction that involves it (singular
  value of the bound-scaled Jacobian below ``rcond`` times the largest, and the parameter's
  share of that singular vector above ``share``); its stderr is then infinite; or
* its 95 % interval (before clipping to the bounds) spans at least ``span_fraction`` of its
  bound range.

Intervals are reported clipped to the bounds, since values outside them are not physical.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special

RCOND = 1e-7
SHARE = 0.1
SPAN_FRACTION = 0.5


@dataclass(frozen=True)
class Uncertainty:
    """Linearised uncertainty of fitted parameters (arrays in parameter order)."""

    names: tuple[str, ...]
    stderr: np.ndarray  # (p,), inf where undetermined by singular information
    ci95: np.ndarray  # (p, 2), clipped to the bounds
    correlation: np.ndarray  # (p, p), nan where a variance is infinite
    covariance: np.ndarray  # (p, p)
    undetermined: tuple[str, ...]
    dof: int
    noise_scale: float  # s (estimated) or 1.0 (sigmas given)
    condition: float  # largest / smallest singular value of the bound-scaled Jacobian


def from_jacobian(
    jacobian: np.ndarray,
    residuals: np.ndarray,
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    names: Sequence[str],
    *,
    sigma_known: bool,
    rcond: float = RCOND,
    share: float = SHARE,
    span_fraction: float = SPAN_FRACTION,
) -> Uncertainty:
    """Uncertainty of ``x`` from residuals ``r(x)`` and ``J = ∂r/∂x`` (physical units).

    ``sigma_known``: residuals are already divided by their noise sigmas (absolute
    covariance); otherwise the noise level is estimated from the residuals.
    """
    jac = np.asarray(jacobian, dtype=float)
    res = np.asarray(residuals, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    n, p = jac.shape
    if res.size != n or x.size != p or len(names) != p:
        raise ValueError("jacobian, residuals, x and names disagree in size")
    width = upper - lower
    dof = n - p

    if sigma_known:
        scale2 = 1.0
        quantile = float(special.ndtri(0.975))  # the normal quantile
    elif dof > 0:
        scale2 = float(res @ res) / dof
        quantile = float(special.stdtrit(dof, 0.975))  # Student's t quantile
    else:  # as many parameters as points: nothing left to estimate the noise from
        scale2 = np.inf
        quantile = np.inf

    # Work with the Jacobian per bound range, so "near-singular" compares like with like.
    scaled = jac * width
    _, sv, vt = np.linalg.svd(scaled, full_matrices=False)
    smax = sv[0] if sv.size and sv[0] > 0 else 0.0
    singular = sv <= rcond * smax if smax > 0 else np.ones_like(sv, dtype=bool)
    weak = np.zeros(p, dtype=bool)
    for row in vt[singular]:
        weak |= row**2 > share
    condition = float(smax / sv[-1]) if sv.size and sv[-1] > 0 else np.inf

    keep = ~singular
    inv_sv2 = np.zeros_like(sv)
    inv_sv2[keep] = 1.0 / sv[keep] ** 2
    cov_scaled = (vt.T * inv_sv2) @ vt  # pseudo-inverse of the scaled information
    covariance = cov_scaled * np.outer(width, width) * scale2
    variance = np.diag(covariance).copy()
    variance[weak] = np.inf
    with np.errstate(invalid="ignore"):
        stderr = np.sqrt(variance)

    half = quantile * stderr
    with np.errstate(invalid="ignore"):
        wide = 2.0 * half >= span_fraction * width
    undetermined_mask = weak | wide | ~np.isfinite(stderr)
    lo = np.where(np.isfinite(half), np.maximum(x - half, lower), lower)
    hi = np.where(np.isfinite(half), np.minimum(x + half, upper), upper)
    ci95 = np.stack([lo, hi], axis=1)

    with np.errstate(invalid="ignore", divide="ignore"):
        denom = np.outer(stderr, stderr)
        correlation = np.where(np.isfinite(denom) & (denom > 0), covariance / denom, np.nan)
    np.fill_diagonal(correlation, np.where(np.isfinite(stderr) & (stderr > 0), 1.0, np.nan))
    covariance = covariance.copy()
    covariance[weak, :] = np.nan
    covariance[:, weak] = np.nan
    covariance[weak, weak] = np.inf

    return Uncertainty(
        names=tuple(names),
        stderr=stderr,
        ci95=ci95,
        correlation=np.clip(correlation, -1.0, 1.0),
        covariance=covariance,
        undetermined=tuple(name for name, bad in zip(names, undetermined_mask, strict=True) if bad),
        dof=dof,
        noise_scale=float(np.sqrt(scale2)),
        condition=condition,
    )
