"""``python -m uautopilot`` runs the command line."""

import sys

from uautopilot.cli import main

sys.exit(main())
