"""``python -m emtraj.cli``: the ``emtraj`` command."""

import sys

from .main import main

sys.exit(main())
