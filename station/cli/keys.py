"""`station keys NAME -o DIR`: a CURVE key pair for the dispatcher or a worker machine."""

from __future__ import annotations

import argparse
import json

from station.daemon.keys import create_keys


def run(args: argparse.Namespace) -> int:
    print(json.dumps(create_keys(args.name, args.output)))
    return 0
