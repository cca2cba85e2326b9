"""End-to-end `station process` on a 3072x2048 bundle with a ~300k-point cloud, by stage.

The command runs in a child process, so its wall time includes start-up and TIFF writing and its
peak resident memory is the child's own.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.scene_bundles import make_bundle

TITLE = "End to end: station process, 3072x2048 still, ~300k-point cloud"
DESCRIPTION = """\
`station process` on the simulated folded map (`map-folds`) with a 3072x2048 still and a cloud
of about 300,000 points (0.43 mm spacing), run as a command of its own: the seconds of each
stage (from `report.json`) and their sum, the command's wall time including Python's start-up,
reading the bundle and writing the TIFF, and the command's peak resident memory (GB).
Targets: 5 s wall time and 3 GB."""
SCENE = "map-folds"
CLOUD_SPACING_MM = 0.43  # 280 x 200 mm page at this spacing is ~300k points
TARGET_SECONDS = 5.0
TARGET_PEAK_GB = 3.0


def run() -> list[dict[str, object]]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        bundle = make_bundle(SCENE, folder, spacing=CLOUD_SPACING_MM)
        out = folder / "out"
        command = [sys.executable, "-m", "station.cli", "process", str(bundle.path), "-o", str(out)]
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        wall = time.perf_counter() - start
        peak_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20
        report = json.loads((out / "report.json").read_text())
    rows: list[dict[str, object]] = [
        {"stage": stage, "seconds": seconds} for stage, seconds in report["seconds"].items()
    ]
    rows.append({"stage": "pipeline total", "seconds": sum(report["seconds"].values())})
    rows.append({"stage": "command wall time (incl. start-up, I/O)", "seconds": wall,
                 "target met": wall <= TARGET_SECONDS})
    rows.append({"stage": f"peak memory GB ({report['points_in']} points)", "seconds": peak_gb,
                 "target met": peak_gb <= TARGET_PEAK_GB})
    return rows
