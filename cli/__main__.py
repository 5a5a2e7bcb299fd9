"""``python -m cli``: the ``rubble`` command."""

import sys

from cli.main import main

sys.exit(main())
