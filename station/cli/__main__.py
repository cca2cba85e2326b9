"""``python -m station.cli``: the station command line, as the installed ``station`` runs it."""

import sys

from station.cli.main import main

sys.exit(main())
