"""`station calibrate stereo|still|colour`: cameras from board images, the still camera's
colour from a chart (station.calibrate)."""

from __future__ import annotations

import argparse
import json

from station.calibrate.board_images import calibrate_stereo_pair, register_still_camera
from station.calibrate.colour_target import calibrate_colour


def calibrate(args: argparse.Namespace) -> dict[str, object]:
    """The parsed ``calibrate`` sub-command's summary, its calibration written."""
    if args.calibrate_kind == "stereo":
        return calibrate_stereo_pair(left=args.left, right=args.right, board=args.board,
                                     output=args.output, table_view=args.table_view,
                                     yaml=args.yaml)
    if args.calibrate_kind == "colour":
        return calibrate_colour(image=args.image, calibration=args.calibration,
                                output=args.output or args.calibration)
    return register_still_camera(still=args.still, left=args.left, right=args.right,
                                 stereo=args.stereo, board=args.board, output=args.output,
                                 intrinsics=args.intrinsics, yaml=args.yaml)


def run(args: argparse.Namespace) -> int:
    print(json.dumps(calibrate(args)))
    return 0
