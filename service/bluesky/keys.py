"""The data keys of a scan's Bluesky documents: one table for both faces.

`GET /api/v1/scans/{id}/documents` describes its streams with these, and the ophyd-async
devices of `service.clients.ophyd_rig` read under the same names, units, dtypes and shapes,
so a lab's own RunEngine run and a service scan land in one catalog as the same columns.
Units are those of the service's tables (`service.store.records`): degrees, nanometres,
S0…S2 in dark-subtracted counts per µs at unit gain (relative, not radiometric), DoLP a
fraction, BRDF in sr⁻¹.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from event_model import DataKey

JsonType = Literal["number", "integer", "array", "string", "boolean"]


@dataclass(frozen=True)
class Key:
    """One data key: what an event's `data[name]` holds."""

    name: str
    units: str | None
    source: str
    dtype: JsonType = "number"
    dtype_numpy: str = "<f8"
    external: bool = False  # the value is a datum id: the data is in a file (resource)

    def data_key(self, shape: list[int | None] | None = None) -> DataKey:
        key = DataKey(dtype=self.dtype, dtype_numpy=self.dtype_numpy, shape=shape or [],
                      source=self.source, units=self.units)
        if self.external:
            key["external"] = "FILESTORE:"
        return key


# --- the primary stream: one event per measured point ---------------------------------

# The three stages: the planner's commanded angle (the ophyd face: the reached one).
STAGES = ("incidence", "detection", "azimuth")
STAGE_KEYS = tuple(Key(name, "deg", f"gonio:stage:{name}") for name in STAGES)

# What one measurement (one analyzer set at one pose) gives: the detector's keys.
GEOMETRY_KEYS = (
    Key("theta_i", "deg", "gonio:geometry"),
    Key("theta_r", "deg", "gonio:geometry"),
    Key("phi", "deg", "gonio:geometry"),
    Key("wavelength_nm", "nm", "gonio:lctf"),
)
ANALYZER_KEY = Key("analyzer_deg", "deg", "gonio:analyzer", dtype="array")
_STOKES_UNITS = {"s0": "counts/us", "s1": "counts/us", "s2": "counts/us", "dolp": "1",
                 "aop": "deg"}
# The values, then their standard errors (`*_se`, in the value's unit).
STOKES_KEYS = tuple(Key(name + suffix, unit, "gonio:stokes") for suffix in ("", "_se")
                    for name, unit in _STOKES_UNITS.items())
# Only a radiometrically calibrated scan has these (a single measurement never has).
BRDF_KEYS = (Key("brdf", "1/sr", "gonio:stokes"), Key("brdf_se", "1/sr", "gonio:stokes"))


def detector_keys(analyzer_count: int, *, calibrated: bool = False) -> dict[str, DataKey]:
    """The Stokes detector's data keys for an analyzer set of `analyzer_count` angles."""
    keys = {k.name: k.data_key() for k in GEOMETRY_KEYS}
    keys[ANALYZER_KEY.name] = ANALYZER_KEY.data_key([analyzer_count])
    keys.update({k.name: k.data_key() for k in STOKES_KEYS})
    if calibrated:
        keys.update({k.name: k.data_key() for k in BRDF_KEYS})
    return keys


def primary_keys(analyzer_count: int, *, calibrated: bool = False) -> dict[str, DataKey]:
    """The primary stream's data keys: the stages, then the detector's."""
    return {**{k.name: k.data_key() for k in STAGE_KEYS},
            **detector_keys(analyzer_count, calibrated=calibrated)}


# --- the captures stream: one event per stored frame (the service's documents only) ----

CAPTURE_KEYS = (
    Key("point", None, "gonio:store", dtype="integer", dtype_numpy="<i8"),
    Key("analyzer_deg", "deg", "gonio:analyzer"),
    Key("repeat", None, "gonio:camera", dtype="integer", dtype_numpy="<i8"),
    *(Key(name, unit, "gonio:camera") for name, unit in (
        ("roi_mean", "counts"), ("roi_std", "counts"), ("saturated_fraction", "1"),
        ("dark_mean", "counts"), ("exposure_us", "us"), ("gain_db", "dB"))),
)
FRAME_KEY = Key("frame", "counts", "gonio:camera", dtype="array", dtype_numpy="<u2",
                external=True)
# A frame file's spec in the resource documents: one 16-bit greyscale PNG per datum
# (`service.frame_files`); read with `service.bluesky.frame_handler.PNG16Handler`.
FRAME_SPEC = "GONIO_PNG16"


def capture_keys(*, frames: bool) -> dict[str, DataKey]:
    keys = {k.name: k.data_key() for k in CAPTURE_KEYS}
    if frames:  # the frame size is the camera's (its region), not known from the scan
        keys[FRAME_KEY.name] = FRAME_KEY.data_key([None, None])
    return keys
