"""``python -m pidsynth.cli``: the same as the ``pidsynth`` console script."""

import sys

from pidsynth.cli import main

sys.exit(main())
