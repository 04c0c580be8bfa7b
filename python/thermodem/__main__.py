"""`python -m thermodem` is the `thermodem` command."""

import sys

from .cli import main

sys.exit(main())
