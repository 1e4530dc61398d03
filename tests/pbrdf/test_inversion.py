"""`pbrdf.invert`: recovery, reproducibility, the result contract, cancellation, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pbrdf.batch import Geometry
from pbrdf.inversion import InversionInputError, invert
from pbrdf.materials import MATERIALS
from pbrdf.params import BOUNDS, PARAM_NAMES
from tests.pbrdf.inversion_sets import measured, section_31_set, synthetic, training_set_7

GEOMETRY = section_31_set()


def test_section_31_set_has_668_geometries() -> None:
    ti, tr, ph = GEOMETRY
    assert ti.size == 668
    assert not np.any((ph == 0) & (tr == ti))


@pytest.mark.parametrize("name", sorted(MATERIALS))
def test_noise_free_data_recovers_every_parameter(name: str) -> None:
    truth = MATERIALS[name]
    dolp, _ = synthetic(truth, GEOMETRY)
    result = invert(*GEOMETRY, dolp, seed=11)
    rel = np.abs(result.params.to_array() / truth.to_array() - 1.0)
    assert np.all(rel < 1e-4), dict(zip(PARAM_NAMES, rel, strict=True))
    assert result.delta_e < 1e-12
    assert result.converged and not result.cancelled
    assert result.undetermined == () and not result.underdetermined


def test_same_seed_same_result_different_seed_same_optimum() -> None:
    truth = MATERIALS["alumina_99"]
    noisy, _, _ = measured(truth, GEOMETRY, seed=5)
    a = invert(*GEOMETRY, noisy, seed=3)
    b = invert(*GEOMETRY, noisy, seed=3)
    c = invert(*GEOMETRY, noisy, seed=4)
    assert a.params == b.params and a.history == b.history and a.stderr == b.stderr
    assert a.history != c.history  # the GA really ran differently …
    assert c.delta_e == pytest.approx(a.delta_e, rel=1e-6)  # … and found the same minimum
    assert a.seed == 3


def test_result_reports_eq11_eq12_and_is_json_serialisable() -> None:
    truth = MATERIALS["iron"]
    noisy, _, _ = measured(truth, GEOMETRY, seed=6)
    result = invert(*GEOMETRY, noisy, seed=0)
    model = Geometry(*GEOMETRY).evaluate(result.params).dolp[0]
    assert result.delta_e == pytest.approx(np.sum((model - noisy) ** 2) / np.sum(noisy**2))
    assert result.rmse == pytest.approx(math.sqrt(np.mean((noisy - model) ** 2)))
    # With Eq. 11 minimised, the noise level estimated from the fit is near the true 0.005.
    assert 0.004 < result.noise_scale["dolp"] < 0.006
    assert len(result.history) == result.generations + 1
    assert all(b <= a for a, b in zip(result.history, result.history[1:], strict=False))
    assert result.n_evaluations > 16 + result.generations * 14  # GA plus polish and Jacobian
    assert result.seconds > 0

    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    for key in ("params", "stderr", "ci95", "correlation"):
        assert list(doc[key]) == list(PARAM_NAMES)
    assert doc["delta_e"] == pytest.approx(result.delta_e)
    assert doc["correlation"]["n"]["n"] == pytest.approx(1.0)
    for name in PARAM_NAMES:
        lo, hi = doc["ci95"][name]
        assert BOUNDS[name][0] <= lo <= doc["params"][name] <= hi <= BOUNDS[name][1]
    assert {"n_evaluations", "generations", "seconds", "history", "converged",
            "cancelled", "undetermined"} <= set(doc)


def test_progress_is_called_each_generation_and_can_cancel() -> None:
    truth = MATERIALS["polypropylene"]
    dolp, _ = synthetic(truth, GEOMETRY)
    calls: list[tuple[int, float]] = []

    def progress(generation: int, best_delta_e: float) -> bool:
        calls.append((generation, best_delta_e))
        return generation >= 2

    result = invert(*GEOMETRY, dolp, seed=1, progress=progress)
    assert [g for g, _ in calls] == [0, 1, 2]
    assert [d for _, d in calls] == result.history
    assert result.cancelled and not result.converged
    assert result.generations == 2 and result.stop_reason == "cancelled"
    assert json.dumps(result.to_dict(), allow_nan=False)


def test_papers_seven_point_training_set_runs_and_is_flagged_underdetermined() -> None:
    geometry = training_set_7()
    truth = MATERIALS["polypropylene"]
    dolp, _ = synthetic(truth, geometry)
    noisy = np.clip(dolp + 0.005 * np.random.default_rng(7).standard_normal(7), 0, 1)
    result = invert(*geometry, noisy, seed=0)
    assert result.n_points == 7
    assert len(result.undetermined) >= 3  # seven points on one arc cannot pin six parameters
    assert result.underdetermined and result.to_dict()["underdetermined"] is True
    assert result.to_dict()["undetermined"] == list(result.undetermined)


def test_narrowed_bounds_are_respected() -> None:
    truth = MATERIALS["polypropylene"]
    dolp, _ = synthetic(truth, GEOMETRY)
    result = invert(*GEOMETRY, dolp, bounds={"n": (1.2, 1.4)}, seed=0)
    assert 1.2 <= result.params.n <= 1.4
    assert result.params.n == pytest.approx(1.4, abs=1e-3)  # the truth, 1.471, is beyond
    assert result.bounds["n"] == (1.2, 1.4) and result.bounds["k"] == BOUNDS["k"]


def test_constant_sigma_has_the_eq11_minimum_and_absolute_errors() -> None:
    truth = MATERIALS["alumina_99"]
    noisy, _, _ = measured(truth, GEOMETRY, seed=8)
    plain = invert(*GEOMETRY, noisy, seed=0)
    weighted = invert(*GEOMETRY, noisy, dolp_sigma=0.005, seed=0)
    # A constant weight rescales Eq. 11 without moving its minimum.
    assert np.allclose(weighted.params.to_array(), plain.params.to_array(), rtol=1e-4)
    assert weighted.weighted and not plain.weighted
    # Absolute errors from σ = 0.005 against errors scaled by the estimated noise level.
    ratio = np.array([weighted.stderr[k] / plain.stderr[k] for k in PARAM_NAMES])
    assert np.allclose(ratio, 0.005 / plain.noise_scale["dolp"], rtol=1e-3)


def test_joint_fit_without_sigmas_recovers_noise_free_data() -> None:
    truth = MATERIALS["green_paint_al"]
    dolp, f00 = synthetic(truth, GEOMETRY)
    result = invert(*GEOMETRY, dolp, brdf=f00, seed=2)
    assert result.joint
    assert np.allclose(result.params.to_array(), truth.to_array(), rtol=1e-4)
    assert result.rmse_brdf is not None and result.rmse_brdf < 1e-8


def _base() -> dict[str, object]:
    ti, tr, ph = training_set_7()
    return {"theta_i": ti, "theta_r": tr, "phi": ph, "dolp": np.full(7, 0.3)}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"dolp": [0.3, 0.3, np.nan, 0.3, 0.3, 0.3, 0.3]}, r"dolp\[2\].*finite"),
        ({"dolp": [0.3, 0.3, 0.3, 1.2, 0.3, 0.3, 0.3]}, r"dolp\[3\] = 1.2 is outside \[0, 1\]"),
        ({"dolp": [0.3, -0.1, 0.3, 0.3, 0.3, 0.3, 0.3]}, r"outside \[0, 1\]"),
        ({"theta_r": [0.0, 10.0, 20.0]}, "lengths must match"),
        ({"theta_i": [50.0] * 5, "theta_r": [0.0] * 5, "phi": [180.0] * 5, "dolp": [0.3] * 5},
         "5 points cannot determine 6 parameters"),
        ({"theta_i": [95.0] * 7}, r"theta_i must be in \[0, 90\)"),
        ({"phi": [180.0, np.inf, 180.0, 180.0, 180.0, 180.0, 180.0]}, "finite"),
        ({"bounds": {"n": (0.5, 3.0)}}, r"leaves the physical range \[1.0, 4.0\]"),
        ({"bounds": {"k": (2.0, 1.0)}}, "must not exceed"),
        ({"bounds": {"eta": (0.0, 1.0)}}, "unknown parameter 'eta'"),
        ({"dolp_sigma": 0.0}, "dolp_sigma must be > 0"),
        ({"dolp_sigma": [0.01] * 6}, "lengths must match"),
        ({"brdf_sigma": 0.01}, "brdf_sigma given without brdf"),
        ({"brdf": [0.1, 0.1, -0.1, 0.1, 0.1, 0.1, 0.1]}, "must be ≥ 0"),
        ({"terms": ("specular", "glitter")}, "terms must be"),
        ({"population_size": 2}, "population_size"),
        ({"shadowing": "torrance"}, "shadowing='torrance' is not one of"),
        ({"initial": [(1.5, 0.1, 0.3, 0.5, 0.5, 0.5)]}, "initial must be"),
    ],
)
def test_bad_input_is_a_clear_value_error(change: dict[str, object], message: str) -> None:
    kwargs = _base()
    kwargs.update(change)
    args = [kwargs.pop(k) for k in ("theta_i", "theta_r", "phi", "dolp")]
    with pytest.raises(InversionInputError, match=message) as info:
        invert(*args, **kwargs)
    assert isinstance(info.value, ValueError)


def test_ga_evaluates_each_generation_in_one_batched_model_call(monkeypatch) -> None:
    truth = MATERIALS["iron"]
    dolp, _ = synthetic(truth, GEOMETRY)
    rows: list[int] = []
    original = Geometry.evaluate

    def counting(self, population, **kwargs):
        rows.append(np.atleast_2d(population).shape[0])
        return original(self, population, **kwargs)

    monkeypatch.setattr(Geometry, "evaluate", counting)
    result = invert(*GEOMETRY, dolp, seed=0, population_size=20, max_generations=6,
                    polish=False)
    # Initial population, then one call per generation for the 18 children (2 elites kept).
    assert rows[: 1 + result.generations] == [20] + [18] * result.generations
    assert result.n_evaluations == sum(rows)


def test_polishing_more_distinct_starts_never_ends_worse() -> None:
    truth = MATERIALS["green_paint_al"]
    noisy, _, _ = measured(truth, GEOMETRY, seed=12)
    one = invert(*GEOMETRY, noisy, seed=5)
    three = invert(*GEOMETRY, noisy, seed=5, starts=3)
    assert three.delta_e <= one.delta_e * (1 + 1e-9)
    assert three.n_evaluations > one.n_evaluations  # the extra starts were really polished
