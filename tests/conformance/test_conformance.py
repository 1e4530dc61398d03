"""Byte exchanges as the manuals document them, replayed against the twin and the driver.

Each `<device>/*.yaml` lists exchanges in order (format in kurios/manual_examples.yaml). The
twin must answer every `send` with exactly `reply`, in order, on one connection. The driver,
on a scripted port, must write exactly the bytes of each exchange that names a driver call
(after its own connect handshake) and return what the exchange says. A last test sends every
documented command, an unknown one and line noise, and checks that the next identification
is still answered exactly: nothing leaves the stream shifted.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import serial
import yaml

from drivers.ell14 import ELL14Analyzer
from drivers.fw102c import FW102CWheel
from drivers.kurios import KuriosLCTF
from sim.clock import SimClock
from sim.ell14_twin import ELL14Twin
from sim.fw102c_twin import FW102CTwin
from sim.kurios_twin import KuriosTwin
from sim.serial_twin import SerialTwin
from tests.drivers.scripted_port import ScriptedPort

HERE = Path(__file__).parent
T = 0.2


@dataclass(frozen=True)
class Wire:
    twin: Callable[..., SerialTwin]
    driver: Callable[[Any], Any]
    baudrate: int
    end: bytes  # what ends every reply


WIRES = {
    "kurios": Wire(
        lambda clock, **kw: KuriosTwin(clock, **kw),
        lambda port: KuriosLCTF(port, timeout=T, settle_s=0.0, poll_s=0.0),
        115200,
        b">",
    ),
    "fw102c": Wire(
        lambda clock, **kw: FW102CTwin(clock, **kw),
        lambda port: FW102CWheel(port, timeout=T, move_timeout=T),
        115200,
        b">",
    ),
    "ell14": Wire(
        lambda clock, **kw: ELL14Twin(clock, **kw),
        lambda port: ELL14Analyzer(port, timeout=T, move_timeout=T),
        9600,
        b"\r\n",
    ),
}


@dataclass(frozen=True)
class Exchange:
    send: bytes
    reply: bytes
    source: str
    connect: bool
    driver: dict[str, Any] | None


@dataclass(frozen=True)
class Script:
    path: Path
    device: str
    twin_options: dict[str, Any]
    exchanges: list[Exchange]

    @property
    def wire(self) -> Wire:
        return WIRES[self.device]


def _load(path: Path) -> Script:
    doc = yaml.safe_load(path.read_text())
    exchanges = [
        Exchange(
            send=e["send"].encode("latin-1"),
            reply=e["reply"].encode("latin-1"),
            source=e["source"],
            connect=bool(e.get("connect", False)),
            driver=e.get("driver"),
        )
        for e in doc["exchanges"]
    ]
    return Script(path, doc["device"], doc.get("twin") or {}, exchanges)


SCRIPTS = [_load(p) for p in sorted(HERE.glob("*/*.yaml"))]


def _id(script: Script) -> str:
    return f"{script.device}/{script.path.stem}"


@pytest.fixture(params=SCRIPTS, ids=_id)
def script(request: pytest.FixtureRequest) -> Script:
    return request.param  # type: ignore[no-any-return]


@pytest.fixture
def client(script: Script) -> Iterator[serial.Serial]:
    with (
        script.wire.twin(SimClock(), **script.twin_options) as tw,
        serial.serial_for_url(tw.port, baudrate=script.wire.baudrate, timeout=1) as s,
    ):
        yield s


def test_every_device_has_examples() -> None:
    assert {s.device for s in SCRIPTS} == set(WIRES)
    for s in SCRIPTS:
        assert all(e.source for e in s.exchanges), f"{s.path}: every exchange cites a source"


def test_twin_answers_every_exchange(script: Script, client: serial.Serial) -> None:
    for e in script.exchanges:
        client.write(e.send)
        assert client.read_until(script.wire.end) == e.reply, f"{e.send!r} ({e.source})"
    client.timeout = 0.1
    assert client.read(64) == b""  # nothing more than the documented replies


def _driver_cases(script: Script) -> Iterator[tuple[dict[str, Any], list[Exchange]]]:
    i = 0
    while i < len(script.exchanges):
        e = script.exchanges[i]
        if e.driver is None:
            i += 1
            continue
        n = int(e.driver.get("exchanges", 1))
        yield e.driver, script.exchanges[i : i + n]
        i += n


def test_driver_sends_the_documented_bytes(script: Script) -> None:
    connect = [(e.send, e.reply) for e in script.exchanges if e.connect]
    cases = list(_driver_cases(script))
    assert cases, f"{script.path}: no exchange names a driver call"
    for call, exchanges in cases:
        port = ScriptedPort(connect + [(e.send, e.reply) for e in exchanges])
        driver = script.wire.driver(port)
        result = getattr(driver, call["call"])(*call.get("args", []))
        if "returns" in call:
            assert result == pytest.approx(call["returns"]), call
        assert port.done, f"{call}: the driver did not make the documented exchanges"


JUNK = {
    "kurios": [b"FOO=1\r", b"\xff\xfe\r", b"WL\r", b"\n"],
    "fw102c": [b"foo\r", b"\xff\xfe\r", b"pos\r", b"\n"],
    "ell14": [b"0zz12345678", b"\xff\xfe~", b"\r\n", b"3gp"],
}
IDENTIFY = {"kurios": 1, "fw102c": 0, "ell14": 0}  # which exchange identifies the device


def _drain(client: serial.Serial, quiet_s: float = 0.1) -> None:
    client.timeout = quiet_s
    while client.read(256):
        pass
    client.timeout = 1


def test_every_documented_command_leaves_the_stream_in_sync(
    script: Script, client: serial.Serial
) -> None:
    ident = script.exchanges[IDENTIFY[script.device]]
    for sent in [e.send for e in script.exchanges] + JUNK[script.device]:
        client.write(sent)
        _drain(client)  # most of what the command or junk brings back
        client.write(ident.send)
        # On a loaded machine the reply to `sent` may come after the drain's quiet window:
        # it may precede the identity, which must then follow whole and unchanged.
        client.timeout = 5
        got = client.read_until(ident.reply)
        assert got.endswith(ident.reply), f"after {sent!r}: {got!r}"
        late = got[: -len(ident.reply)]  # the end of `sent`'s own documented reply, if any
        assert sent in JUNK[script.device] or any(
            e.reply.endswith(late) for e in script.exchanges if e.send == sent
        ), f"after {sent!r}: {late!r} is not the end of its documented reply"
