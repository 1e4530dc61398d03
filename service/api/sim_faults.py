"""`GET|PUT /api/v1/sim/faults`: fault rates of the simulated rig's twins, live.

For a lab's own CI: run its scripts against `gonio serve` with faults on (see
`examples/ci/`). `PUT` (admin) sets the whole table — twins and kinds not given go to 0 —
and answers like `GET`: the rates, and how many faults of each kind each twin injected.
409 on a hardware rig; 422 for an unknown twin or kind, or a rate outside [0, 1].
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field

from service.api.deps import Admin, RuntimeDep, ServicesDep, Viewer
from service.rig_config import FaultRates, FaultTwin
from service.sim_faults import fault_table, set_rates

router = APIRouter(prefix="/api/v1/sim", tags=["simulated rig"])


class FaultTableIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    rates: dict[FaultTwin, FaultRates] = Field(
        default_factory=dict,
        description="Rates per twin (lctf, analyzer, stages, camera) and kind (drop, corrupt, "
        "error, alarm, stall, frame_timeout), each 0…1; omitted ones are 0",
    )


class FaultTableOut(BaseModel):
    seed: int = Field(description="Seed of the twins' fault streams")
    rates: dict[str, dict[str, float]] = Field(description="Rate per twin and kind")
    injected: dict[str, dict[str, int]] = Field(description="Faults injected per twin and kind")


@router.get("/faults", response_model=FaultTableOut)
async def get_faults(who: Viewer, rt: RuntimeDep) -> Any:
    """The twins' fault rates and injected counts; 409 on hardware."""
    return fault_table(rt.rig)


@router.put("/faults", response_model=FaultTableOut)
async def put_faults(who: Admin, body: FaultTableIn, rt: RuntimeDep, services: ServicesDep
                     ) -> Any:
    """Set every twin's fault rates at once (admin); 409 on hardware."""
    fault_table(rt.rig)  # NotSimulated (409) before anything is recorded
    await services.audit.record(who, "sim.faults",
                                {t: r.model_dump() for t, r in body.rates.items()})
    return set_rates(rt.rig, body.rates)
