"""``python -m sb3_lex.benchmark``: the same as ``sb3-lex benchmark``."""

from sb3_lex.benchmark.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
