"""GenICam camera backend (USB3 Vision / GigE Vision) through `harvesters`.

UNTESTED WITHOUT HARDWARE. The suite exercises this class only against a stand-in for the
`harvesters` API (tests/drivers/test_genicam.py); it has not been run on the rig's Daheng
MER2-502-79U3M. `harvesters` is the optional extra `camera` (`pip install 'gonio[camera]'`)
and is imported only when a camera is opened, so the rest of the project never needs it.
A GenTL producer (`.cti` file, from the camera vendor's SDK) must be installed.

Features used are SFNC names: `PixelFormat` (Mono12), `ExposureTime` (µs), `Gain` (dB),
`Width`/`Height`, `TriggerMode`/`TriggerSource`/`TriggerSoftware`. Each `capture()` fires a
software trigger, so the frame is exposed after the call (never a stale frame from while the
stages were moving).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from drivers.errors import DeviceError, DeviceTimeout
from drivers.frame_region import MeasurementRegion
from drivers.range_check import checked_number

MAX_COUNT_12BIT = 4095


class BackendUnavailable(DeviceError):
    """The optional `harvesters` package (extra `camera`) is not installed."""


def _harvester_class() -> Any:
    try:
        from harvesters.core import Harvester  # imported here: an optional dependency
    except ImportError as exc:
        raise BackendUnavailable(
            "the GenICam backend needs the optional 'harvesters' package: "
            "pip install 'gonio[camera]'",
            device="camera",
        ) from exc
    return Harvester


def _feature(node_name: str, field: str) -> property:
    """A float GenICam feature as a camera setting, checked against the camera's own limits
    for it (the node's min and max) before it is written."""

    def get(self: GenICamCamera) -> float:
        return float(getattr(self._nm, node_name).value)

    def put(self: GenICamCamera, value: float) -> None:
        node = getattr(self._nm, node_name)
        node.value = checked_number(field, value, float(node.min), float(node.max),
                                    device=self.device)

    return property(get, put)


class GenICamCamera(MeasurementRegion):
    """Satisfies `drivers.interfaces.Camera` (mono, 12-bit counts in uint16 frames)."""

    def __init__(
        self,
        cti_file: str,
        *,
        serial: str | None = None,
        frame_timeout_s: float = 2.0,
        device: str = "camera",
    ) -> None:
        self.device = device
        self._frame_timeout_s = frame_timeout_s
        self._h = _harvester_class()()
        try:
            self._h.add_file(cti_file)
            self._h.update()
            if not self._h.device_info_list:
                raise DeviceError(f"no GenICam device found through {cti_file}", device=device)
            key: dict[str, str] | int = (
                {"serial_number": serial} if serial is not None else 0
            )
            self._ia = self._h.create(key)
            nm = self._ia.remote_device.node_map
            nm.PixelFormat.value = "Mono12"
            nm.TriggerMode.value = "On"
            nm.TriggerSource.value = "Software"
            self.width = int(nm.Width.value)
            self.height = int(nm.Height.value)
            self._roi = (0, 0, self.width, self.height)
            self._ia.start()
        except BaseException:
            self._h.reset()
            raise

    @property
    def _nm(self) -> Any:
        return self._ia.remote_device.node_map

    # --- Camera interface ----------------------------------------------------------------

    exposure_us = _feature("ExposureTime", "exposure_us")
    gain_db = _feature("Gain", "gain_db")

    def identify(self) -> str:
        nm = self._nm
        return f"{nm.DeviceVendorName.value} {nm.DeviceModelName.value}"

    def capture(self) -> npt.NDArray[np.uint16]:
        self._nm.TriggerSoftware.execute()
        try:
            buffer = self._ia.fetch(timeout=self._frame_timeout_s)
        except Exception as exc:
            # genicam's TimeoutException lives in a package we do not import at module level.
            if "timeout" in type(exc).__name__.lower():
                raise DeviceTimeout(
                    f"no frame within {self._frame_timeout_s:g} s", device=self.device
                ) from exc
            raise DeviceError(f"frame fetch failed: {exc}", device=self.device) from exc
        with buffer:
            comp = buffer.payload.components[0]
            frame = np.array(comp.data, dtype=np.uint16, copy=True)
            frame = frame.reshape(comp.height, comp.width)
        if frame.size and int(frame.max()) > MAX_COUNT_12BIT:
            raise DeviceError(
                "frame holds counts above 12 bits: pixel format is not Mono12", device=self.device
            )
        return frame

    def close(self) -> None:
        try:
            self._ia.stop()
            self._ia.destroy()
        finally:
            self._h.reset()
