"""API key management (admin): create (the key is returned once), list, revoke."""

from __future__ import annotations

import asyncio
from typing import Any, Literal

from fastapi import APIRouter
from pydantic import BaseModel, Field

from service.access import keys
from service.api.deps import Admin, ServicesDep
from service.api.ids import KeyId

router = APIRouter(prefix="/api/v1/keys", tags=["access"])


class KeyCreate(BaseModel):
    name: str = Field(min_length=1, max_length=200, description="Unique name, e.g. a person")
    role: Literal["viewer", "operator", "admin"] = Field(
        description="viewer: reads; operator: moves and scans; admin: also key management"
    )


class KeyRecord(BaseModel):
    id: int
    name: str
    role: str
    prefix: str = Field(description="The key's first characters, to tell keys apart")
    created_by: str
    created_at: str
    revoked: bool
    revoked_at: str | None = None


class NewKey(KeyRecord):
    key: str = Field(description="The API key. Shown this once; only its hash is stored")


@router.post("", response_model=NewKey, status_code=201)
async def create(services: ServicesDep, body: KeyCreate, who: Admin) -> Any:
    """409 for a name already taken."""

    def make() -> tuple[str, keys.KeyInfo]:
        with services.db.sessions() as session:
            return keys.create_key(session, body.name, body.role, created_by=who.name)

    key, info = await asyncio.to_thread(make)
    await services.audit.record_done(who, "key.create", {"name": info.name, "role": info.role})
    return {**info.as_dict(), "key": key}


@router.get("", response_model=list[KeyRecord])
async def list_all(services: ServicesDep, who: Admin) -> Any:
    def read() -> list[keys.KeyInfo]:
        with services.db.sessions() as session:
            return keys.list_keys(session)

    return [info.as_dict() for info in await asyncio.to_thread(read)]


@router.post("/{key_id}/revoke", response_model=KeyRecord)
async def revoke(services: ServicesDep, key_id: KeyId, who: Admin) -> Any:
    """Revoke a key at once (it stays listed, marked revoked); 404 for an unknown key."""

    def drop() -> keys.KeyInfo:
        with services.db.sessions() as session:
            return keys.revoke_key(session, key_id)

    info = await asyncio.to_thread(drop)
    services.keys.forget_all()
    await services.audit.record_done(who, "key.revoke", {"name": info.name, "id": info.id})
    return info.as_dict()
