"""`station calibrate stereo|still`: cameras from board images (station.calibrate)."""

from __future__ import annotations

import argparse
import json

from station.calibrate.board_images import run_calibrate


def run(args: argparse.Namespace) -> int:
    print(json.dumps(run_calibrate(args)))
    return 0
