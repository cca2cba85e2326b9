"""The `station` command line (interfaces.md, "Commands"): parse (station.command_parsers),
then import and run only the command asked for."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from drivers.errors import DeviceError
from processing.errors import InputError
from station.command_parsers import build_parser
from station.errors import SweepError
from station.home import StationHome, default_home
from station.messaging.sockets import PeerTimeoutError, RemoteError

if TYPE_CHECKING:
    from processing.pipeline import RestoreOptions


def restore_options(args: argparse.Namespace) -> RestoreOptions:
    """RestoreOptions from parsed command-line flags."""
    from processing.pipeline import RestoreOptions
    from processing.shading import ShadingOptions

    return RestoreOptions(
        flatten=not args.no_flatten,
        shading=not args.no_shading,
        pins=args.pins,
        isometric=not args.no_isometric,
        dpi=args.dpi,
        mesh_spacing_px=args.mesh_spacing,
        shading_options=ShadingOptions(
            edges=not args.no_illumination_edges,
            bleed=not args.no_bleed_correction,
            smooth=not args.no_smooth_shading,
        ),
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "process":
            from station.process_command import run_process  # the pipeline only when asked

            result = run_process(args.bundle, args.output, restore_options(args),
                                 args.save_intermediates)
            print(json.dumps({"restored": str(result.restored)}))
        elif args.command == "simulate":
            from station.simulate_command import run_simulate  # the simulator only when asked

            print(json.dumps({"bundle": str(run_simulate(args.scene, args.size, args.seed,
                                                         args.output))}))
        elif args.command == "demo":
            from station.demo_command import run_demo

            run_demo(args.output, args.scene)
        elif args.command == "calibrate":
            from station.calibrate_command import run_calibrate

            print(json.dumps(run_calibrate(args)))
        elif args.command == "reconstruct":
            from station.reconstruct_command import run_reconstruct

            print(json.dumps(run_reconstruct(args)))
        elif args.command == "driver":
            from station.driver_command import run_driver

            run_driver(args.kind, args.name, args.config, StationHome(args.home or default_home()))
        elif args.command == "sim-rig":
            from station.driver_command import run_sim_rig

            run_sim_rig(args.config, StationHome(args.home or default_home()))
        elif args.command == "keys":
            from station.keys_command import create_keys

            print(json.dumps(create_keys(args.name, args.output)))
        elif args.command == "sweep":
            from station.sweep_command import run_sweep

            print(json.dumps(run_sweep(args, StationHome(args.home or default_home()))))
        else:
            from station.daemon_commands import run_daemon_command

            return run_daemon_command(args, StationHome(args.home or default_home()))
    except InputError as exc:
        print(f"station: {exc}", file=sys.stderr)
        return 2
    except (DeviceError, SweepError, PeerTimeoutError, RemoteError) as exc:
        print(f"station: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = exc.filename if exc.filename is not None else "station"
        print(f"station: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("station: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a fault of the station itself: one line, no traceback
        print(f"station: internal error in {args.command}: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
