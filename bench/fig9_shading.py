"""Paper Fig. 9: PSNR of shading correction against the unshaded control.

Nine scenes (sharp folds, smooth near-light shading, dark photographs) are rendered at
3072x2048 and processed with `--no-flatten`; PSNR (RGB, over the page's pixels) of the input
and of the output against the unshaded control, raw and after one least-squares gain per
channel. Each scene runs twice: the full correction and the paper's method alone (no smooth
lighting model).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from bench.scene_bundles import make_bundle, read_rgb
from processing.pipeline import RestoreOptions
from processing.shading import ShadingOptions
from sim.evaluation import gain_fitted, psnr
from sim.scenes import (
    COVER_SCENES,
    FIG9_SCENES,
    HARD_CONTENT_SCENES,
    SHARP_FOLD_SCENES,
    SMOOTH_SHADING_SCENES,
)
from station.restoration.restore_bundle import restore_bundle

TITLE = "Shading correction (paper Fig. 9): PSNR against the unshaded control, dB"
DESCRIPTION = """\
Thirteen scenes (three with sharp folds, two curved, two lit by a near lamp, two book covers
whose large black-and-white photograph a lighting model can take for shadow, and content the
first scenes lack: a handwritten ledger with dense small text on stained, tinted paper and a
poster that is mostly one dark colour with a high-contrast halftone, each folded obliquely
across its content under a directional and under a near light) are rendered at 3072x2048 and
restored with `station process --no-flatten`, shading correction alone in the still camera's
pixel grid. The still carries a sensor's shot and read noise (`sim/sensor_noise.py`), which the
noiseless control does not: no output can come closer to it than about 40 dB. The columns are
the PSNR (dB, RGB, over the page's pixels) of the input and of the output against the unshaded
control image that the simulator renders, raw and "gain-fit" (after
one least-squares gain per channel, so that a global change of brightness does not count);
"gain dB" is the gain-fitted improvement. Each scene runs twice: "full", the station's default,
and "paper only" (`--no-smooth-shading`: the paper's edge zeroing, bleed correction and Poisson
solve alone). "applied" is what the restoration used after checking itself (report.json's
`shading.applied`): a correction that would make the page worse, or a lighting model that
explains too little of the page, is not applied.

Targets: on every sharp-fold scene at least the gains of the paper's own Fig. 9 cases (+3.0 and
+5.2 dB), +6 dB on the mean, and never below 0 dB on any scene (a restoration must not make a
page worse than its input). "paper only" reproduces the paper's picture: a few dB on sharp
folds and nothing on smooth shading, which the paper's method cannot remove; the fitted smooth
lighting model of the full correction removes it."""
VARIANTS = {
    "full": ShadingOptions(),
    "paper only": ShadingOptions(smooth=False),
}


def run() -> list[dict[str, object]]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in FIG9_SCENES:
            bundle = make_bundle(name, folder)
            control, mask = bundle.control, bundle.mask
            still = read_rgb(bundle.path / "still.png")
            before = psnr(still, control, mask)
            before_gain = psnr(gain_fitted(still, control, mask), control, mask)
            for variant, shading in VARIANTS.items():
                options = RestoreOptions(flatten=False, shading_options=shading)
                start = time.perf_counter()
                result = restore_bundle(bundle.path, folder / f"out-{name}-{variant}", options)
                seconds = time.perf_counter() - start
                after = read_rgb(result.restored)
                after_gain = psnr(gain_fitted(after, control, mask), control, mask)
                report = json.loads((result.restored.parent / "report.json").read_text())
                rows.append({
                    "scene": name,
                    "kind": _kind(name),
                    "variant": variant,
                    "input": before,
                    "output": psnr(after, control, mask),
                    "input gain-fit": before_gain,
                    "output gain-fit": after_gain,
                    "gain dB": after_gain - before_gain,
                    "applied": report.get("shading", {}).get("applied", ""),
                    "process s": seconds,
                })
    return rows + [_mean_row(rows, variant) for variant in VARIANTS]


def _kind(name: str) -> str:
    if name in SHARP_FOLD_SCENES:
        return "sharp folds"
    if name in COVER_SCENES:
        return "dark photo"
    if name in HARD_CONTENT_SCENES:
        return "ledger" if name.startswith("ledger") else "dark poster"
    return "near lamp" if name in SMOOTH_SHADING_SCENES else "curved"


def _mean_row(rows: list[dict[str, object]], variant: str) -> dict[str, object]:
    mine = [row for row in rows if row["variant"] == variant]
    keys = ("input", "output", "input gain-fit", "output gain-fit", "gain dB", "process s")
    mean = {key: sum(float(row[key]) for row in mine) / len(mine) for key in keys}
    return {"scene": f"mean of {len(mine)}", "kind": "all", "variant": variant, **mean}
