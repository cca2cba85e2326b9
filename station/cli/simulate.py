"""`station simulate --scene NAME -o BUNDLE`: a simulated scan bundle with ground truth."""

from __future__ import annotations

import argparse
import json

from station.simulator import write_simulated_bundle


def run(args: argparse.Namespace) -> int:
    bundle = write_simulated_bundle(args.scene, args.size, args.seed, args.output)
    print(json.dumps({"bundle": str(bundle)}))
    return 0
