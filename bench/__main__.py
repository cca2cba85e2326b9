"""`python -m bench [NAME ...]`: run the benchmarks, print their tables, keep them in bench/out."""

from __future__ import annotations

import argparse
import importlib
import platform
import sys
import time
from datetime import date
from pathlib import Path

from bench.table import markdown_table

BENCHMARKS = {
    "fig8": "bench.fig8_geometry",
    "fig9": "bench.fig9_shading",
    "lscm": "bench.lscm_vs_igl",
    "poisson": "bench.poisson_vs_seamless",
    "end-to-end": "bench.end_to_end",
    "stripe": "bench.stripe_accuracy",
    "calibration": "bench.calibration_accuracy",
    "sweep": "bench.sweep_timing",
    "station": "bench.station_timing",
}
OUT = Path(__file__).resolve().parent / "out"


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m bench")
    parser.add_argument("names", nargs="*", help=f"some of: {', '.join(BENCHMARKS)}")
    names = parser.parse_args().names or list(BENCHMARKS)
    unknown = [name for name in names if name not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark {unknown[0]!r}; choose from {', '.join(BENCHMARKS)}")
    OUT.mkdir(exist_ok=True)
    header = f"Measured {date.today().isoformat()} on {platform.machine()}, {platform.node()}"
    sections = [header]
    for name in names:
        module = importlib.import_module(BENCHMARKS[name])
        start = time.perf_counter()
        rows = module.run()
        seconds = time.perf_counter() - start
        text = f"### {module.TITLE}\n\n{markdown_table(rows)}\n\n({seconds:.0f} s)"
        print(text, "\n", flush=True)
        sections.append(text)
    (OUT / "results.md").write_text("\n\n".join(sections) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
