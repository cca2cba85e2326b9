"""A thread the web console runs beside its server for as long as it serves."""

from __future__ import annotations

import threading
from collections.abc import Callable


class BackgroundLoop:
    """Runs ``body`` in a daemon thread named ``name`` from ``start`` until ``stop``, which
    sets ``_stop`` (the body's signal to end) and waits for it."""

    def __init__(self, name: str, body: Callable[[], None]) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=body, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
