"""The station: its command line and the commands that process, calibrate and reconstruct."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("scanstation")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
