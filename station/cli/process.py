"""`station process BUNDLE -o OUTDIR`: restore one scan bundle (station.restoration)."""

from __future__ import annotations

import argparse
import json

from processing.pipeline import RestoreOptions
from processing.shading import ShadingOptions
from station.restoration.restore_bundle import restore_bundle


def restore_options(args: argparse.Namespace) -> RestoreOptions:
    """RestoreOptions from parsed command-line flags."""
    return RestoreOptions(
        flatten=not args.no_flatten,
        shading=not args.no_shading,
        pins=args.pins,
        isometric=not args.no_isometric,
        page_outline=not args.no_page_outline,
        dpi=args.dpi,
        mesh_spacing_px=args.mesh_spacing,
        compression=args.compression,
        colour_space=args.colour_space,
        shading_options=ShadingOptions(
            edges=not args.no_illumination_edges,
            bleed=not args.no_bleed_correction,
            smooth=not args.no_smooth_shading,
        ),
    )


def run(args: argparse.Namespace) -> int:
    result = restore_bundle(args.bundle, args.output, restore_options(args),
                            args.save_intermediates)
    print(json.dumps({"restored": str(result.restored)}))
    return 0
