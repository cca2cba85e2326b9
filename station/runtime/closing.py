"""Context management for the station's long-lived handles (the job queue, request clients,
status monitors): ``with`` closes them on every way out."""

from __future__ import annotations

from typing import Self


class ClosedOnExit:
    """A mixin: ``with handle:`` returns the handle and calls its ``close()`` at the end."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
