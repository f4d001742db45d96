"""Service settings (the `server` extra), read from the environment with the prefix GRASPFORCE_ (e.g. GRASPFORCE_MAX_CONTACTS=100)."""

from __future__ import annotations

from functools import lru_cache

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from .limits import RequestLimits

_LIMITS = RequestLimits()


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GRASPFORCE_", extra="ignore")

    max_body_bytes: int = Field(default=2 * 1024 * 1024, gt=0, description="larger bodies get 413 before parsing")
    max_contacts: int = Field(default=_LIMITS.max_contacts, gt=0)
    max_joints: int = Field(default=_LIMITS.max_joints, gt=0)
    max_components: int = Field(default=_LIMITS.max_components, gt=0, description="n: the columns of W")
    max_batch: int = Field(default=64, gt=0, description="items per /v1/batch/optimize request")
    max_scene_bodies: int = Field(default=_LIMITS.max_scene_bodies, gt=0)
    max_scene_geoms: int = Field(default=_LIMITS.max_scene_geoms, gt=0)
    max_asset_bytes: int = Field(default=_LIMITS.max_asset_bytes, gt=0, description="a scene's assets, decoded")
    solver_time_limit: float = Field(default=_LIMITS.solver_time_limit, gt=0,
                                     description="one time budget [s] for all the solves of a request")
    workers: int = Field(default=2, gt=0)
    threads: int = Field(default=4, gt=0, description="thread-pool size per worker for the CPU-bound handlers")
    inline_max_work: int = Field(
        default=2500, ge=0, description="analyze and optimize requests with n x m up to this (a 16-fingertip hand: "
                                        "about 3 ms of work) are answered on the event loop, without the thread-pool "
                                        "hop; larger ones, model hands and quality requests go to the thread pool")
    inline_max_body_bytes: int = Field(default=64 * 1024, ge=0, description="bodies up to this size are validated "
                                                                            "on the event loop")


@lru_cache
def get_settings() -> Settings:
    return Settings()


async def settings_dependency() -> Settings:
    """FastAPI dependency (async: a sync one would cost a thread-pool hop per request); tests override it."""
    return get_settings()
