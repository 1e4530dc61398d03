"""The joint-fit claim: DoLP alone leaves k and R∞ loose; adding 1 % BRDF pins them all."""

from __future__ import annotations

import pytest

from pbrdf.inversion import invert
from pbrdf.materials import MATERIALS
from pbrdf.params import PARAM_NAMES
from tests.pbrdf.inversion_sets import measured, section_31_set

GEOMETRY = section_31_set()


@pytest.mark.parametrize("name", ["polypropylene", "alumina_99", "green_paint_al"])
def test_brdf_at_one_percent_pins_what_dolp_alone_leaves_loose(name: str) -> None:
    truth = MATERIALS[name]
    noisy, brdf, f00 = measured(truth, GEOMETRY, seed=42)

    alone = invert(*GEOMETRY, noisy, dolp_sigma=0.005, seed=0)
    joint = invert(*GEOMETRY, noisy, dolp_sigma=0.005, brdf=brdf, brdf_sigma=0.01 * f00,
                   seed=0)

    t = truth.as_dict()
    rel_alone = {k: alone.stderr[k] / t[k] for k in PARAM_NAMES}
    rel_joint = {k: joint.stderr[k] / t[k] for k in PARAM_NAMES}
    # DoLP alone: k and R∞ uncertain by tens of percent.
    assert rel_alone["k"] > 0.2 and rel_alone["r_inf"] > 0.15, rel_alone
    # With BRDF: every parameter to about 2 % (≤ 3 %), and the fit agrees with the truth.
    assert max(rel_joint.values()) < 0.03, rel_joint
    assert joint.undetermined == ()
    z = {k: (getattr(joint.params, k) - t[k]) / joint.stderr[k] for k in PARAM_NAMES}
    assert max(abs(v) for v in z.values()) < 4.0, z


def test_iron_joint_fit_leaves_n_near_ten_percent() -> None:
    # Stated in the README: for iron the joint fit pins all but n to ~2 %; n stays ~9 %.
    truth = MATERIALS["iron"]
    noisy, brdf, f00 = measured(truth, GEOMETRY, seed=42)
    joint = invert(*GEOMETRY, noisy, dolp_sigma=0.005, brdf=brdf, brdf_sigma=0.01 * f00,
                   seed=0)
    t = truth.as_dict()
    rel = {k: joint.stderr[k] / t[k] for k in PARAM_NAMES}
    assert 0.03 < rel["n"] < 0.2
    assert max(v for k, v in rel.items() if k != "n") < 0.03, rel


def test_joint_fit_without_sigmas_estimates_each_noise_level() -> None:
    # DoLP noise is absolute (0.005), BRDF noise relative (1 %): both levels come back.
    truth = MATERIALS["alumina_99"]
    noisy, brdf, f00 = measured(truth, GEOMETRY, seed=9)
    result = invert(*GEOMETRY, noisy, brdf=brdf, seed=0)
    assert result.noise_scale["dolp"] == pytest.approx(0.005, rel=0.15)
    assert result.noise_scale["brdf"] == pytest.approx(0.01, rel=0.15)
    with_sigmas = invert(*GEOMETRY, noisy, dolp_sigma=0.005, brdf=brdf, brdf_sigma=0.01 * f00,
                         seed=0)
    # Right sigmas: each block's sqrt(χ²/dof) near 1.
    assert with_sigmas.noise_scale["dolp"] == pytest.approx(1.0, rel=0.15)
    assert with_sigmas.noise_scale["brdf"] == pytest.approx(1.0, rel=0.15)
