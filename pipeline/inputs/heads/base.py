"""The interface every head source implements; the file format is the core's (`s3dsg.heads`)."""

from __future__ import annotations

from typing import Protocol

from s3dsg.heads import HeadObservation


class HeadSource(Protocol):
    name: str

    def heads(self, frame: int) -> list[HeadObservation]:
        """The frame's head observations (empty when none is in view or the file is missing)."""
        ...
