"""``python -m catchme.eval.cli``: the ``catchme`` command."""
import sys

from catchme.eval.cli import main

sys.exit(main())
