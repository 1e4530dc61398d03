"""`pbrdf.compare`: which references ran, the paper's improvement formula, refits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbrdf.compare import compare, improvement_percent
from pbrdf.inversion import InversionInputError
from pbrdf.materials import MATERIALS
from tests.pbrdf.inversion_sets import measured, section_31_set, synthetic

GEOMETRY = section_31_set()


def test_improvement_is_the_papers_table_2_formula() -> None:
    # Table 2, polypropylene: RMSE1 (V-groove) 0.0936, RMSE2 (specular) 0.0486, ours 0.0275;
    # the paper prints 70.61 % and 43.41 % (computed from unrounded RMSEs).
    assert improvement_percent(0.0936, 0.0275) == pytest.approx(70.61, abs=0.02)
    assert improvement_percent(0.0486, 0.0275) == pytest.approx(43.41, abs=0.02)
    assert improvement_percent(0.02, 0.03) == pytest.approx(-50.0)


def specular_only_dolp(theta_i, theta_r, phi, n: float, k: float) -> np.ndarray:
    """|Rs − Rp| / (Rs + Rp) at the facet angle β, cos 2β = ω_i · ω_r (independent maths)."""
    ti, tr, ph = (np.radians(a) for a in (theta_i, theta_r, phi))
    wi = np.stack([np.sin(ti), np.zeros_like(ti), np.cos(ti)])
    wr = np.stack([np.sin(tr) * np.cos(ph), np.sin(tr) * np.sin(ph), np.cos(tr)])
    beta = 0.5 * np.arccos(np.clip(np.sum(wi * wr, axis=0), -1, 1))
    m = complex(n, k)
    cos_t = np.sqrt(1 - np.sin(beta) ** 2 / m**2 + 0j)
    rs = abs((np.cos(beta) - m * cos_t) / (np.cos(beta) + m * cos_t)) ** 2
    rp = abs((m * np.cos(beta) - cos_t) / (m * np.cos(beta) + cos_t)) ** 2
    return np.abs(rs - rp) / (rs + rp)


def test_same_parameter_scores_and_what_each_reference_is() -> None:
    truth = MATERIALS["polypropylene"]
    noisy, _, _ = measured(truth, GEOMETRY, seed=1)
    result = compare(*GEOMETRY, noisy, params=truth, refit=False)
    assert result.params_source == "given" and result.rmse_refitted is None
    assert 0.004 < result.rmse < 0.006  # the model that made the data: the noise level
    ref1, ref2 = result.references
    expected = np.sqrt(np.mean((noisy - specular_only_dolp(*GEOMETRY, truth.n, truth.k)) ** 2))
    assert ref1.rmse_same_params == pytest.approx(expected, rel=1e-9)
    assert ref1.improvement_same_params_percent == pytest.approx(
        (expected - result.rmse) / expected * 100
    )
    assert ref2.model.shadowing == "vgroove" and ref2.rmse_same_params != result.rmse
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert [r["name"] for r in doc["references"]] == ["reference_1", "reference_2"]
    assert "specular term only" in doc["references"][0]["description"]
    assert "V-groove" in doc["references"][1]["description"]
    assert doc["references"][1]["paper_column"] == "RMSE1"
    text = result.table()
    assert "reference_1: specular term only" in text and "V-groove" in text


def test_refit_finds_the_model_that_made_the_data() -> None:
    # Data from reference 2 (V-groove G) at large angles, where the two G differ: refitted,
    # reference 2 must beat this model (negative improvement) and reach the noise level.
    ti, tr, ph = np.meshgrid([60.0, 70.0, 80.0], [50.0, 60.0, 70.0, 80.0, 85.0],
                             np.arange(90.0, 271.0, 15.0), indexing="ij")
    geometry = (ti.ravel(), tr.ravel(), ph.ravel())
    truth = MATERIALS["green_paint_al"]
    dolp, _ = synthetic(truth, geometry, shadowing="vgroove")
    noisy = np.clip(dolp + 0.002 * np.random.default_rng(0).standard_normal(dolp.size), 0, 1)
    result = compare(*geometry, noisy, seed=0)
    ref1, ref2 = result.references
    assert result.params_source == "fitted"
    assert ref2.rmse_refitted is not None and ref2.rmse_refitted < 0.0025
    assert ref2.improvement_refitted_percent is not None
    assert ref2.improvement_refitted_percent < 0
    # Seeded with this model's parameters, no refit scores worse than them.
    for ref in result.references:
        assert ref.rmse_refitted <= ref.rmse_same_params + 1e-12
    # Specular only: DoLP reaches only n and k, so the refit cannot pin the other four.
    assert {"sigma", "c", "rho0", "r_inf"} <= set(ref1.undetermined_refitted)


def test_bad_input() -> None:
    with pytest.raises(InversionInputError, match="outside"):
        compare([50.0] * 7, [10.0] * 7, [180.0] * 7, [2.0] * 7, params=MATERIALS["iron"])
    with pytest.raises(InversionInputError, match=r"pbrdf\.Params"):
        compare(*GEOMETRY, np.full(668, 0.2), params=(1.5, 0.1, 0.3, 0.5, 0.5, 0.5))


def test_the_zoo_models_are_listed_refitted(monkeypatch: pytest.MonkeyPatch) -> None:
    import pbrdf
    from pbrdf.fit_model import PBRDF
    from tests.pbrdf.toy_models import TOYS, _geometry, toy_observables

    monkeypatch.setattr(pbrdf, "MODELS", {"paper": PBRDF, **TOYS}, raising=False)
    noisy, _, _ = measured(MATERIALS["polypropylene"], GEOMETRY, seed=3)
    result = compare(*GEOMETRY, noisy, refit=True, seed=1,
                     bounds={"n": (1.2, 2.0), "sigma": (0.05, 0.9)})
    assert [z.model for z in result.zoo] == ["toy2", "toy3"]
    cos_b, cos_n = _geometry(*GEOMETRY)
    for z in result.zoo:
        x = np.array([[z.params_refitted["n"], z.params_refitted.get("s", 0.3),
                       z.params_refitted["w"]]])
        # Eq. 12 of the toy's own closed form at the refitted parameters.
        own = toy_observables(x, cos_b, cos_n)["dolp"][0]
        assert z.rmse_refitted == pytest.approx(np.sqrt(np.mean((noisy - own) ** 2)), rel=1e-9)
        assert z.improvement_refitted_percent == pytest.approx(
            improvement_percent(z.rmse_refitted, result.rmse_refitted))
        # The paper model generated the data: a toy fits it worse.
        assert z.rmse_refitted > result.rmse_refitted
        # The paper's bounds on n apply to the toys' n (clipped to their range), not sigma.
        assert 1.2 <= z.params_refitted["n"] <= 2.0
    out = json.loads(json.dumps(result.to_dict()))
    assert [z["model"] for z in out["zoo"]] == ["toy2", "toy3"]
    assert "toy3, refitted: RMSE" in result.table()
    assert compare(*GEOMETRY, noisy, refit=False, seed=1).zoo == ()
