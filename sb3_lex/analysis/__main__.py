"""``python -m sb3_lex.analysis RUNS... -o OUT``: the report command."""

import sys

from sb3_lex.analysis.cli import main

sys.exit(main())
