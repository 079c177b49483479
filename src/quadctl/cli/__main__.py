"""``python -m quadctl.cli``: the same as the ``quadctl`` command."""

import sys

from quadctl.cli.main import main

sys.exit(main())
