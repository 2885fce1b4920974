"""``python -m granchan.report -o figures/REPORT.md [--cache DIR] [--jobs N] [--no-study]``."""

import sys

from granchan.report.write import main

sys.exit(main())
