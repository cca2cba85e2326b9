"""``python -m station.cli``: the station command line, as the installed ``station`` runs it."""

import sys

from station.cli.main import main

if __name__ == "__main__":  # not when a spawned helper process imports this as its main module
    sys.exit(main())
