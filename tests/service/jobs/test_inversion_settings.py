"""An inversion body's values are what JSON says they are: a number is a number and a flag is
a flag (`0` is not false, `"16"` is not 16), each refused naming the field."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from service.jobs.inversion_settings import InversionSettings


@pytest.mark.parametrize(("field", "value"), [
    ("compare_refit", 0), ("compare", 1), ("weighted", "true"),
    ("population_size", "16"), ("population_size", True), ("bootstrap_samples", True),
    ("max_generations", 3.0), ("wavelength_nm", "600"), ("theta_i", [True]),
])
def test_a_value_of_another_json_type_is_refused(field: str, value: object) -> None:
    with pytest.raises(ValidationError) as err:
        InversionSettings.model_validate({field: value})
    assert [e["loc"][0] for e in err.value.errors()] == [field]


def test_json_values_of_the_right_type_pass() -> None:
    settings = InversionSettings.model_validate(
        {"compare_refit": True, "weighted": False, "population_size": 16, "wavelength_nm": 600,
         "bootstrap_samples": 50, "theta_i": [40, 50.5]})
    assert settings.compare_refit is True and settings.weighted is False
    assert settings.wavelength_nm == 600.0 and settings.theta_i == [40.0, 50.5]
