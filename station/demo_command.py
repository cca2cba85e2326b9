"""`station demo` (what `make demo` runs): simulate a scan of a distorted document, restore it."""

from __future__ import annotations

import shutil
from pathlib import Path

from processing.pipeline import RestoreOptions
from station.process_command import run_process
from station.simulate_command import run_simulate

DEMO_SIZE = "3072x2048"


def run_demo(outdir: Path, scene: str) -> Path:
    """Write OUTDIR/bundle (simulated scan) and OUTDIR/restored (its restoration)."""
    bundle = outdir / "bundle"
    if bundle.exists():
        shutil.rmtree(bundle)
    print(f"simulating scene {scene!r} at {DEMO_SIZE} into {bundle} ...", flush=True)
    run_simulate(scene, DEMO_SIZE, 0, bundle)
    print("restoring (depth image, shading correction, conformal flattening) ...", flush=True)
    result = run_process(bundle, outdir / "restored", RestoreOptions(), save_intermediates=True)
    seconds = result.report.get("seconds", {})
    total = sum(seconds.values()) if isinstance(seconds, dict) else float("nan")
    print(f"restored {result.restored} in {total:.1f} s; ground truth in {bundle / 'ground_truth'}")
    return result.restored
