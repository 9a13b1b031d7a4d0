import numpy as np
import pytest
import torch as th

from sb3_lex.common.selection import lexicographic_argmax, preferred_bins


def q(*objectives):
    """One batch row, one action dimension: ``q([1, 2], [3, 4])`` is K=2 objectives over N=2 bins."""
    return th.tensor(objectives, dtype=th.float32)[None, :, None, :]


def choose(q_values, slack=0.01, rule="sequential"):
    return lexicographic_argmax(q_values, slack, rule)[0, 0].item()


@pytest.mark.parametrize("rule", ["sequential", "intersection"])
def test_single_objective_is_argmax(rule):
    q_values = th.randn(7, 1, 3, 9, generator=th.Generator().manual_seed(0))
    np.testing.assert_array_equal(lexicographic_argmax(q_values, 0.5, rule).numpy(), q_values[:, 0].argmax(-1).numpy())


def test_preferred_set_uses_absolute_value_of_negative_maxima():
    # m = -10: threshold -10 - 0.1 * 10 = -11, so -10.5 is preferred and -11.5 is not
    mask = preferred_bins(th.tensor([-10.0, -10.5, -11.5]), th.ones(3, dtype=th.bool), 0.1)
    assert mask.tolist() == [True, True, False]
    # m = 10: threshold 9
    mask = preferred_bins(th.tensor([10.0, 9.0, 8.9]), th.ones(3, dtype=th.bool), 0.1)
    assert mask.tolist() == [True, True, False]


def test_preferred_set_respects_candidates():
    candidates = th.tensor([False, True, True])
    assert preferred_bins(th.tensor([100.0, 5.0, 4.0]), candidates, 0.1).tolist() == [False, True, False]


def test_sequential_refines_within_earlier_objectives():
    # objective 1 allows bins 0 and 1 (within 1% of 10); objective 2 then picks bin 1 over bin 0,
    # although bin 2 is its global best
    q_values = q([10.0, 9.95, 2.0], [0.0, 1.0, 5.0])
    assert choose(q_values) == 1


def test_rules_differ_when_top_sets_do_not_meet():
    q_values = q([10.0, 9.95, 2.0], [0.0, 1.0, 5.0])
    # intersection: P1 = {0, 1}, P2 = {2}: empty, so S = P1 and the argmax of Q1 over it is bin 0
    assert choose(q_values, rule="intersection") == 0
    assert choose(q_values, rule="sequential") == 1


def test_intersection_refines_when_sets_meet():
    # P1 = {0, 1}, P2 = {1, 2} (slack 0.5 of 4: >= 2): S = {1}
    q_values = q([10.0, 9.95, 2.0], [0.0, 3.0, 4.0])
    assert choose(q_values, slack=0.01, rule="intersection") == 0  # P2 = {2} alone at slack 0.01
    assert choose(q_values, slack=0.5, rule="intersection") == 1


def test_three_objectives():
    q_values = q([5.0, 5.0, 5.0, 1.0], [2.0, 2.0, 0.0, 9.0], [0.0, 1.0, 9.0, 9.0])
    # sequential: C2 = {0, 1, 2}, C3 = {0, 1}: Q3 picks 1
    assert choose(q_values, slack=0.0) == 1
    # intersection: P1 = {0, 1, 2}, P2 = {3}: skipped; P3 = {2, 3}: S = {2}; argmax Q1 over {2}
    assert choose(q_values, slack=0.0, rule="intersection") == 2


def test_intersection_skips_only_empty_intersections():
    # P1 = {0, 1, 2}; P2 = {3} (skipped); P3 = {1, 3}: S = {1}
    q_values = q([5.0, 5.0, 5.0, 1.0], [0.0, 0.0, 0.0, 9.0], [0.0, 7.0, 0.0, 7.0])
    assert choose(q_values, slack=0.0, rule="intersection") == 1


@pytest.mark.parametrize("rule", ["sequential", "intersection"])
def test_ties_break_to_lowest_index(rule):
    assert choose(q([1.0, 3.0, 3.0, 3.0], [0.0, 2.0, 2.0, 2.0]), slack=0.0, rule=rule) == 1


def test_batched_and_per_dimension():
    rng = th.Generator().manual_seed(1)
    q_values = th.randn(5, 3, 4, 6, generator=rng)
    chosen = lexicographic_argmax(q_values, 0.2, "sequential")
    assert chosen.shape == (5, 4) and chosen.dtype == th.long
    for b in range(5):
        for d in range(4):
            assert chosen[b, d] == lexicographic_argmax(q_values[b : b + 1, :, d : d + 1], 0.2)[0, 0]


def test_invalid_bins_are_never_chosen():
    q_values = q([1.0, 2.0, 50.0], [0.0, 0.0, 50.0])
    valid = th.tensor([[True, True, False]])
    for rule in ("sequential", "intersection"):
        assert lexicographic_argmax(q_values, 0.01, rule, valid)[0, 0].item() == 1


def test_bad_arguments():
    with pytest.raises(ValueError, match="rule"):
        lexicographic_argmax(q([1.0]), 0.1, "union")
    with pytest.raises(ValueError, match="slack"):
        lexicographic_argmax(q([1.0]), -0.1)
    with pytest.raises(ValueError, match="shape"):
        lexicographic_argmax(th.zeros(2, 3), 0.1)
