"""``python -m uautopilot`` runs the command line."""

import sys

from uautopilot.cli.main import main

sys.exit(main())
