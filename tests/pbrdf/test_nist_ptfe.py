"""The models against a published measurement nobody here made: NIST's Mueller-matrix BRDF
of sintered PTFE (Germer, Appl. Opt. 2017; examples/data/nist-ptfe/).

PTFE is a volume scatterer: its light comes back from many scattering events inside the
material, nearly depolarised (DoLP ≲ 0.07), with a forward-scattering rise at grazing
incidence. The paper's six-parameter model can only mimic that with its diffuse terms at
their limits; no surface model of the zoo describes it at a rig's noise. What must hold:
the file is read in this project's angles, the fit says which parameters sit on a bound,
and the selection says plainly that no candidate describes the data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pbrdf import invert, select_model
from pbrdf.conventions import read_nist_mueller_brdf

DATA = Path(__file__).resolve().parents[2] / "examples" / "data" / "nist-ptfe" / "PTFE.data.csv"
# A rig's noise (the §3.1 protocol's): DoLP 0.005 absolute, BRDF 2 % relative.
DOLP_SIGMA, BRDF_REL_SIGMA = 0.005, 0.02


@pytest.fixture(scope="module")
def ptfe_633():
    return read_nist_mueller_brdf(DATA, 0.633)


def _data(t) -> dict[str, np.ndarray]:
    return {"dolp_sigma": np.full(t.dolp.size, DOLP_SIGMA), "brdf": t.brdf,
            "brdf_sigma": BRDF_REL_SIGMA * t.brdf}


def test_the_table_is_read_in_this_projects_angles(ptfe_633) -> None:
    t = ptfe_633
    assert t.theta_i.size == 1824  # 6 incidences × the hemisphere's grid, per wavelength
    assert set(np.round(t.theta_i)) == {0.0, 15.0, 30.0, 45.0, 60.0, 75.0}
    assert np.all((t.theta_r >= 0) & (t.theta_r < 90) & (t.phi >= 0) & (t.phi < 360))
    # Forward scattering at grazing incidence peaks near the specular plane, φ = 180° here
    # (the file's φr ≈ 0°, its source at azimuth 180°).
    grazing = (np.isclose(t.theta_i, 75.0)) & (np.abs(t.theta_r - 75.0) < 12.0)
    peak = t.phi[grazing][np.argmax(t.brdf[grazing])]
    assert abs(peak - 180.0) < 30.0, peak
    # Nearly depolarised, as a volume scatterer is.
    assert 0.0 < np.median(t.dolp) < 0.03 and t.dolp.max() < 0.1


def test_other_wavelengths_and_other_files_are_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"no rows at λ = 0\.7 µm"):
        read_nist_mueller_brdf(DATA, 0.7)
    other = tmp_path / "other.csv"
    other.write_text("theta_i,theta_r,phi,dolp\n10,20,180,0.1\n")
    with pytest.raises(ValueError, match="not a NIST Mueller-matrix BRDF table"):
        read_nist_mueller_brdf(other, 0.633)


def test_the_paper_model_puts_n_and_c_on_their_bounds_and_says_it_misfits(ptfe_633) -> None:
    t = ptfe_633
    result = invert(t.theta_i, t.theta_r, t.phi, t.dolp, **_data(t), seed=0)
    # Depolarised light the model can only make with a facet index of 1 (no specular
    # polarisation) and a Minnaert exponent of 1 (Lambertian): both limits of the search.
    assert result.at_bound == {"n": "lower", "c": "upper"}
    assert not result.fit.adequate
    for name in ("n", "c"):  # one-sided intervals from the bound, not clipped linear ones
        low, high = result.ci95[name]
        assert low <= result.params.as_dict()[name] <= high


def test_model_selection_says_no_candidate_describes_ptfe(ptfe_633) -> None:
    t = ptfe_633
    selection = select_model(t.theta_i, t.theta_r, t.phi, t.dolp, **_data(t), seed=0)
    assert all(not c.result.fit.adequate for c in selection.candidates)
    assert selection.verdict.startswith("No candidate describes the data")
    assert selection.best in selection.verdict  # the least bad is named, with its misfit
