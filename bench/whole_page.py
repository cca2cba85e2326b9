"""The whole page on scans the station made itself: completeness, outline, skew, fold seams.

Each scene is scanned by the station on the simulated rig (`station up` with the scene, its
still camera at 3072x2048 and a 640-stripe sweep; `station scan --wait`), so the page went
through the whole path: sweep, triangulation, bundle, worker, restoration, bag. The bag's
restored TIFF is measured against the true page (sim.evaluation.outline_accuracy), and again
after `station process --no-page-outline` on the same bundle: the page ended where the cloud
ends, as it did before the outline was taken from the still (the peer).

Run: ``python -m bench whole-page``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import tifffile

from bench.scene_bundles import tiff_dpi
from sim.evaluation import outline_accuracy
from sim.scenes import make_scene
from sim.sheets import FoldedSheet
from station.daemon.launcher import run_station, start_station
from station.runtime.config import simulated_rig_toml
from station.runtime.home import StationHome

TITLE = "The whole page on the station's own scans"
DESCRIPTION = """\
Scenes scanned by the station itself on the simulated rig (`station up` with the scene, the
still camera at its full 3072x2048, a 640-stripe continuous sweep, `station scan --wait`), so
the page went through the whole path from sweep to bag. The delivered TIFF's coverage (alpha)
is measured against the true page rectangle (placed between the output's median edges and
turned as its minimum-area rectangle): completeness, the share of the true page's area covered
[>= 99.5 %]; outline error, the distance from the true edge to the output's edge along the
whole edge, mean and 95th percentile [<= 0.5 mm]; skew of the page's edges from the output's
axes [<= 0.2 degree]. On folded scenes, the fold seam: the largest step that a column of the
output along a fold makes against its neighbours (mean luminance over the column), in units of
the same statistic's robust spread over the columns away from the folds [<= 3, i.e. within the
noise]. The peer is the same bundle restored with `--no-page-outline`: the page ends where the
cloud ends, as before the outline was taken from the still."""
SCENES = ("map-folds", "checker-folds", "checker-spine-curl")
STILL = (3072, 2048)
STRIPES = 640
STARTUP_S = 300.0
SEAM_REACH_MM = 1.0  # a fold's seam is sought this far either side of it
SEAM_NEIGHBOURS = 2  # columns either side that a column is compared with
TARGETS = {"completeness %": 99.5, "outline p95 mm": 0.5, "skew deg": 0.2, "fold seam": 3.0}


def scan_scene(scene: str, folder: Path) -> Path:
    """The station scans ``scene`` on the simulated rig; returns the delivered bag."""
    home = folder / "home"
    home.mkdir(parents=True)
    config = folder / "station.toml"
    config.write_text(simulated_rig_toml(scene, stripes=STRIPES, still_size=STILL))
    up = start_station(StationHome(home), config, STARTUP_S)
    try:
        done = run_station(home, "scan", "--title", f"Whole page: {scene}", "--wait", "--json",
                           timeout=3600.0)
        result = json.loads(done.stdout.strip().splitlines()[-1]) if done.stdout else {}
        if result.get("state") != "delivered":
            raise RuntimeError(f"{scene}: not delivered: {result.get('reason') or done.stderr}")
        return Path(result["bag"])
    finally:
        run_station(home, "down")
        up.wait(timeout=120)


def peer_restore(bag: Path, folder: Path) -> Path:
    """`station process --no-page-outline` on the bag's raw bundle; returns its TIFF."""
    out = folder / "peer"
    done = subprocess.run([sys.executable, "-m", "station.cli", "process",
                           str(bag / "data" / "raw"), "-o", str(out), "--no-page-outline"],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"station process failed: {done.stderr.strip()}")
    return out / "restored.tif"


def fold_seam(image: np.ndarray, alpha: np.ndarray, ppi: float, left_px: float,
              folds_mm: tuple[float, ...]) -> float:
    """The largest column step at a fold, in robust spreads of the steps elsewhere: each
    column's mean luminance over the page against the mean of its ``SEAM_NEIGHBOURS``
    neighbours either side (folds run down the page, at ``folds_mm`` from its left edge at
    ``left_px``)."""
    grey = cv2.cvtColor(image[..., :3], cv2.COLOR_RGB2GRAY).astype(np.float64)
    rows = alpha.mean(axis=1) > 0.95  # rows across the whole page
    columns = grey[rows].mean(axis=0)
    k = SEAM_NEIGHBOURS
    kernel = np.r_[np.ones(k), 0.0, np.ones(k)] / (2 * k)
    step = np.abs(columns - np.convolve(columns, kernel, mode="same"))
    px_per_mm = ppi / 25.4
    x = np.arange(len(columns))
    inside = alpha[rows].mean(axis=0) > 0.99
    at_fold = np.zeros(len(columns), bool)
    for fold in folds_mm:
        at_fold |= np.abs(x - (left_px + fold * px_per_mm)) <= SEAM_REACH_MM * px_per_mm
    away = inside & ~at_fold
    away[: k + 1] = away[-k - 1:] = False
    spread = 1.4826 * float(np.median(np.abs(step[away] - np.median(step[away]))))
    return float(step[at_fold & inside].max() / max(spread, 1e-9))


def measure(restored: Path, scene: str) -> dict[str, object]:
    """The outline measures (and the fold seam on parallel folds) of one restored TIFF."""
    image = tifffile.imread(restored)
    alpha = image[..., 3] > (image.dtype.type(np.iinfo(image.dtype).max) // 2)
    ppi = tiff_dpi(restored)
    page = make_scene(scene, STILL)
    acc = outline_accuracy(alpha, ppi, page.page_size)
    row: dict[str, object] = {
        "ppi": ppi, "completeness %": 100.0 * acc.completeness,
        "outline mean mm": acc.outline_mean_mm, "outline p95 mm": acc.outline_p95_mm,
        "skew deg": acc.skew_deg,
    }
    sheet = page.sheet
    if isinstance(sheet, FoldedSheet) and sheet.direction_deg == 0.0:
        left = float(np.argmax(alpha[alpha.shape[0] // 2]))
        row["fold seam"] = fold_seam(image, alpha, ppi, left, sheet.folds)
    return row


def met(row: dict[str, object]) -> bool:
    """Whether a row meets every target it has a value for."""
    checks = [row["completeness %"] >= TARGETS["completeness %"],
              row["outline p95 mm"] <= TARGETS["outline p95 mm"],
              abs(float(row["skew deg"])) <= TARGETS["skew deg"]]
    if "fold seam" in row:
        checks.append(row["fold seam"] <= TARGETS["fold seam"])
    return all(checks)


def run() -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory(prefix="bench-whole-page-") as tmp:
        for scene in SCENES:
            folder = Path(tmp) / scene
            bag = scan_scene(scene, folder)
            report = json.loads((bag / "data" / "report.json").read_text(encoding="utf-8"))
            station = measure(bag / "data" / "restored.tif", scene)
            rows.append({"scene": scene, "restoration": "station (outline from the still)",
                         **station, "target met": met(station),
                         "outline": report.get("page_outline", {}).get("source", "")})
            peer = measure(peer_restore(bag, folder), scene)
            rows.append({"scene": scene, "restoration": "peer: cloud's outline", **peer,
                         "target met": met(peer), "outline": "cloud"})
    return rows
