"""The project's sample clips, addressed by name."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import LibraryDep
from ..models import ErrorBody, SamplePublic

router = APIRouter(prefix="/samples", tags=["samples"])


@router.get("")
def list_samples(library: LibraryDep) -> list[SamplePublic]:
    return [SamplePublic.of(entry) for entry in library.samples()]


@router.get("/{name}", responses={404: {"model": ErrorBody}})
def get_sample(name: str, library: LibraryDep) -> SamplePublic:
    return SamplePublic.of(library.sample(name))
