"""The zoo models' compiled (numba) path: the one alternative to `pbrdf.zoo.reference`.

One per-point model (`_point`) on one per-point geometry (`_geometry`), run by

* the one-shot kernels (`dolp_*`, `mueller_*`): each point from its angles to its output in
  one loop (`pbrdf.dolp`, `pbrdf.mueller`, … with ``model=``; `stokes_out` and `aop` read the
  Mueller matrix's first column: two calls a twin or a plot makes on few points, not worth
  kernels of their own to compile), and
* the batch kernels (`batch_*`): a population × geometries prepared once (`prepare`), the
  `FitModel.forward` of the zoo models.

Modes: the diffuse kind (index in `pbrdf.zoo.catalog.DIFFUSE_KINDS`: 0 none, 1 Lambertian
depolariser, 2 Lambertian between smooth-interface transmissions) and the distribution
(index in `pbrdf.microfacet.DISTRIBUTIONS`: 0 Beckmann, 1 GGX). Parameters are the internal
row (n, k, α, ks, kd). float64; formulas in the reference's operation order where it costs
nothing, so the two agree to rounding. ``error_model="numpy"``: 0/0 is NaN, as in numpy.

Speed comes from loops the compiler can vectorise: (kind, dist) constant per loop
(`_dolp_unswitched`, `_batch_unswitched`), the parameter row as locals (`_constants`), no
branches per point (selects), and `pbrdf.kernels.sincos_deg` for the angles.

numba's on-disk cache keys a kernel on its own file only, and these inline helpers of
`pbrdf/kernels.py`: `drop_stale_cache` (run at import, before any kernel loads its cache)
drops this file's cached machine code when that file's source is not the one it was compiled
with, so an edit or an upgrade there never leaves the zoo running old code.
"""

from __future__ import annotations

import cmath
import contextlib
import hashlib
import math
from pathlib import Path

import numba
import numpy as np

from pbrdf import kernels as _base
from pbrdf.kernels import fresnel_rs_rp, half_vector, sincos_deg
from pbrdf.parallel import PARALLEL_THRESHOLD, launch

_INV_PI = 1.0 / math.pi
_SQRT_PI = math.sqrt(math.pi)
_NAN = math.nan

#: Columns of a prepared geometry (`prepare`), in the order `_geometry` returns them.
GEOMETRY_FIELDS: tuple[str, ...] = (
    "ci", "cr", "cos_b", "sin2_b", "tan2_h", "spec_geom", "tan_i", "tan_r", "c2i", "s2i",
    "c2r", "s2r",
)  # fmt: skip


@numba.njit(cache=True, inline="always", error_model="numpy")
def _geometry(ti_deg: float, tr_deg: float, ph_deg: float):  # fmt: skip
    """`GEOMETRY_FIELDS` of one geometry (docs/frames.md; as `pbrdf.geometry.trig`)."""
    si, ci = sincos_deg(ti_deg)
    sr, cr = sincos_deg(tr_deg)
    sp, cp = sincos_deg(ph_deg)
    norm, horiz2, hzu, c2i, s2i, c2r, s2r = half_vector(ci, si, cr, sr, cp, sp)
    cos_b = 0.5 * norm
    hz = hzu / norm
    hz2 = hz * hz
    return (ci, cr, cos_b, 1.0 - cos_b * cos_b, horiz2 / (hzu * hzu),
            1.0 / (4.0 * math.pi * hz2 * hz2 * ci * cr), si / ci, sr / cr, c2i, s2i, c2r,
            s2r)  # fmt: skip


@numba.njit(cache=True, inline="always", error_model="numpy")
def _smith_g1(dist: int, tan_v: float, alpha: float) -> float:
    """Smith G1 (pbrdf.microfacet): Beckmann 1/(1 + Λ) exact, GGX 2/(1 + √(1 + α² tan²))."""
    if dist == 1:
        at = alpha * tan_v
        return 2.0 / (1.0 + math.sqrt(1.0 + at * at))
    # Λ is 0 in float64 beyond a = 30 (and at normal incidence, tan θv = 0, a = ∞): a
    # select, not a branch.
    a = 1.0 / (alpha * tan_v)
    lam = 0.5 * (math.exp(-a * a) / (a * _SQRT_PI) - math.erfc(a))
    return 1.0 if a > 30.0 else 1.0 / (1.0 + lam)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _ndf(dist: int, tan2_h: float, a2: float) -> float:
    """D(h) · π cos⁴θh (the rest is in the geometry's spec_geom)."""
    if dist == 1:
        s = a2 + tan2_h
        return a2 / (s * s)
    return math.exp(-tan2_h / a2) / a2


@numba.njit(cache=True, inline="always", error_model="numpy")
def _transmission(cos_t: float, er: float) -> tuple[float, float]:
    """(½(Ts + Tp), ½(Ts − Tp)) of a smooth interface of real ε = η² (T = 1 − R)."""
    rs, rp = fresnel_rs_rp(cos_t, 1.0 - cos_t * cos_t, er, 0.0)
    return 1.0 - 0.5 * (rs + rp), -0.5 * (rs - rp)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _point(g, p, kind: int, dist: int):  # fmt: skip
    """(specular amplitude, Rs, Rp, diffuse weight, a_i, b_i, a_r, b_r) of geometry ``g``
    (`_geometry`) and internal parameters ``p`` (n, k, α, ks, kd): pbrdf.zoo.reference."""
    n = p[0]
    k = p[1]
    alpha = p[2]
    er = n * n - k * k
    rs, rp = fresnel_rs_rp(g[2], g[3], er, 2.0 * n * k)
    shadow = _smith_g1(dist, g[6], alpha) * _smith_g1(dist, g[7], alpha)
    amp = p[3] * _ndf(dist, g[4], alpha * alpha) * shadow * g[5]
    if kind == 0:
        return amp, rs, rp, 0.0, 1.0, 0.0, 1.0, 0.0
    weight = p[4] * _INV_PI
    if kind == 1:
        return amp, rs, rp, weight, 1.0, 0.0, 1.0, 0.0
    a_i, b_i = _transmission(g[0], er)
    a_r, b_r = _transmission(g[1], er)
    return amp, rs, rp, weight, a_i, b_i, a_r, b_r


@numba.njit(cache=True, inline="always", error_model="numpy")
def _first_column(g, p, kind: int, dist: int):  # fmt: skip
    """(DoLP, F00, F10, F20) for unpolarised input (reference.first_column, .dolp)."""
    amp, rs, rp, w, a_i, _, a_r, b_r = _point(g, p, kind, dist)
    lin = amp * 0.5 * (rs - rp)
    diff = w * a_i
    f00 = amp * 0.5 * (rs + rp) + diff * a_r
    f10 = lin * g[10] + diff * b_r
    f20 = lin * g[11]
    if kind == 0:
        dolp = abs(rs - rp) / (rs + rp)  # the specular-only limit: D and G cancel
    else:
        # |(F10, F20)| without the η_r rotation where only the specular lobe is polarised.
        pol = math.sqrt(f10 * f10 + f20 * f20) if kind == 2 else abs(lin)
        dolp = pol / f00 if f00 > 0.0 else _NAN
    return dolp, f00, f10, f20


# ---------------------------------------------------------------- one-shot, angles in


@numba.njit(cache=True, inline="always", error_model="numpy")
def _dolp_one(ti, tr, ph, p, kind, dist) -> float:
    g = _geometry(ti, tr, ph)
    if kind == 0:  # the specular-only limit needs the facet's Fresnel terms only
        rs, rp = fresnel_rs_rp(g[2], g[3], p[0] * p[0] - p[1] * p[1], 2.0 * p[0] * p[1])
        return abs(rs - rp) / (rs + rp)
    return _first_column(g, p, kind, dist)[0]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _constants(p):
    """The parameter row as a tuple: loop-invariant locals (array reads inside a loop that
    also stores to an array are re-read per point and keep the loop from vectorising)."""
    return p[0], p[1], p[2], p[3], p[4]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _dolp_range(lo, hi, ti, tr, ph, p, kind, dist, out) -> None:
    q = _constants(p)
    for i in range(lo, hi):
        out[i] = _dolp_one(ti[i], tr[i], ph[i], q, kind, dist)


# Each loop with its (kind, dist) as constants: the compiler drops the other models'
# branches and keeps the loop branch-free, about 3× faster than testing them per point.
# Not inlined: the serial kernel and every parallel chunk call one compiled copy of the six
# loops (inlined into the parallel kernel too, they took minutes to compile).
@numba.njit(cache=True, error_model="numpy")
def _dolp_unswitched(lo, hi, ti, tr, ph, p, kind, dist, out) -> None:
    if dist == 0:
        if kind == 0:
            _dolp_range(lo, hi, ti, tr, ph, p, 0, 0, out)
        elif kind == 1:
            _dolp_range(lo, hi, ti, tr, ph, p, 1, 0, out)
        else:
            _dolp_range(lo, hi, ti, tr, ph, p, 2, 0, out)
    elif kind == 0:
        _dolp_range(lo, hi, ti, tr, ph, p, 0, 1, out)
    elif kind == 1:
        _dolp_range(lo, hi, ti, tr, ph, p, 1, 1, out)
    else:
        _dolp_range(lo, hi, ti, tr, ph, p, 2, 1, out)


@numba.njit(cache=True, error_model="numpy")
def dolp_serial(ti, tr, ph, p, kind, dist, out):  # fmt: skip
    _dolp_unswitched(0, ti.shape[0], ti, tr, ph, p, kind, dist, out)


_ONE_SHOT_CHUNK = 8192


@numba.njit(cache=True, parallel=True, error_model="numpy")
def dolp_parallel(ti, tr, ph, p, kind, dist, out):  # fmt: skip
    n = ti.shape[0]
    for c in numba.prange((n + _ONE_SHOT_CHUNK - 1) // _ONE_SHOT_CHUNK):
        lo = c * _ONE_SHOT_CHUNK
        _dolp_unswitched(lo, min(lo + _ONE_SHOT_CHUNK, n), ti, tr, ph, p, kind, dist, out)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _mueller_one(ti, tr, ph, p, kind, dist, out, i) -> None:
    g = _geometry(ti, tr, ph)
    amp, _, _, w, a_i, b_i, a_r, b_r = _point(g, p, kind, dist)
    c2i, s2i, c2r, s2r = g[8], g[9], g[10], g[11]
    # The facet's rs·rp* (not only |rs|², |rp|²), as pbrdf.fresnel.amplitudes.
    eps = complex(p[0], p[1]) ** 2
    root = cmath.sqrt(eps - g[3])
    rs = (g[2] - root) / (g[2] + root)
    rp = (eps * g[2] - root) / (eps * g[2] + root)
    rs2 = rs.real * rs.real + rs.imag * rs.imag
    rp2 = rp.real * rp.real + rp.imag * rp.imag
    x = rs * rp.conjugate()
    a = 0.5 * (rs2 + rp2)
    b = 0.5 * (rs2 - rp2)
    c = x.real
    d = x.imag
    # L(−η_r) · M_F · L(η_i), element by element as pbrdf.fresnel.global_mueller.
    out[i, 0, 0] = amp * a + w * a_r * a_i
    out[i, 0, 1] = amp * (b * c2i) + w * a_r * b_i
    out[i, 0, 2] = amp * (b * s2i)
    out[i, 0, 3] = amp * 0.0
    out[i, 1, 0] = amp * (c2r * b) + w * b_r * a_i
    out[i, 1, 1] = amp * (c2r * a * c2i + s2r * c * s2i) + w * b_r * b_i
    out[i, 1, 2] = amp * (c2r * a * s2i - s2r * c * c2i)
    out[i, 1, 3] = amp * (-s2r * d)
    out[i, 2, 0] = amp * (s2r * b)
    out[i, 2, 1] = amp * (s2r * a * c2i - c2r * c * s2i)
    out[i, 2, 2] = amp * (s2r * a * s2i + c2r * c * c2i)
    out[i, 2, 3] = amp * (c2r * d)
    out[i, 3, 0] = amp * 0.0
    out[i, 3, 1] = amp * (d * s2i)
    out[i, 3, 2] = amp * (-d * c2i)
    out[i, 3, 3] = amp * c


@numba.njit(cache=True, error_model="numpy")
def mueller_serial(ti, tr, ph, p, kind, dist, out):  # fmt: skip
    q = _constants(p)
    for i in range(ti.shape[0]):
        _mueller_one(ti[i], tr[i], ph[i], q, kind, dist, out, i)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def mueller_parallel(ti, tr, ph, p, kind, dist, out):  # fmt: skip
    q = _constants(p)
    for i in numba.prange(ti.shape[0]):
        _mueller_one(ti[i], tr[i], ph[i], q, kind, dist, out, i)


# ------------------------------------------------------- prepared geometry, population


@numba.njit(cache=True, error_model="numpy")
def prepare_serial(ti, tr, ph, out):  # fmt: skip
    """`out[j, f]`: field f of `GEOMETRY_FIELDS` at geometry j (angles in degrees)."""
    for j in range(ti.shape[0]):
        g = _geometry(ti[j], tr[j], ph[j])
        # One store per field: a loop over a tuple's fields indexes it at run time.
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = g[0], g[1], g[2], g[3]
        out[j, 4], out[j, 5], out[j, 6], out[j, 7] = g[4], g[5], g[6], g[7]
        out[j, 8], out[j, 9], out[j, 10], out[j, 11] = g[8], g[9], g[10], g[11]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _row(geo, j):
    return (geo[j, 0], geo[j, 1], geo[j, 2], geo[j, 3], geo[j, 4], geo[j, 5], geo[j, 6],
            geo[j, 7], geo[j, 8], geo[j, 9], geo[j, 10], geo[j, 11])  # fmt: skip


@numba.njit(cache=True, inline="always", error_model="numpy")
def _batch_range(lo, hi, geo, pop, kind, dist, out_dolp, out_f00) -> None:
    """Evaluations lo…hi−1 of the flat (parameter set m, geometry j) index m·N + j, one
    parameter set's run of geometries at a time (its row as loop-invariant constants)."""
    n_geo = geo.shape[0]
    flat = lo
    while flat < hi:
        m = flat // n_geo
        j0 = flat - m * n_geo
        j1 = min(n_geo, j0 + hi - flat)
        q = _constants(pop[m])
        for j in range(j0, j1):
            dolp, f00, _, _ = _first_column(_row(geo, j), q, kind, dist)
            out_dolp[m, j] = dolp
            out_f00[m, j] = f00
        flat += j1 - j0


@numba.njit(cache=True, error_model="numpy")
def _batch_unswitched(lo, hi, geo, pop, kind, dist, out_dolp, out_f00) -> None:
    """`_batch_range` with (kind, dist) as constants, as `_dolp_unswitched`."""
    if dist == 0:
        if kind == 0:
            _batch_range(lo, hi, geo, pop, 0, 0, out_dolp, out_f00)
        elif kind == 1:
            _batch_range(lo, hi, geo, pop, 1, 0, out_dolp, out_f00)
        else:
            _batch_range(lo, hi, geo, pop, 2, 0, out_dolp, out_f00)
    elif kind == 0:
        _batch_range(lo, hi, geo, pop, 0, 1, out_dolp, out_f00)
    elif kind == 1:
        _batch_range(lo, hi, geo, pop, 1, 1, out_dolp, out_f00)
    else:
        _batch_range(lo, hi, geo, pop, 2, 1, out_dolp, out_f00)


@numba.njit(cache=True, error_model="numpy")
def batch_serial(geo, pop, kind, dist, out_dolp, out_f00):  # fmt: skip
    _batch_unswitched(0, pop.shape[0] * geo.shape[0], geo, pop, kind, dist, out_dolp,
                      out_f00)


_CHUNK = 4096


@numba.njit(cache=True, parallel=True, error_model="numpy")
def batch_parallel(geo, pop, kind, dist, out_dolp, out_f00):  # fmt: skip
    total = pop.shape[0] * geo.shape[0]
    for c in numba.prange((total + _CHUNK - 1) // _CHUNK):
        lo = c * _CHUNK
        _batch_unswitched(lo, min(lo + _CHUNK, total), geo, pop, kind, dist, out_dolp,
                          out_f00)


# --------------------------------------------------------------------- python wrappers


def one_shot(what: str, ti: np.ndarray, tr: np.ndarray, ph: np.ndarray,
             internal: np.ndarray, kind: int, dist: int) -> np.ndarray:
    """DoLP (n,), Mueller (n, 4, 4) or (F00, F10, F20) (n, 3) at flat angle arrays in
    degrees (checked by the caller) for one internal parameter row."""
    p = np.ascontiguousarray(internal, dtype=np.float64)
    n = ti.size
    if what == "dolp":
        out = np.empty(n)
        kernels = (dolp_parallel, dolp_serial)
    else:  # the Stokes vector out for unpolarised light is the Mueller matrix's first column
        out = np.empty((n, 4, 4))
        kernels = (mueller_parallel, mueller_serial)
    launch(*kernels, (ti, tr, ph, p, kind, dist, out), n >= PARALLEL_THRESHOLD // 4)
    return np.ascontiguousarray(out[:, :3, 0]) if what == "stokes" else out


def prepare(ti: np.ndarray, tr: np.ndarray, ph: np.ndarray) -> np.ndarray:
    """(N, fields) prepared geometry of flat angle arrays in degrees (checked by the caller)."""
    out = np.empty((ti.shape[0], len(GEOMETRY_FIELDS)))
    prepare_serial(ti, tr, ph, out)
    return out


def batch(prepared: np.ndarray, internal: np.ndarray, modes: tuple[int, int],
          parallel: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(DoLP, F00), each (M, N), for internal rows (M, 5) at a prepared geometry."""
    m, n = internal.shape[0], prepared.shape[0]
    dolp = np.empty((m, n))
    f00 = np.empty((m, n))
    if parallel is None:
        parallel = m * n >= PARALLEL_THRESHOLD
    pop = np.ascontiguousarray(internal, dtype=np.float64)
    launch(batch_parallel, batch_serial, (prepared, pop, *modes, dolp, f00), parallel)
    return dolp, f00


# ------------------------------------------------------------------ the cache's dependency

#: Beside this file's cached kernels: the hash of `pbrdf/kernels.py` they were compiled with.
DEPENDENCY_STAMP = "kernels.depends-on.sha256"


def drop_stale_cache(cache_dir: Path, dependency: Path) -> bool:
    """Delete this module's cached kernels in `cache_dir` unless they were compiled against
    `dependency` as it is now; True if any were dropped. An unwritable cache is left alone
    (numba then compiles in memory, as it does for a cache it cannot write)."""
    digest = hashlib.sha256(dependency.read_bytes()).hexdigest()
    stamp = cache_dir / DEPENDENCY_STAMP
    with contextlib.suppress(OSError):
        if stamp.read_text() == digest:
            return False
    stem = Path(__file__).stem
    stale = [*cache_dir.glob(f"{stem}.*.nbi"), *cache_dir.glob(f"{stem}.*.nbc")]
    with contextlib.suppress(OSError):
        for path in stale:
            path.unlink(missing_ok=True)
        cache_dir.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    return bool(stale)


# The cache directory numba chose for this file (`__pycache__` beside it, or under
# NUMBA_CACHE_DIR): private to numba, read from a dispatcher (no public accessor).
drop_stale_cache(Path(dolp_serial._cache._cache_path), Path(_base.__file__))
