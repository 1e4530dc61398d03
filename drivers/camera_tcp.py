"""Client of the camera twin's TCP frame protocol (`sim/camera_server.py` documents it).

Lets a service in another process use the camera of a `gonio twins` rig as a `Camera`:
`TCPCamera("tcp://127.0.0.1:PORT")`. Settings are sent on assignment (the twin validates and
answers OutOfRange with the field and range); `capture()` returns the uint16 12-bit frame.
"""

from __future__ import annotations

import json
import socket
import threading
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import numpy.typing as npt

from drivers.errors import (
    DeviceReplyError,
    DeviceTimeout,
    DeviceUnreachable,
    OutOfRange,
    ProtocolError,
)

MAX_FRAME_BYTES = 64 * 1024 * 1024


def _twin_setting(name: str) -> property:
    """A number the twin holds: read from its last settings reply, set by a request (whose
    reply is the new settings, or the twin's out-of-range error)."""

    def get(self: TCPCamera) -> float:
        return float(self._settings[name])

    def put(self: TCPCamera, value: float) -> None:
        self._settings = self._request({"op": "set", name: float(value)})[0]

    return property(get, put)


class TCPCamera:
    def __init__(self, url: str, *, timeout: float = 10.0, device: str = "camera") -> None:
        parts = urlsplit(url)
        if parts.scheme != "tcp" or not parts.hostname or parts.port is None:
            raise ValueError(f"url={url!r} must look like tcp://host:port")
        if not timeout > 0:
            raise ValueError(f"timeout={timeout!r} must be > 0")
        self.url = url
        self.device = device
        self._lock = threading.Lock()
        try:
            self._sock = socket.create_connection((parts.hostname, parts.port), timeout=timeout)
        except OSError as exc:
            raise DeviceUnreachable(f"cannot connect to {url}: {exc}", device=device) from exc
        self._file = self._sock.makefile("rb")
        self._settings = self._request({"op": "get"})[0]

    def _request(self, req: dict[str, Any]) -> tuple[dict[str, Any], bytes]:
        with self._lock:
            try:
                self._sock.sendall(json.dumps(req).encode() + b"\n")
                line = self._file.readline(65536)
                if not line:  # end of stream: the other side closed the connection
                    raise DeviceUnreachable(f"{self.url} closed the connection",
                                            device=self.device)
                if not line.endswith(b"\n"):
                    raise DeviceTimeout("connection closed mid-reply", device=self.device)
                head = json.loads(line)
                payload = b""
                if head.get("ok") and "nbytes" in head:
                    n = int(head["nbytes"])
                    if not 0 <= n <= MAX_FRAME_BYTES:
                        raise ProtocolError(f"frame of {n} bytes", device=self.device)
                    payload = self._file.read(n)
                    if len(payload) != n:
                        raise DeviceTimeout("frame cut short", device=self.device)
            except TimeoutError as exc:
                raise DeviceTimeout(f"no reply to {req.get('op')}", device=self.device) from exc
            except OSError as exc:  # reset, refused, broken pipe: the connection is gone
                raise DeviceUnreachable(f"connection error: {exc}",
                                        device=self.device) from exc
            except json.JSONDecodeError as exc:
                raise ProtocolError(f"reply is not JSON: {exc}", device=self.device) from exc
        if not head.get("ok"):
            kind = head.get("kind")
            if kind == "out_of_range":
                raise OutOfRange(
                    str(head.get("field")), head.get("value"), head.get("low"), head.get("high"),
                    device=self.device,
                )
            if kind == "timeout":
                raise DeviceTimeout(str(head.get("error")), device=self.device)
            raise DeviceReplyError(str(head.get("error")), device=self.device, code=kind)
        return head, payload

    # --- Camera interface ------------------------------------------------------------------
    exposure_us = _twin_setting("exposure_us")
    gain_db = _twin_setting("gain_db")

    @property
    def roi(self) -> tuple[int, int, int, int]:
        x, y, w, h = (int(v) for v in self._settings["roi"])
        return x, y, w, h

    @roi.setter
    def roi(self, value: tuple[int, int, int, int]) -> None:
        self._settings = self._request({"op": "set", "roi": [int(v) for v in value]})[0]

    def identify(self) -> str:
        return str(self._request({"op": "identify"})[0]["identity"])

    def capture(self) -> npt.NDArray[np.uint16]:
        head, payload = self._request({"op": "capture"})
        w, h = int(head["width"]), int(head["height"])
        if head.get("dtype") != "<u2" or len(payload) != 2 * w * h:
            raise ProtocolError(f"frame header {head} does not match its bytes", device=self.device)
        return np.frombuffer(payload, dtype="<u2").reshape(h, w).astype(np.uint16)

    def close(self) -> None:
        with self._lock:
            try:
                self._file.close()
                self._sock.close()
            except OSError:
                pass
