"""GigE Vision / USB3 Vision camera through Aravis 0.8 (`drivers.aravis_lib`, ctypes).

`AravisCamera(device_id=None)` opens the first camera Aravis finds, or the one named: an Aravis
device id (`arv-tool-0.8` lists them, e.g. `Aravis-Fake-GV01`), or for GigE Vision a host name
or IP address (Aravis then locates the camera by a unicast discovery to that address).

What it sets on the camera, through Aravis's SFNC wrappers (Aravis API reference, ArvCamera):
* pixel format Mono12 (12-bit counts in a 16-bit container), or Mono16 when the camera has no
  Mono12 (Aravis's fake camera offers Mono8/Mono16 only); a frame with counts above 4095 then
  raises DeviceError — the camera is not delivering 12-bit data;
* the sensor readout region (`region=`, default: leave the camera's own) — set once, before
  acquisition starts, because a GigE Vision stream's payload size is fixed at stream start;
* software trigger (`arv_camera_set_trigger("Software")`: TriggerSelector FrameStart,
  TriggerMode On, TriggerSource Software), continuous acquisition, `buffers` stream buffers.
  Each `capture()` drops any frame already waiting, fires TriggerSoftware and waits for that
  frame (the exposure plus `frame_timeout_s`), so a frame is always exposed after the call
  (never while the stages were moving).

`roi` is the measurement region inside the returned frame (like `drivers.genicam`), checked
against the frame size; `exposure_us` and `gain_db` are checked against the bounds the camera
reports before anything is written (OutOfRange). A camera without a dB gain (Aravis then
drives `GainRaw`, device units) reports those units through `gain_db`.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import threading
from ctypes import byref, c_double, c_int, c_size_t, c_void_p

import numpy as np
import numpy.typing as npt

from drivers import aravis_lib
from drivers.aravis_lib import BUFFER_STATUS, BUFFER_SUCCESS
from drivers.errors import DeviceError, DeviceTimeout, OutOfRange, ProtocolError
from drivers.frame_region import MeasurementRegion, checked_region
from drivers.range_check import checked_number

MAX_COUNT_12BIT = 4095
PIXEL_FORMATS = ("Mono12", "Mono16")  # in order of preference
BYTES_PER_PIXEL = 2


def _feature(name: str, field: str, limits: str) -> property:
    """A float camera feature through `arv_camera_get_<name>` / `arv_camera_set_<name>`,
    checked against the camera's own range (the attribute `limits`) before it is written."""

    def get(self: AravisCamera) -> float:
        with self._lock:
            return float(self._call(f"arv_camera_get_{name}"))  # type: ignore[arg-type]

    def put(self: AravisCamera, value: float) -> None:
        checked = checked_number(field, value, *getattr(self, limits), device=self.device)
        with self._lock:
            self._call(f"arv_camera_set_{name}", checked)
            self._settings[field] = checked

    return property(get, put)


class AravisCamera(MeasurementRegion):
    """Satisfies `drivers.interfaces.Camera` (mono, 12-bit counts in uint16 frames)."""

    def __init__(
        self,
        device_id: str | None = None,
        *,
        region: tuple[int, int, int, int] | None = None,
        frame_timeout_s: float = 2.0,
        buffers: int = 4,
        device: str = "camera",
    ) -> None:
        if not (math.isfinite(frame_timeout_s) and frame_timeout_s > 0):
            raise OutOfRange("frame_timeout_s", frame_timeout_s, 0, math.inf, device=device)
        if not 1 <= buffers <= 64:
            raise OutOfRange("buffers", buffers, 1, 64, device=device)
        self.device = device
        self.frame_timeout_s = float(frame_timeout_s)
        self._arv = aravis_lib.load()
        self._lock = threading.Lock()
        self._camera: int | None = None
        self._stream: int | None = None
        self._acquiring = False
        arv = self._arv
        arv.lib.arv_update_device_list()
        wanted = device_id.encode() if device_id else None
        try:
            camera = arv.call("arv_camera_new", wanted, device=device)
        except DeviceError as exc:
            raise DeviceTimeout(f"cannot open camera {device_id or '(first found)'}: {exc}",
                                device=device) from exc
        if not camera:
            raise DeviceTimeout(f"no camera {device_id or ''} found by Aravis".replace("  ", " "),
                                device=device)
        self._camera = camera
        try:
            self._configure(region)
            self._start(buffers)
        except BaseException:
            self.close()
            raise

    # --- setup ------------------------------------------------------------------------------
    def _call(self, name: str, *args: object) -> object:
        return self._arv.call(name, self._camera, *args, device=self.device)

    def _configure(self, region: tuple[int, int, int, int] | None) -> None:
        errors: list[str] = []
        for name in PIXEL_FORMATS:
            try:
                self._call("arv_camera_set_pixel_format_from_string", name.encode())
                self.pixel_format = name
                break
            except DeviceError as exc:
                errors.append(str(exc))
        else:
            # Also what a second client sees: GigE Vision gives one controller write access.
            raise DeviceError(f"cannot set any of the pixel formats {PIXEL_FORMATS}: "
                              + "; ".join(errors), device=self.device)
        sw, sh = c_int(), c_int()
        self._call("arv_camera_get_sensor_size", byref(sw), byref(sh))
        self.sensor_size = (sw.value, sh.value)
        if region is not None:
            x, y, w, h = checked_region("region", region, sw.value, sh.value,
                                        device=self.device)
            self._call("arv_camera_set_region", x, y, w, h)
        x_, y_, w_, h_ = c_int(), c_int(), c_int(), c_int()
        self._call("arv_camera_get_region", byref(x_), byref(y_), byref(w_), byref(h_))
        self.region = (x_.value, y_.value, w_.value, h_.value)
        self.width, self.height = w_.value, h_.value
        self._roi = (0, 0, self.width, self.height)
        lo, hi = c_double(), c_double()
        self._call("arv_camera_get_exposure_time_bounds", byref(lo), byref(hi))
        # The settings as read here or written since (capture's timeout needs the exposure
        # without a register read per frame).
        self._settings = {"exposure_us": float(self._call("arv_camera_get_exposure_time"))}  # type: ignore[arg-type]
        self.exposure_range_us = (lo.value, hi.value)
        self._call("arv_camera_get_gain_bounds", byref(lo), byref(hi))
        self.gain_range_db = (lo.value, hi.value)
        self._call("arv_camera_set_acquisition_mode", aravis_lib.ACQUISITION_MODE_CONTINUOUS)
        self._call("arv_camera_set_trigger", b"Software")

    def _start(self, buffers: int) -> None:
        arv = self._arv
        payload = int(self._call("arv_camera_get_payload"))  # type: ignore[call-overload]
        if payload < self.width * self.height * BYTES_PER_PIXEL:
            raise ProtocolError(f"payload {payload} B is less than a {self.width}×{self.height} "
                                f"16-bit frame", device=self.device)
        on_loopback = self._gige_on_loopback()
        if on_loopback:
            arv.lib.arv_gv_device_set_stream_options(
                arv.lib.arv_camera_get_device(self._camera),
                aravis_lib.GV_STREAM_OPTION_PACKET_SOCKET_DISABLED)
        stream = self._call("arv_camera_create_stream", None, None)
        if not stream:
            raise DeviceError("cannot create the stream", device=self.device)
        self._stream = stream  # type: ignore[assignment]
        if on_loopback:
            # A UDP socket's default receive buffer (rmem_default, ~208 KiB) holds fewer than a
            # 256 × 256 frame's packets on loopback (each costs its skb's truesize): four
            # frames' worth, which the kernel caps at net.core.rmem_max.
            arv.glib.g_object_set(c_void_p(stream), b"socket-buffer-size",
                                  c_int(min(4 * payload, 2**31 - 1)), None)
        for _ in range(buffers):
            arv.lib.arv_stream_push_buffer(self._stream, arv.lib.arv_buffer_new(payload, None))
        self._call("arv_camera_start_acquisition")
        self._acquiring = True

    def _gige_on_loopback(self) -> bool:
        """A GigE Vision camera on this host's loopback (the twins): its stream is received on a
        plain UDP socket, because Aravis's packet socket is filtered only after it is bound and
        a packet caught in between can make every frame read as late (docs/twins.md). A lab's
        camera on its own interface keeps the packet socket."""
        lib = self._arv.lib
        if not lib.arv_camera_is_gv_device(self._camera):
            return False  # USB3 Vision
        address = lib.arv_gv_device_get_device_address(lib.arv_camera_get_device(self._camera))
        inet = lib.g_inet_socket_address_get_address(address) if address else None
        return bool(inet and lib.g_inet_address_get_is_loopback(inet))

    # --- Camera interface ---------------------------------------------------------------------
    exposure_us = _feature("exposure_time", "exposure_us", "exposure_range_us")
    gain_db = _feature("gain", "gain_db", "gain_range_db")

    def identify(self) -> str:
        with self._lock:
            vendor = aravis_lib.text(self._call("arv_camera_get_vendor_name"))  # type: ignore[arg-type]
            model = aravis_lib.text(self._call("arv_camera_get_model_name"))  # type: ignore[arg-type]
            serial = aravis_lib.text(
                self._call("arv_camera_get_device_serial_number")  # type: ignore[arg-type]
            )
        return f"{vendor} {model} {serial} ({self.pixel_format}, {self.width}x{self.height})"

    def capture(self) -> npt.NDArray[np.uint16]:
        with self._lock:
            if not self._acquiring or self._stream is None:
                raise DeviceError("camera is closed", device=self.device)
            lib = self._arv.lib
            while buffer := lib.arv_stream_try_pop_buffer(self._stream):  # stale frames
                lib.arv_stream_push_buffer(self._stream, buffer)
            self._call("arv_camera_software_trigger")
            # The frame comes after the exposure: the timeout counts from its end.
            wait_s = self._settings["exposure_us"] * 1e-6 + self.frame_timeout_s
            buffer = lib.arv_stream_timeout_pop_buffer(self._stream, int(wait_s * 1e6))
            if not buffer:
                raise DeviceTimeout(f"no frame within {wait_s:g} s (exposure + "
                                    f"{self.frame_timeout_s:g} s)", device=self.device)
            try:
                frame = self._frame_of(buffer)
            finally:
                lib.arv_stream_push_buffer(self._stream, buffer)
        if frame.size and int(frame.max()) > MAX_COUNT_12BIT:
            raise DeviceError(f"frame holds counts above 12 bits ({self.pixel_format} is not "
                              "delivering 12-bit data)", device=self.device)
        return frame

    def _frame_of(self, buffer: int) -> npt.NDArray[np.uint16]:
        lib = self._arv.lib
        status = int(lib.arv_buffer_get_status(buffer))
        if status != BUFFER_SUCCESS:
            # Lost or late packets: the frame may be retried (ProtocolError is transient).
            raise ProtocolError(f"incomplete frame: {BUFFER_STATUS.get(status, status)}",
                                device=self.device)
        x, y, w, h = c_int(), c_int(), c_int(), c_int()
        lib.arv_buffer_get_image_region(buffer, byref(x), byref(y), byref(w), byref(h))
        size = c_size_t()
        data = lib.arv_buffer_get_image_data(buffer, byref(size))
        n = w.value * h.value
        if not data or size.value < n * BYTES_PER_PIXEL:
            raise ProtocolError(f"frame of {size.value} B for {w.value}×{h.value} 16-bit pixels",
                                device=self.device)
        raw = ctypes.string_at(data, n * BYTES_PER_PIXEL)
        # GigE Vision/PFNC 16-bit pixels are little-endian on the wire.
        return np.frombuffer(raw, dtype="<u2").reshape(h.value, w.value).astype(np.uint16)

    def close(self) -> None:
        with self._lock:
            arv = self._arv
            if self._acquiring:
                # The camera may be gone; release our side anyway.
                with contextlib.suppress(DeviceError):
                    self._call("arv_camera_stop_acquisition")
                self._acquiring = False
            arv.unref(self._stream)
            self._stream = None
            arv.unref(self._camera)
            self._camera = None
