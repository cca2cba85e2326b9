"""`station demo -o DIR` (what `make demo` runs): one scan on the simulated rig."""

from __future__ import annotations

import argparse

from station.console.demo import run_demo


def run(args: argparse.Namespace) -> int:
    run_demo(args.output, args.scene)
    return 0
