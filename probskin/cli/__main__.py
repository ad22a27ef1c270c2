"""``python -m probskin.cli``: the command line."""

import sys

from probskin.cli.main import main

sys.exit(main())
