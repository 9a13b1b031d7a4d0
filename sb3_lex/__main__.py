"""``python -m sb3_lex``: the ``sb3-lex`` command."""

import sys

from sb3_lex.cli import main

if __name__ == "__main__":
    sys.exit(main())
