"""A thread the web console runs beside its server for as long as it serves."""

from __future__ import annotations

import threading


class BackgroundLoop:
    """Runs ``_run`` in a daemon thread from ``start`` until ``stop``, which sets ``_stop``
    (the loop's signal to end) and waits for it."""

    name = "console-background"

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        raise NotImplementedError
