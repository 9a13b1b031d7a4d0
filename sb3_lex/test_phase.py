"""
``python -m sb3_lex.test_phase``: the old path of the test phase, which lives in :mod:`sb3_lex.evaluation.test_phase`
(``sb3-lex test-phase`` is the same command).
"""

from sb3_lex.evaluation.test_phase import (
    DEFAULT_TEST_EPISODES,
    TEST_PHASE_FOLDER,
    main,
    make_test_env,
    play_test_episodes,
    run_test_phase,
)

__all__ = ["DEFAULT_TEST_EPISODES", "TEST_PHASE_FOLDER", "main", "make_test_env", "play_test_episodes", "run_test_phase"]

if __name__ == "__main__":
    raise SystemExit(main())
