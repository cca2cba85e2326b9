"""`station sweep --title T -o BUNDLE`: one sweep on the running drivers, in the foreground."""

from __future__ import annotations

import argparse
import json

from station.cli.main import station_home
from station.sweep.scan import run_sweep


def run(args: argparse.Namespace) -> int:
    print(json.dumps(run_sweep(args.config, station_home(args), title=args.title,
                               output=args.output, recording=args.recording, mode=args.mode,
                               stripes=args.stripes, dry_run=args.dry_run)))
    return 0
