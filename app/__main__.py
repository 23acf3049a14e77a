"""``python -m app``: the same as the ``aostudio`` command."""

import sys

from app.cli import main

sys.exit(main())
