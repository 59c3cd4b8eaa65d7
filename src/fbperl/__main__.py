"""``python -m fbperl`` is the ``fbperl`` command."""

import sys

from fbperl.cli import main

sys.exit(main())
