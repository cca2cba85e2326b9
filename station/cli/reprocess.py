"""`station reprocess BAG...`: restore delivered bags again, each as a new version."""

from __future__ import annotations

import argparse
import json

from station.restoration.reprocess import reprocess


def run(args: argparse.Namespace) -> int:
    print(json.dumps({"bags": [str(reprocess(bag)) for bag in args.bags]}))
    return 0
