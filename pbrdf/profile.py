"""Profile-likelihood intervals: where the linearised ones fail (near a bound, weak parameters).

For parameter i, the profile ``S(t) = min over the others of Σ r²`` with ``x_i = t`` held,
refitted inside the bounds. The 95 % interval is ``{t : S(t) − S_min ≤ q·s²}`` with

* sigmas known: ``s² = 1``, ``q = χ²₁(0.95) = 3.84`` (Wilks);
* noise estimated: ``s² = S_min/(N − p)``, ``q = F(1, N − p; 0.95)``, the t² of the
  linear interval, so both agree on a linear model.

The bounds are part of the model: the profile is only searched inside them, and
``S_min`` is the constrained minimum. Then ``S(t_true) − S_min`` is at most its
unconstrained value, so the same q keeps ≥ 95 % coverage when the truth lies near or on a
bound (conservative there rather than the exact ½χ²₀ + ½χ²₁ mixture). A parameter at a
bound gets a one-sided interval ``[bound, t*]``; one whose profile never reaches q before a
bound has that bound as its end ("the data allow the whole range"). Beyond a crossing the
rest of the range is probed at a few points, so a second basin under q (or a lower optimum,
reported back to the caller) is not missed; the interval is then the hull of both.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy import special

from pbrdf.fit_core import forward_difference, solve

#: A refit with one parameter held is a short local polish.
REFIT_MAX_EVALUATIONS = 100
#: The interval ends are located to this fraction of the bound range.
END_TOL = 2e-3
MAX_EXPANSIONS = 12
MAX_BISECTIONS = 12
#: Refits probing the range beyond a crossing for a second region under the threshold.
PROBES = 3
#: Fixed quasi-random (Halton) starts each probe is also refitted from.
PROBE_STARTS = 3
#: A probe refit's pace: its S's mean decrease over this many iterations (a trust-region
#: step is sometimes rejected, leaving S unchanged for an iteration).
PACE_ITERATIONS = 3
#: Decreases shrinking faster than this ratio per iteration count as converging.
GEOMETRIC_MAX = 0.8
#: Margin on the geometric estimate of what a converging refit has left to gain.
GEOMETRIC_SAFETY = 10.0


class Refittable(Protocol):
    """What a profile needs of the fit: residuals and the unit-cube parametrisation."""

    lower: np.ndarray
    upper: np.ndarray

    def residuals(self, x: np.ndarray) -> np.ndarray: ...  # (M, R) at physical rows x

    def physical(self, v: np.ndarray) -> np.ndarray: ...

    def coordinates(self, x: np.ndarray) -> np.ndarray: ...


@functools.cache
def _probe_starts(d: int) -> np.ndarray:
    """PROBE_STARTS points of the unit cube in d dimensions (Halton, seed 0: the same each
    time). Imported here: scipy.stats, which holds qmc, costs 0.4 s at `import pbrdf`, and
    only an at-bound profile needs these."""
    from scipy.stats import qmc

    points = qmc.Halton(d=d, seed=0).random(PROBE_STARTS)
    points.setflags(write=False)
    return points


def threshold(sigma_known: bool, dof: int, confidence: float = 0.95) -> float:
    """q of the module doc (∞ without degrees of freedom)."""
    if sigma_known:
        return float(2.0 * special.gammaincinv(0.5, confidence))  # the χ²₁ quantile
    if dof <= 0:
        return math.inf
    return float(special.fdtri(1, dof, confidence))  # the F(1, dof) quantile


class _Hopeless:
    """Stops a refit that will not get S under ``level``: a probe only asks whether it does,
    and a refit converging far above it would otherwise spend its budget polishing there.

    Two estimates of what the refit has left to gain, from its last iterations' decreases:
    at its current pace over the evaluations left in its budget, and, when the decreases
    shrink geometrically (ratio ρ < `GEOMETRIC_MAX`, the linear convergence of a
    Gauss–Newton step), their remaining sum Δ·ρ/(1 − ρ) times `GEOMETRIC_SAFETY`. The refit
    stops when S exceeds the level by more than the smaller of the two.
    """

    def __init__(self, level: float, budget: int) -> None:
        self.level = level
        self.budget = budget
        self.history: list[float] = []

    # scipy passes the OptimizeResult only to a parameter of exactly this name, and stops
    # on StopIteration (not on a return value).
    def __call__(self, intermediate_result: Any) -> None:
        s = 2.0 * float(intermediate_result["cost"])
        self.history.append(s)
        h = self.history
        if s <= self.level or len(h) < 3:
            return
        span = min(PACE_ITERATIONS, len(h) - 1)
        pace = (h[-1 - span] - s) / span
        gain = pace * (self.budget - int(intermediate_result["nfev"]))
        last, before = h[-2] - h[-1], h[-3] - h[-2]
        if last > 0 and before > 0 and last / before < GEOMETRIC_MAX:
            ratio = last / before
            gain = min(gain, GEOMETRIC_SAFETY * last * ratio / (1.0 - ratio))
        if s - self.level > gain:
            raise StopIteration


def fit_with_fixed(fit: Refittable, x_start: np.ndarray, index: int, value: float,
                   hopeless_above: float | None = None) -> tuple[float, np.ndarray]:
    """(S, x): the others refitted with ``x[index] = value`` held, from ``x_start``.

    ``hopeless_above``: a level of S only getting under which matters (a probe's
    threshold): the refit stops once it cannot get there (`_Hopeless`)."""
    p = x_start.size
    free = np.array([j for j in range(p) if j != index])
    start = np.array(x_start, dtype=float)
    start[index] = value
    v0 = fit.coordinates(start)

    def full(w: np.ndarray) -> np.ndarray:
        v = v0.copy()
        v[free] = w
        return v

    def rows(w_rows: np.ndarray) -> np.ndarray:
        v = np.repeat(v0[None, :], w_rows.shape[0], axis=0)
        v[:, free] = w_rows
        x = fit.physical(v)
        x[:, index] = value
        return fit.residuals(x)

    stop = None if hopeless_above is None else _Hopeless(hopeless_above, REFIT_MAX_EVALUATIONS)

    def fun(w: np.ndarray) -> np.ndarray:
        r = rows(w[None, :])[0]
        if stop is not None and not stop.history:  # the start: trf evaluates it first
            stop.history.append(float(r @ r))
        return r

    def jac(w: np.ndarray) -> np.ndarray:
        return forward_difference(rows, w)  # one model call: the point and its neighbours

    # trf divides by a zero step norm when a refit starts on its optimum: harmless there.
    with np.errstate(divide="ignore", invalid="ignore"):
        result = solve(fun, v0[free], jac, max_nfev=REFIT_MAX_EVALUATIONS, callback=stop)
    x = fit.physical(full(result.x))
    x[index] = value
    return 2.0 * float(result.cost), x


@dataclass(frozen=True)
class ProfileEnd:
    value: float
    kind: str  # "crossing" | "bound" (the profile stays below q up to the bound) | "at_bound"


def profile_interval(
    fit: Refittable,
    x_hat: np.ndarray,
    s_min: float,
    scale2: float,
    index: int,
    q: float,
    *,
    step_hint: float,
    at_bound: str | None = None,
) -> tuple[ProfileEnd, ProfileEnd, tuple[float, np.ndarray]]:
    """(low end, high end, (S, x) of the lowest refit): the profile interval of ``index``.

    ``step_hint``: first step away from the optimum (e.g. the linear stderr). ``at_bound``
    ("lower" | "upper"): that end is the bound itself. If the profile finds a lower S than
    ``s_min`` (the optimum was not the global one), the returned (S, x) says where.
    """
    lower, upper = fit.lower[index], fit.upper[index]
    width = upper - lower
    best: list[tuple[float, np.ndarray]] = [(s_min, x_hat)]
    spread = fit.physical(_probe_starts(x_hat.size))

    def delta(t: float, start: np.ndarray, probe: bool = False) -> tuple[float, np.ndarray]:
        s, x = fit_with_fixed(fit, start, index, t,
                              hopeless_above=s_min + q * scale2 if probe else None)
        if s < best[0][0]:
            best[0] = (s, x)
        return (s - s_min) / scale2, x

    def side(direction: int) -> ProfileEnd:
        bound = float(lower if direction < 0 else upper)
        if at_bound == ("lower" if direction < 0 else "upper"):
            return ProfileEnd(bound, "at_bound")
        first = step_hint if math.isfinite(step_hint) and step_hint > 0 else 0.05 * width
        first = min(max(first, 0.01 * width), 0.5 * width)
        inside_t, inside_x = float(x_hat[index]), x_hat
        while True:
            outside = _expand(direction, bound, first, inside_t, inside_x)
            if outside is None:
                return ProfileEnd(bound, "bound")
            inside_t, inside_x, outside_t, outside_x = outside
            for _ in range(MAX_BISECTIONS):
                if abs(outside_t - inside_t) <= END_TOL * width:
                    break
                mid = 0.5 * (inside_t + outside_t)
                d, x = delta(mid, inside_x)
                if d > q:
                    outside_t, outside_x = mid, x
                else:
                    inside_t, inside_x = mid, x
            # A profile can dip below q again further out (another basin): probe the rest
            # of the range and carry on from the first probe under q.
            # Each probe refits from the chain of probes and from a few fixed spread-out
            # starts: a refit is local, and another basin's nuisance values can be far away.
            again = None
            warm = outside_x
            for t in np.linspace(outside_t, bound, PROBES + 1)[1:]:
                d, warm = delta(float(t), warm, probe=True)
                for start in spread:
                    d_s, x_s = delta(float(t), start, probe=True)
                    if d_s < d:
                        d, warm = d_s, x_s
                if d <= q:
                    again = (float(t), warm)
                    break
            if again is None:
                # The end lies between the last inside and outside points; report the outer
                # one (conservative by at most END_TOL of the range).
                return ProfileEnd(float(outside_t), "crossing")
            inside_t, inside_x = again
            if inside_t == bound:
                return ProfileEnd(bound, "bound")

    def _expand(direction: int, bound: float, step: float, inside_t: float,
                inside_x: np.ndarray) -> tuple[float, np.ndarray, float, np.ndarray] | None:
        """Step outwards, doubling, until Δ > q: (inside t, x, outside t, x), None at bound."""
        for _ in range(MAX_EXPANSIONS):
            t = inside_t + direction * step
            if direction * (t - bound) >= 0:
                t = bound
            d, x = delta(t, inside_x)
            if d > q:
                return inside_t, inside_x, t, x
            if t == bound:
                return None
            inside_t, inside_x = t, x
            step *= 2.0
        return None

    low = side(-1)
    high = side(+1)
    return low, high, best[0]
