"""Fault injection for the twins, deterministic from a seed.

Each twin owns one `FaultInjector` built from a `FaultPlan` (probabilities per fault kind) and
asks `injector.should(kind)` at the point where that fault could happen (before sending a
reply, before completing a move, before delivering a frame). Every kind draws from its own
random stream derived from (seed, twin name, kind), so asking about one kind never shifts the
sequence of another: the same seed gives the same faults however a test interleaves checks.

Tests that need one exact fault use `force(kind, n)`: the next `n` checks of that kind say yes
regardless of probability, then the plan's probability applies again.

What each kind means to a twin:

* ``drop``          — the reply is not sent at all (the driver sees a timeout).
* ``corrupt``       — the reply is sent with damaged bytes (`corrupt_bytes`).
* ``error``         — the device answers with its own error reply (Kurios `CMD_…`, ELL14 `GS`
                      code, FW102C `Command error`, a Modbus exception).
* ``alarm``         — a stage raises an alarm (e.g. overload) during a move.
* ``stall``         — a stage stops short of its target and never reports in-position.
* ``frame_timeout`` — the camera delivers no frame.
"""

from __future__ import annotations

import random
import threading
from dataclasses import dataclass, fields
from enum import StrEnum


class FaultKind(StrEnum):
    DROP = "drop"
    CORRUPT = "corrupt"
    ERROR = "error"
    ALARM = "alarm"
    STALL = "stall"
    FRAME_TIMEOUT = "frame_timeout"


@dataclass(frozen=True)
class FaultPlan:
    """Probability (0…1) of each fault kind per opportunity; all zero means a healthy device."""

    seed: int = 0
    drop: float = 0.0
    corrupt: float = 0.0
    error: float = 0.0
    alarm: float = 0.0
    stall: float = 0.0
    frame_timeout: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "seed":
                continue
            p = getattr(self, f.name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{f.name}={p!r} is outside the allowed range [0, 1]")

    def probability(self, kind: FaultKind | str) -> float:
        return float(getattr(self, FaultKind(kind).value))


class FaultInjector:
    """Answers "does this fault happen now?" for one twin; thread-safe."""

    def __init__(self, plan: FaultPlan | None = None, *, name: str = "") -> None:
        self.plan = plan or FaultPlan()
        self.name = name
        self._lock = threading.Lock()
        # String seeds hash with SHA-512 inside `random`, so they are stable across runs
        # (unlike hash(), which is salted per process).
        self._streams = {
            k: random.Random(f"{self.plan.seed}:{name}:{k.value}") for k in FaultKind
        }
        self._probability = {k: self.plan.probability(k) for k in FaultKind}
        self._forced = dict.fromkeys(FaultKind, 0)
        self._corrupt_stream = random.Random(f"{self.plan.seed}:{name}:corrupt-bytes")
        self.injected: dict[FaultKind, int] = dict.fromkeys(FaultKind, 0)
        """How many faults of each kind were injected so far (for test assertions and logs)."""

    def should(self, kind: FaultKind | str) -> bool:
        """True if a fault of `kind` happens at this opportunity (and counts it)."""
        k = FaultKind(kind)
        with self._lock:
            if self._forced[k] > 0:
                self._forced[k] -= 1
                hit = True
            else:
                p = self._probability[k]
                # Always draw, so the stream position depends only on the number of checks.
                hit = self._streams[k].random() < p
            if hit:
                self.injected[k] += 1
            return hit

    def force(self, kind: FaultKind | str, count: int = 1) -> None:
        """Make the next `count` checks of `kind` inject the fault, whatever the probability."""
        if count < 0:
            raise ValueError(f"count={count!r} must be >= 0")
        with self._lock:
            self._forced[FaultKind(kind)] += count

    def set_probability(self, kind: FaultKind | str, p: float) -> None:
        """Change one kind's probability at run time (e.g. a demo turning faults on)."""
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p={p!r} is outside the allowed range [0, 1]")
        with self._lock:
            self._probability[FaultKind(kind)] = p

    def clear(self) -> None:
        """Cancel pending forced faults and set every probability to zero."""
        with self._lock:
            self._forced = dict.fromkeys(FaultKind, 0)
            self._probability = dict.fromkeys(FaultKind, 0.0)

    def rates(self) -> dict[str, float]:
        """The probability of each kind now (as planned, or as set since)."""
        with self._lock:
            return {k.value: p for k, p in self._probability.items()}

    def counts(self) -> dict[str, int]:
        """How many faults of each kind were injected so far."""
        with self._lock:
            return {k.value: n for k, n in self.injected.items()}

    def pending(self, kind: FaultKind | str) -> int:
        with self._lock:
            return self._forced[FaultKind(kind)]

    def corrupt_bytes(self, data: bytes, *, keep_tail: bytes = b"\r\n>") -> bytes:
        """`data` with one byte changed, chosen from the seed; trailing `keep_tail` bytes kept.

        The byte is XORed with a value in 0x80…0xFF, so it always changes and an ASCII byte
        always becomes non-ASCII: the driver can tell the reply is damaged. The terminator
        (any trailing bytes from `keep_tail`) is kept so the line is still delimited — a lost
        terminator looks like a drop, which `drop` covers. Binary protocols (Modbus RTU) pass
        `keep_tail=b""`; their CRC catches the change.
        """
        if not data:
            return data
        with self._lock:
            body = len(data.rstrip(keep_tail)) if keep_tail else len(data)
            i = self._corrupt_stream.randrange(body or len(data))
            flip = 0x80 | self._corrupt_stream.randrange(0x80)
        return data[:i] + bytes([data[i] ^ flip]) + data[i + 1 :]


NO_FAULTS = FaultPlan()
