"""A whole scan on the simulated rig with its realistic timing (targets in brackets).

The simulated pan/tilt unit (PTU-D46 speeds and resolution), the two 30 fps cameras and the
still camera (0.5 s capture latency) run as their own processes, as on the station; `station
sweep` runs a continuous sweep of a 280 x 200 mm page and is measured as a child process:

- sweep time [<= 30 s for the page at <= 0.6 mm point spacing; the paper's rig: ~3 minutes],
- stripe spacing on the page and coverage of the visible page within 0.6 mm,
- distance of the cloud to the true surface (RMS, median, p95) [RMS <= 0.03 mm],
- frames the cameras dropped, sequence gaps, unpaired frames [none],
- the orchestrator's CPU share of one core while sweeping and its peak memory [<= 500 MB].

Run: ``python -m bench sweep``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from bench.stripe_accuracy import surface_distance, visible_page_samples
from sim.rig_cameras import video_cameras
from sim.scenes import make_scene
from station.daemon.launcher import launch_rig, stop_all
from station.runtime.config import D46_COMMAND_S, load_config, simulated_rig_toml
from station.runtime.home import StationHome

TITLE = "Scan on the simulated rig: sweep time, accuracy, orchestrator load"
DESCRIPTION = """\
A whole scan on the simulated rig with realistic timing: the simulated pan/tilt unit (a PTU-D46's
speeds, acceleration, resolution and command rate, 0.1 s a command), the two 30 fps 640x480
video cameras and the still camera (0.5 s capture latency) run as processes of their own, as
on the station, and `station sweep` runs a continuous 640-stripe sweep of the 280x200 mm page,
with the unit's tilt axis in quarter step (the simulated rig's setting), in autostep (a real
D46 rig's) and in its power-on half step, whose lowest speed (31 positions/s, 1.59°/s) is
faster than the 1.02°/s the sweep needs: that sweep must be refused by its plan check, with
the reason, before the laser goes on. Each is measured as a child process: the
sweep's seconds, the stripe spacing on the page, the coverage of the visible page within
0.6 mm, the distance of the cloud to the true surface (mm), frames the cameras dropped,
sequence gaps and unpaired frames, and the sweeping process's share of one core and its peak
memory.

Targets: at most 30 s for the page at no more than 0.6 mm spacing (the paper's rig took about
three minutes: "paper / ours" is that ratio), depth RMS 0.03 mm (the denser 900 stripes of the
stripe benchmark get closer to it), no lost frames, at most 500 MB. Memory stays low because
stereo pairs are triangulated and released as they come, and the cloud is smoothed during the
sweep. When a simulated camera misses frame slots (other work holding the cores), the sweep
counts them, goes back for those slots after the stream, and processes every pair still queued
when the unit stops, so the end of the page is never cut off."""
# (scene, the unit's tilt step mode): the simulated rig's quarter step, the autostep a real D46
# rig would use, and the power-on half step, whose lowest speed is too fast for the sweep.
RUNS = (("checker-folds", "quarter"), ("checker-curl", "quarter"), ("checker-folds", "auto"),
        ("checker-folds", None))
STRIPES = 640
PAPER_SWEEP_S = 180.0
SPACING_MM = 0.6


def timed_sweep(home: Path, config: Path, output: Path
                ) -> tuple[dict | str, float, float, float]:
    """Summary (or the error line of a refused sweep), wall seconds, CPU seconds and peak RSS
    (MB) of one `station sweep`."""
    start = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "station.cli", "--home", str(home),
                                "sweep", "--config", str(config), "-o", str(output)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)
    out, err = process.stdout.read(), process.stderr.read()
    cpu = usage.ru_utime + usage.ru_stime
    if process.returncode != 0:
        return err.strip().splitlines()[-1], wall, cpu, usage.ru_maxrss / 1024.0
    summary = json.loads(out.strip().splitlines()[-1])
    return summary, wall, cpu, usage.ru_maxrss / 1024.0


def scene_row(scene_name: str, step_mode: str | None, folder: Path) -> dict[str, object]:
    """One sweep of ``scene_name`` with the unit's tilt axis in ``step_mode`` (None: its
    power-on half step); a sweep refused by its plan check gives a row with the reason."""
    config = folder / f"{scene_name}.toml"
    config.write_text(simulated_rig_toml(scene_name, stripes=STRIPES, tilt_step_mode=step_mode,
                                         ptu_command_s=D46_COMMAND_S))
    home = StationHome(folder / "home")
    processes = launch_rig(home, config, load_config(config))
    try:
        summary, wall, cpu, rss = timed_sweep(home.root, config, folder / scene_name)
    finally:
        stop_all(processes)
    mode = step_mode or "half (power-on)"
    if isinstance(summary, str):
        if "speed" not in summary:
            raise RuntimeError(f"station sweep failed: {summary}")
        return {"scene": scene_name, "tilt step mode": mode, "stripes": STRIPES,
                "outcome": f"refused before the laser went on: {summary}"}
    scene = make_scene(scene_name)
    points = np.asarray(trimesh.load(folder / scene_name / "cloud.ply", process=False).vertices,
                        dtype=np.float64)
    distance = surface_distance(scene.sheet, video_cameras()[0], points)
    page = visible_page_samples(scene.sheet, video_cameras())
    gap, _ = cKDTree(points).query(page, distance_upper_bound=SPACING_MM)
    sweep_s = summary["seconds"]
    return {"scene": scene_name, "tilt step mode": mode, "stripes": STRIPES,
            "outcome": "swept", "points": len(points),
            "stripe spacing mm": scene.sheet.width / STRIPES,
            "coverage (0.6 mm)": float(np.isfinite(gap).mean()),
            "RMS mm": float(np.sqrt(np.mean(distance**2))),
            "median mm": float(np.median(distance)),
            "p95 mm": float(np.percentile(distance, 95)),
            "sweep s": sweep_s, "command s": wall,
            "paper / ours": PAPER_SWEEP_S / sweep_s,
            "pairs": summary["pairs"], "refilled": summary["refilled"],
            "camera drops": summary["device_drops"],
            "sequence gaps": summary["sequence_gaps"], "unpaired": summary["frames_unpaired"],
            "orchestrator CPU share": cpu / wall, "peak RSS MB": rss}


def run() -> list[dict[str, object]]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        for index, (name, step_mode) in enumerate(RUNS):
            folder = Path(tmp) / f"{index}-{name}"
            folder.mkdir()
            rows.append(scene_row(name, step_mode, folder))
    return rows
