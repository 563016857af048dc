"""``python -m motorik.runtime.cli ...`` is the `motorik` console script."""
import sys

from . import main

sys.exit(main())
