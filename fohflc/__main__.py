"""``python -m fohflc ...``: the same as the ``fohflc`` console command."""

import sys

from fohflc.cli import main

sys.exit(main())
