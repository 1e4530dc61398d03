"""AravisCamera against Aravis's own software GigE Vision camera (`arv-fake-gv-camera-0.8`, a
separate process on loopback): real GVCP/GVSP, a device our twin code has no part in.

The fake camera's documented behaviour (Aravis 0.8.26 `src/arv-fake-camera.xml`,
`arvfakecamera.c`): a 2048 × 2048 sensor, ExposureTimeAbs 10 µs…10 s, GainRaw 0…10, Mono8 and
Mono16 (no Mono12), and a diagonal-ramp test image whose Mono16 values span the full 16 bits.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator

import numpy as np
import pytest

from drivers import aravis_lib
from drivers.aravis_camera import AravisCamera
from drivers.aravis_lib import AravisUnavailable
from drivers.errors import DeviceError, DeviceTimeout, OutOfRange
from drivers.interfaces import Camera
from drivers.retry import with_retries
from tests.xdist_groups import GVCP_PORT

# The fake camera serves on loopback's GVCP port.
pytestmark = [GVCP_PORT, pytest.mark.usefixtures("gvcp_port")]

FAKE = "arv-fake-gv-camera-0.8"
SERIAL = "DRVTEST1"
DEVICE_ID = f"Aravis-Fake-{SERIAL}"


def _require_aravis() -> None:
    if shutil.which(FAKE) is None:
        pytest.fail(f"{FAKE} is not installed: `make system-deps` (apt-get install "
                    f"{aravis_lib.DEBIAN_PACKAGES})")


def grab(camera: AravisCamera) -> np.ndarray:
    """A capture with the service's retry of transient faults (GVSP is UDP: on a loaded
    machine a frame can lose packets, and the driver raises ProtocolError)."""
    return with_retries(camera.capture, attempts=3, what="capture")


def _open(device_id: str, deadline_s: float = 20.0, **kw: object) -> AravisCamera:
    """The fake camera takes a moment to listen after its process starts."""
    deadline = time.monotonic() + deadline_s
    while True:
        try:
            return AravisCamera(device_id, **kw)  # type: ignore[arg-type]
        except DeviceTimeout:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def _start_fake() -> subprocess.Popen[bytes]:
    _require_aravis()
    proc = subprocess.Popen([FAKE, "-i", "127.0.0.1", "-s", SERIAL],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return proc


def _stop_fake(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGCONT)
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()


@pytest.fixture(scope="module", autouse=True)
def _first_open(gvcp_port: None) -> None:
    """Open and close one fake camera before the tests, a fresh fake per try. In a pytest-
    xdist worker the module's first fake sometimes answered none of its first client's
    memory reads (GVCP read_memory timeouts for over a minute; the next fake, in the same
    process, opened at once; never seen outside xdist). What the tests assert is unchanged:
    each still opens its own fake."""
    for attempt in range(3):
        proc = _start_fake()
        try:
            _open(DEVICE_ID, deadline_s=15.0).close()
            return
        except DeviceTimeout:
            if attempt == 2:
                raise
        finally:
            _stop_fake(proc)


@pytest.fixture
def fake_process() -> Iterator[subprocess.Popen[bytes]]:
    proc = _start_fake()
    try:
        yield proc
    finally:
        _stop_fake(proc)


@pytest.fixture
def camera(fake_process: subprocess.Popen[bytes]) -> Iterator[AravisCamera]:
    cam = _open(DEVICE_ID, region=(0, 0, 64, 48), frame_timeout_s=1.0)
    try:
        yield cam
    finally:
        cam.close()


def test_settings_region_and_the_12_bit_check(camera: AravisCamera) -> None:
    assert isinstance(camera, Camera)
    assert "Aravis" in camera.identify() and SERIAL in camera.identify()
    assert camera.sensor_size == (2048, 2048)
    assert camera.pixel_format == "Mono16"  # the fake has no Mono12
    assert camera.region == (0, 0, 64, 48) and camera.roi == (0, 0, 64, 48)
    assert camera.exposure_range_us == (10.0, 10_000_000.0)
    assert camera.gain_range_db == (0.0, 10.0)

    camera.exposure_us = 2500.0
    assert camera.exposure_us == pytest.approx(2500.0)
    camera.gain_db = 3
    assert camera.gain_db == pytest.approx(3.0)
    # Out of range: a typed error naming the field, and nothing written to the camera.
    with pytest.raises(OutOfRange) as exc:
        camera.exposure_us = 5.0
    assert exc.value.field == "exposure_us" and exc.value.low == 10.0
    assert camera.exposure_us == pytest.approx(2500.0)
    with pytest.raises(OutOfRange):
        camera.gain_db = 11.0
    with pytest.raises(OutOfRange):
        camera.roi = (60, 0, 8, 8)  # past the 64-pixel-wide frame
    camera.roi = (8, 4, 16, 16)
    assert camera.roi == (8, 4, 16, 16)

    # Aravis's Mono16 test ramp uses the full 16 bits: not 12-bit data, and said so.
    with pytest.raises(DeviceError, match="above 12 bits"):
        grab(camera)


def test_frames_arrive_with_the_region_shape(fake_process: subprocess.Popen[bytes]) -> None:
    cam = _open(DEVICE_ID, region=(0, 0, 40, 24), frame_timeout_s=1.0)
    try:
        # GainRaw 0 and 10 µs: the ramp's scale 1 + gain + log10(t/10 ms) is ≤ 0, a black frame
        # that passes the 12-bit check (arvfakecamera.c, arv_fake_camera_diagonal_ramp).
        cam.gain_db = 0
        cam.exposure_us = 10.0
        frame = grab(cam)
        assert frame.shape == (24, 40) and frame.dtype == np.uint16
        assert int(frame.max()) == 0
        # On loopback the stream receives on a UDP socket, not Aravis's packet socket (whose
        # unfiltered first moments can swallow the frames that follow: docs/twins.md).
        lib = aravis_lib.load().lib
        options = lib.arv_gv_device_get_stream_options(lib.arv_camera_get_device(cam._camera))
        assert options & aravis_lib.GV_STREAM_OPTION_PACKET_SOCKET_DISABLED
    finally:
        cam.close()


def test_a_bad_region_fails_before_acquisition(fake_process: subprocess.Popen[bytes]) -> None:
    with pytest.raises(OutOfRange) as exc:
        _open(DEVICE_ID, region=(2040, 0, 16, 16))
    assert exc.value.field == "region"


def test_a_silent_camera_gives_device_timeout_then_recovers(
    camera: AravisCamera, fake_process: subprocess.Popen[bytes]
) -> None:
    camera.exposure_us = 10.0
    camera.gain_db = 0
    assert grab(camera).shape == (48, 64)
    os.kill(fake_process.pid, signal.SIGSTOP)  # the camera stops answering
    try:
        started = time.monotonic()
        with pytest.raises(DeviceTimeout):
            camera.capture()
        assert time.monotonic() - started < 30
    finally:
        os.kill(fake_process.pid, signal.SIGCONT)
    # Back: at most a couple of transient (retryable) errors while the late trigger's frame
    # and the stream settle, then frames again.
    assert grab(camera).shape == (48, 64)


def test_no_such_camera_is_a_device_timeout() -> None:
    _require_aravis()
    with pytest.raises(DeviceTimeout, match="No-Such-Camera"):
        AravisCamera("No-Such-Camera")


def test_without_libaravis_a_clear_typed_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(aravis_lib, "_loaded", None)
    monkeypatch.setattr(aravis_lib, "LIBRARY", "libaravis-does-not-exist.so.0")
    with pytest.raises(AravisUnavailable, match=r"gir1\.2-aravis-0\.8"):
        AravisCamera()
