"""Model selection speed, and the cost of one joint fit with two parameters on their bounds.

1. `pbrdf.select_model` over every model of `pbrdf.MODELS` (each with all its microfacet
   distributions), 5-fold cross-validation, on §3.1 joint data: θi 30/40/50/60 × θr 0–60
   step 10 × φ 0–345 step 15 minus the 4 coincident directions (668 geometries), DoLP and
   F00 of the paper's polypropylene (Table 1) with DoLP noise 0.005 and BRDF noise 2 %,
   sigmas given. Target (2 cores): ≤ 3 s.
2. One joint fit (`pbrdf.invert`, paper model, sigmas given) of NIST's PTFE data at 633 nm
   (examples/data/nist-ptfe/, Germer, Appl. Opt. 56(33), 9333 (2017); ``--ptfe`` another
   file of that format), where n sits on its lower bound and c on its upper one, so both get
   one-sided profile intervals (docs/intervals.md); sigmas ``--dolp-sigma`` (0.005) and
   ``--brdf-rel-sigma`` (2 %). Target: ≤ 1 s.
3. `select_model` at each of the file's wavelengths: the verdict and every candidate's
   χ²/dof, BIC, cross-validated errors and parameters at a bound.

Printed: median wall seconds over ``--repeats`` runs, model evaluations, the selection's
best and verdict, the fit's at-bound parameters and their intervals, and part 3.

    .venv/bin/python bench/model_selection.py [--repeats 3] [--ptfe PATH]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from pbrdf import MATERIALS, Params, invert, select_model
from pbrdf.batch import Geometry
from pbrdf.conventions import read_nist_mueller_brdf
from pbrdf.paper_geometries import section_31_set

PTFE = Path(__file__).resolve().parents[1] / "examples" / "data" / "nist-ptfe" / "PTFE.data.csv"
DOLP_NOISE = 0.005
BRDF_NOISE = 0.02


def paper_data(params: Params, geometry: tuple[np.ndarray, ...], dolp_noise: float,
               brdf_noise: float, seed: int) -> dict[str, np.ndarray]:
    result = Geometry(*geometry).evaluate(params.to_array()[None, :])
    dolp, brdf = np.asarray(result.dolp)[0], np.asarray(result.f00)[0]
    rng = np.random.default_rng(seed)
    return {
        "dolp": np.clip(dolp + dolp_noise * rng.standard_normal(dolp.size), 0.0, 1.0),
        "dolp_sigma": np.full(dolp.size, dolp_noise),
        "brdf": brdf * (1.0 + brdf_noise * rng.standard_normal(brdf.size)),
        "brdf_sigma": brdf_noise * brdf,
    }


def ptfe_rows(path: Path, wavelength_um: float, dolp_sigma: float, brdf_rel_sigma: float,
              ) -> tuple[tuple[np.ndarray, ...], dict[str, np.ndarray]]:
    """The NIST table's rows at one wavelength (`pbrdf.conventions.read_nist_mueller_brdf`),
    with the sigmas given on the command line."""
    t = read_nist_mueller_brdf(path, wavelength_um)
    return (t.theta_i, t.theta_r, t.phi), {
        "dolp": np.clip(t.dolp, 0.0, 1.0), "dolp_sigma": np.full(t.dolp.size, dolp_sigma),
        "brdf": t.brdf, "brdf_sigma": brdf_rel_sigma * t.brdf,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ptfe", type=Path, default=PTFE,
                        help="a NIST Mueller-matrix BRDF table (default: the repository's)")
    parser.add_argument("--dolp-sigma", type=float, default=0.005)
    parser.add_argument("--brdf-rel-sigma", type=float, default=0.02)
    args = parser.parse_args()

    geometry = section_31_set()
    data = paper_data(MATERIALS["polypropylene"], geometry, DOLP_NOISE, BRDF_NOISE, seed=1)
    invert(*geometry, **data, seed=0, max_generations=1)  # compile / warm the kernels once
    seconds = []
    for r in range(args.repeats):
        started = time.perf_counter()
        selection = select_model(*geometry, **data, seed=r)
        seconds.append(time.perf_counter() - started)
    labels = [c.label for c in selection.candidates]
    print(f"select_model, {len(labels)} candidates ({', '.join(labels)}), 5-fold CV, "
          f"{geometry[0].size} geometries (joint): median {statistics.median(seconds):.2f} s "
          f"(runs {', '.join(f'{s:.2f}' for s in seconds)}; target ≤ 3 s)")
    print(f"  best {selection.best}; verdict: {selection.verdict}")

    geometry, data = ptfe_rows(args.ptfe, 0.633, args.dolp_sigma, args.brdf_rel_sigma)
    source = f"{args.ptfe.name} at 633 nm"
    seconds, result = [], None
    for r in range(args.repeats):
        started = time.perf_counter()
        result = invert(*geometry, **data, seed=r)
        seconds.append(time.perf_counter() - started)
    assert result is not None
    print(f"joint fit, {geometry[0].size} geometries, {source}: median "
          f"{statistics.median(seconds):.2f} s (runs {', '.join(f'{s:.2f}' for s in seconds)}; "
          f"target ≤ 1 s), {result.n_evaluations} model evaluations")
    print(f"  at bound {result.at_bound}; "
          + ", ".join(f"{n} [{lo:.4g}, {hi:.4g}]" for n, (lo, hi) in result.ci95.items()))
    table = np.genfromtxt(args.ptfe, delimiter=",", names=True)
    for wavelength in sorted({float(w) for w in np.round(table["lambda"], 4)}):
        geometry, data = ptfe_rows(args.ptfe, wavelength, args.dolp_sigma,
                                   args.brdf_rel_sigma)
        started = time.perf_counter()
        selection = select_model(*geometry, **data, seed=0)
        print(f"PTFE {wavelength * 1000:g} nm, {geometry[0].size} geometries "
              f"({time.perf_counter() - started:.1f} s): best {selection.best}; "
              f"{selection.verdict}")
        for c in selection.candidates:
            fit = c.result.fit
            print(f"    {c.rank}. {c.label:<24} χ²/dof {fit.chi2_dof:8.3g}  BIC {c.bic:10.4g}"
                  f"  CV RMSE DoLP {c.cv.rmse_dolp:.4f}  BRDF {c.cv.rmse_brdf_rel:.3f}"
                  f"  at bound {dict(c.result.at_bound) or '-'}")


if __name__ == "__main__":
    main()
