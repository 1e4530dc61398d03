"""ctypes binding to Aravis 0.8 (`libaravis-0.8.so.0`): the calls our camera driver and the
GigE Vision camera twin make, with their C signatures.

Why ctypes and not PyGObject: PyGObject has no wheel on the registry here (it needs a C build
against `libgirepository1.0-dev`), and through PyGObject the fake camera's fill-pattern
callback is accepted but never called; through ctypes it is. Signatures are those of the
Aravis 0.8.26 headers (`src/arvcamera.h`, `arvstream.h`, `arvbuffer.h`, `arvfakecamera.h`,
`arvgvfakecamera.h` in github.com/AravisProject/aravis, tag 0.8.26) — Debian 12's version.

`load()` opens the libraries once; without them it raises `AravisUnavailable`, naming the
Debian packages that provide them.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import threading
from ctypes import POINTER, c_char_p, c_double, c_int, c_size_t, c_uint32, c_uint64, c_void_p
from typing import Any

from drivers.errors import DeviceError, DeviceTimeout, ProtocolError

LIBRARY = "libaravis-0.8.so.0"
DEBIAN_PACKAGES = "gir1.2-aravis-0.8 aravis-tools"  # libaravis-0.8-0 comes with either

# ArvBufferStatus (arvbuffer.h)
BUFFER_STATUS = {
    -1: "unknown", 0: "success", 1: "cleared", 2: "timeout", 3: "missing packets",
    4: "wrong packet id", 5: "size mismatch", 6: "filling", 7: "aborted",
}
BUFFER_SUCCESS = 0
ACQUISITION_MODE_CONTINUOUS = 1  # ArvAcquisitionMode (arvcameratypes / arvenums)
GV_STREAM_OPTION_PACKET_SOCKET_DISABLED = 1 << 0  # ArvGvStreamOption (arvgvstream.h)

# ArvDeviceError codes (arvdevice.h) that mean the wire, not the request, failed
DEVICE_ERROR_DOMAIN = b"arv-device-error-quark"
DEVICE_ERROR_TIMEOUTS = {2: "not connected", 4: "transfer error", 5: "timeout"}
DEVICE_ERROR_PROTOCOL = 3

# PFNC pixel format codes (GenICam Pixel Format Naming Convention; arvpixelformat.h)
PIXEL_MONO8 = 0x01080001
PIXEL_MONO12 = 0x01100005
PIXEL_MONO16 = 0x01100007

# ArvFakeCameraFillPattern: (ArvBuffer *, void *user_data, guint32 exposure_us, guint32 gain,
# ArvPixelFormat)
FILL_PATTERN = ctypes.CFUNCTYPE(None, c_void_p, c_void_p, c_uint32, c_uint32, c_uint32)


class AravisUnavailable(DeviceError):
    """libaravis-0.8 is not installed (Debian: `apt-get install gir1.2-aravis-0.8 aravis-tools`)."""


class GError(ctypes.Structure):
    _fields_ = [("domain", c_uint32), ("code", c_int), ("message", c_char_p)]


GErrorP = POINTER(GError)

_SIGNATURES: dict[str, tuple[Any, list[Any]]] = {
    # discovery
    "arv_update_device_list": (None, []),
    "arv_get_n_devices": (ctypes.c_uint, []),
    "arv_get_device_id": (c_char_p, [ctypes.c_uint]),
    "arv_get_device_address": (c_char_p, [ctypes.c_uint]),
    "arv_shutdown": (None, []),
    # ArvCamera
    "arv_camera_new": (c_void_p, [c_char_p, POINTER(GErrorP)]),
    "arv_camera_get_vendor_name": (c_char_p, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_model_name": (c_char_p, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_device_serial_number": (c_char_p, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_device_id": (c_char_p, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_sensor_size": (None, [c_void_p, POINTER(c_int), POINTER(c_int),
                                          POINTER(GErrorP)]),
    "arv_camera_set_region": (None, [c_void_p, c_int, c_int, c_int, c_int, POINTER(GErrorP)]),
    "arv_camera_get_region": (None, [c_void_p, POINTER(c_int), POINTER(c_int), POINTER(c_int),
                                     POINTER(c_int), POINTER(GErrorP)]),
    "arv_camera_set_pixel_format_from_string": (None, [c_void_p, c_char_p, POINTER(GErrorP)]),
    "arv_camera_get_pixel_format": (c_uint32, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_set_exposure_time": (None, [c_void_p, c_double, POINTER(GErrorP)]),
    "arv_camera_get_exposure_time": (c_double, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_exposure_time_bounds": (None, [c_void_p, POINTER(c_double),
                                                   POINTER(c_double), POINTER(GErrorP)]),
    "arv_camera_set_gain": (None, [c_void_p, c_double, POINTER(GErrorP)]),
    "arv_camera_get_gain": (c_double, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_gain_bounds": (None, [c_void_p, POINTER(c_double), POINTER(c_double),
                                          POINTER(GErrorP)]),
    "arv_camera_set_acquisition_mode": (None, [c_void_p, c_int, POINTER(GErrorP)]),
    "arv_camera_set_trigger": (None, [c_void_p, c_char_p, POINTER(GErrorP)]),
    "arv_camera_software_trigger": (None, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_get_payload": (c_uint32, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_is_gv_device": (c_int, [c_void_p]),
    "arv_camera_get_device": (c_void_p, [c_void_p]),
    "arv_gv_device_get_stream_options": (c_int, [c_void_p]),
    "arv_gv_device_set_stream_options": (None, [c_void_p, c_int]),
    "arv_gv_device_get_device_address": (c_void_p, [c_void_p]),  # GSocketAddress, not ours
    # GIO (a dependency of libaravis, so found through its handle)
    "g_inet_socket_address_get_address": (c_void_p, [c_void_p]),
    "g_inet_address_get_is_loopback": (c_int, [c_void_p]),
    "arv_camera_create_stream": (c_void_p, [c_void_p, c_void_p, c_void_p, POINTER(GErrorP)]),
    "arv_camera_start_acquisition": (None, [c_void_p, POINTER(GErrorP)]),
    "arv_camera_stop_acquisition": (None, [c_void_p, POINTER(GErrorP)]),
    # ArvStream, ArvBuffer
    "arv_stream_push_buffer": (None, [c_void_p, c_void_p]),
    "arv_stream_try_pop_buffer": (c_void_p, [c_void_p]),
    "arv_stream_timeout_pop_buffer": (c_void_p, [c_void_p, c_uint64]),
    "arv_buffer_new": (c_void_p, [c_size_t, c_void_p]),
    "arv_buffer_get_status": (c_int, [c_void_p]),
    "arv_buffer_get_data": (c_void_p, [c_void_p, POINTER(c_size_t)]),
    "arv_buffer_get_image_data": (c_void_p, [c_void_p, POINTER(c_size_t)]),
    "arv_buffer_get_image_region": (None, [c_void_p, POINTER(c_int), POINTER(c_int),
                                           POINTER(c_int), POINTER(c_int)]),
    "arv_buffer_get_image_pixel_format": (c_uint32, [c_void_p]),
    # the software GigE Vision camera (arvgvfakecamera.h, arvfakecamera.h)
    "arv_gv_fake_camera_new_full": (c_void_p, [c_char_p, c_char_p, c_char_p]),
    "arv_gv_fake_camera_get_fake_camera": (c_void_p, [c_void_p]),
    "arv_gv_fake_camera_is_running": (c_int, [c_void_p]),
    "arv_fake_camera_set_fill_pattern": (None, [c_void_p, FILL_PATTERN, c_void_p]),
    "arv_fake_camera_set_trigger_frequency": (None, [c_void_p, c_double]),
    "arv_fake_camera_write_register": (c_int, [c_void_p, c_uint32, c_uint32]),
    "arv_fake_camera_read_register": (c_int, [c_void_p, c_uint32, POINTER(c_uint32)]),
}

_GLIB_SIGNATURES: dict[str, tuple[Any, list[Any]]] = {
    "g_error_free": (None, [GErrorP]),
    "g_object_unref": (None, [c_void_p]),
    "g_quark_to_string": (c_char_p, [c_uint32]),
}


class Aravis:
    """The loaded libraries: `lib.<arv function>` and `glib.<g_ function>` with signatures."""

    def __init__(self, lib: ctypes.CDLL, glib: ctypes.CDLL) -> None:
        self.lib = lib
        self.glib = glib

    def call(self, name: str, *args: Any, device: str = "camera") -> Any:
        """Call an Aravis function whose last argument is `GError **`. A set error raises
        DeviceTimeout when the camera did not answer (ArvDeviceError timeout, transfer error,
        not connected), ProtocolError for a GVCP/U3VCP protocol error, else DeviceError; each
        with Aravis's message."""
        err = GErrorP()
        result = getattr(self.lib, name)(*args, ctypes.byref(err))
        if err:
            message = (err.contents.message or b"").decode(errors="replace")
            code = err.contents.code
            domain = self.glib.g_quark_to_string(err.contents.domain) or b""
            self.glib.g_error_free(err)
            text = f"{name}: {message} (code {code})"
            if domain == DEVICE_ERROR_DOMAIN and code in DEVICE_ERROR_TIMEOUTS:
                raise DeviceTimeout(text, device=device)
            if domain == DEVICE_ERROR_DOMAIN and code == DEVICE_ERROR_PROTOCOL:
                raise ProtocolError(text, device=device)
            raise DeviceError(text, device=device)
        return result

    def unref(self, obj: int | None) -> None:
        if obj:
            self.glib.g_object_unref(obj)


_loaded: Aravis | None = None
_load_lock = threading.Lock()


def load() -> Aravis:
    """Open libaravis-0.8 and GLib once; AravisUnavailable when they are not installed."""
    global _loaded
    with _load_lock:
        if _loaded is not None:
            return _loaded
        try:
            lib = ctypes.CDLL(LIBRARY)
            glib = ctypes.CDLL(ctypes.util.find_library("gobject-2.0") or "libgobject-2.0.so.0")
        except OSError as exc:
            raise AravisUnavailable(
                f"cannot load {LIBRARY} ({exc}); install Debian's {DEBIAN_PACKAGES}",
                device="camera",
            ) from exc
        for table, target in ((_SIGNATURES, lib), (_GLIB_SIGNATURES, glib)):
            for name, (restype, argtypes) in table.items():
                fn = getattr(target, name)
                fn.restype = restype
                fn.argtypes = argtypes
        _loaded = Aravis(lib, glib)
        return _loaded


def text(value: bytes | None) -> str:
    return (value or b"").decode(errors="replace")
