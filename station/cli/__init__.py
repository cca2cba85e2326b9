"""The `station` command line (docs/formats.md, "Commands"): parsing and dispatch only."""

from station.cli.main import main

__all__ = ["main"]
