"""`station reconstruct SWEEP -o cloud.ply`: a point cloud from a sweep recording."""

from __future__ import annotations

import argparse
import json

from station.sweep.reconstruct import reconstruct_cloud


def reconstruct(args: argparse.Namespace) -> dict[str, object]:
    """The command's summary, the cloud written."""
    return reconstruct_cloud(args.sweep, args.output, peak=args.peak,
                             max_reprojection_px=args.max_reprojection,
                             smoothing_radius_mm=args.smoothing_radius,
                             smoothing=not args.no_smoothing, still=args.still)


def run(args: argparse.Namespace) -> int:
    print(json.dumps(reconstruct(args)))
    return 0
