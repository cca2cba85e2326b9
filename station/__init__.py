"""The station: command line, scan processing jobs and (later) the daemon that runs the rig."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("scanstation")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
