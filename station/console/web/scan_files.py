"""Which files of a scan the web console may serve: those of its delivered bag, which must lie
in the watch folder, resolved inside it (:mod:`station.console.web.safe_paths`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from station.console.web.safe_paths import OutsideError, inside, valid_scan_id
from station.daemon.job_queue import JobQueue

PREVIEWS = ("input", "restored", "before_after", "illumination_edges", "bleed_restored",
            "shading", "mesh", "conformal_grid")
# the files of a bag a request may name, and where they are in it
SCAN_FILES = {"mesh.ply": "data/mesh.ply", "report.json": "data/report.json",
              **{f"{p}.png": f"data/previews/{p}.png" for p in PREVIEWS}}


def find_scan(shown: list[dict[str, Any]], queue_file: Path, scan_id: str
              ) -> dict[str, Any] | None:
    """The `jobs` entry of ``scan_id`` (which must have the form of a scan id): among the
    scans the page lists, else in the queue itself (an older one)."""
    if not valid_scan_id(scan_id):
        return None
    found = next((s for s in shown if s["scan_id"] == scan_id), None)
    if found is None and queue_file.exists():
        with JobQueue(queue_file) as queue:
            scan = queue.get(scan_id)
        found = None if scan is None else scan.as_json()
    return found


def bag_of(watch_folder: Path, scan: dict[str, Any]) -> Path | None:
    """The scan's bag folder, which must be inside the watch folder."""
    if not scan.get("bag"):
        return None
    try:
        return inside(watch_folder, Path(scan["bag"]).name)
    except OutsideError:
        return None


def scan_file(watch_folder: Path, scan: dict[str, Any] | None, relative: str) -> Path | None:
    """``relative`` inside the bag of ``scan``, when all of it exists inside the bag."""
    bag = None if scan is None else bag_of(watch_folder, scan)
    if bag is None:
        return None
    try:
        return inside(bag, relative)
    except OutsideError:
        return None


def has_file(bag: Path, relative: str) -> bool:
    try:
        return inside(bag, relative).is_file()
    except OutsideError:
        return False
