import numpy as np
import pytest
import torch as th

from sb3_lex.common.selection import (
    lexicographic_argmax,
    lexicographic_selection,
    per_objective_slacks,
    preferred_bins,
    preferred_set_sizes,
    td_error_scale,
    update_td_error_mean_square,
)


def q(*objectives):
    """One batch row, one action dimension: ``q([1, 2], [3, 4])`` is K=2 objectives over N=2 bins."""
    return th.tensor(objectives, dtype=th.float32)[None, :, None, :]


def choose(q_values, slack=0.01, rule="sequential", absolute_slack=0.0):
    return lexicographic_argmax(q_values, slack, rule, absolute_slack=absolute_slack)[0, 0].item()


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


def original_sequential(q_values, slack):
    """The rule as first written (one relative slack), kept here as the reference of the relative rule."""
    candidates = None
    for k in range(q_values.shape[1] - 1):
        values = q_values[:, k] if candidates is None else th.where(candidates, q_values[:, k], -th.inf)
        best = values.amax(dim=-1, keepdim=True)
        candidates = values >= best - slack * best.abs()
    return th.where(candidates, q_values[:, -1], -th.inf).argmax(dim=-1)


def test_relative_rule_is_unchanged():
    # Many near-ties on a coarse grid, so that the thresholds' rounding matters
    q_values = th.randint(-40, 40, (256, 3, 4, 7), generator=th.Generator().manual_seed(2)).float() / 8
    for slack in (0.0, 0.01, 0.1, 0.5):
        expected = original_sequential(q_values, slack)
        assert th.equal(lexicographic_argmax(q_values, slack), expected)
        assert th.equal(lexicographic_argmax(q_values, [slack, slack], absolute_slack=[0.0, 0.0]), expected)


def test_absolute_slack_on_negative_and_positive_values():
    # absolute 0.5: threshold m - 0.5 whatever the sign and size of m
    assert preferred_bins(th.tensor([-10.0, -10.5, -10.6]), None, 0.0, 0.5).tolist() == [True, True, False]
    assert preferred_bins(th.tensor([100.0, 99.5, 99.4]), None, 0.0, 0.5).tolist() == [True, True, False]
    # both tolerances add up: m = -10, 0.1 * 10 + 0.5 = 1.5
    assert preferred_bins(th.tensor([-10.0, -11.5, -11.6]), None, 0.1, 0.5).tolist() == [True, True, False]


def test_absolute_slack_keeps_bins_a_relative_slack_cannot():
    # Q_1 near 0: no relative slack keeps bin 1 (0.05 below a max of 0.01), an absolute one does
    q_values = q([0.01, -0.04, -1.0], [0.0, 1.0, 5.0])
    assert choose(q_values, slack=0.5) == 0
    assert choose(q_values, slack=0.0, absolute_slack=0.1) == 1


def test_exact_ties_are_kept_at_zero_slack():
    q_values = q([-2.0, -2.0, -3.0], [0.0, 1.0, 9.0])
    assert choose(q_values, slack=0.0) == 1
    preferred = lexicographic_selection(q_values, 0.0).preferred
    assert preferred[0][0, 0].tolist() == [True, True, False]


def test_per_objective_slacks():
    # objective 1 gives bins 0 and 1 (0.5 apart) only with absolute slack >= 0.5; objective 2 then keeps
    # {0, 1} only with its own slack >= 1
    q_values = q([5.0, 4.5, 0.0], [2.0, 1.0, 0.0], [0.0, 3.0, 0.0])
    assert choose(q_values, slack=0.0, absolute_slack=[0.5, 0.0]) == 0
    assert choose(q_values, slack=0.0, absolute_slack=[0.5, 1.0]) == 1
    assert choose(q_values, slack=0.0, absolute_slack=[0.0, 1.0]) == 0


@pytest.mark.parametrize("rule, expected", [("sequential", 2), ("intersection", 3)])
def test_per_objective_list_of_wrong_length(rule, expected):
    assert per_objective_slacks("slack", 0.1, 3, rule) == (0.1,) * expected + (0.0,) * (3 - expected)
    assert per_objective_slacks("slack", [0.1] * expected, 3, rule)[:expected] == (0.1,) * expected
    for wrong in ([0.1] * (expected - 1), [0.1] * (expected + 1)):
        with pytest.raises(ValueError, match=rf"absolute_slack has {len(wrong)} values.* need {expected} "):
            per_objective_slacks("absolute_slack", wrong, 3, rule)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), [0.1, -1.0], [0.1, True], True, "0.1", None])
def test_bad_slack_values(bad):
    with pytest.raises(ValueError, match="td_error_slack"):
        per_objective_slacks("td_error_slack", bad, 3, "sequential")


def test_preferred_set_sizes():
    masks = [th.tensor([[[True, True, False], [True, False, False]]]), th.tensor([[[True, False, False], [True] * 3]])]
    # (B=1, D=2, N=3): objective 1 keeps 2 and 1 bins (mean 1.5), objective 2 keeps 1 and 3 (mean 2)
    assert preferred_set_sizes(masks).tolist() == [1.5, 2.0]
    assert preferred_set_sizes([]).shape == (0,)
    q_values = q([1.0, 1.0, 1.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0] * 4)
    sizes = preferred_set_sizes(lexicographic_selection(q_values, 0.0).preferred)
    assert sizes.tolist() == [3.0, 1.0]


def test_td_error_scale_of_a_stream_with_known_noise():
    rng = th.Generator().manual_seed(3)
    sigma, mean = th.tensor([0.5, 2.0, 0.1]), th.tensor([0.0, 0.0, 0.3])
    mean_square, updates = th.zeros(3), th.zeros(())
    assert td_error_scale(mean_square, updates, 0.99).tolist() == [0.0, 0.0, 0.0]
    for _ in range(1000):
        # (batch, K, 1), as LexDQN's "mean" TD errors
        td_errors = mean[:, None] + sigma[:, None] * th.randn(64, 3, 1, generator=rng)
        update_td_error_mean_square(mean_square, updates, td_errors, 0.99)
    assert updates.item() == 1000
    # The root mean square: sigma for zero-mean errors, sqrt(mean^2 + sigma^2) for biased ones
    expected = (mean.square() + sigma.square()).sqrt()
    np.testing.assert_allclose(td_error_scale(mean_square, updates, 0.99).numpy(), expected.numpy(), rtol=0.05)


def test_td_error_scale_is_bias_corrected():
    mean_square, updates = th.zeros(2), th.zeros(())
    update_td_error_mean_square(mean_square, updates, th.tensor([[3.0, -0.5]]), 0.9)
    # one update: the estimate is that batch's RMS, not (1 - decay) of it
    np.testing.assert_allclose(td_error_scale(mean_square, updates, 0.9).numpy(), [3.0, 0.5], rtol=1e-6)
    # a step change is followed within ~1 / (1 - decay) updates
    for _ in range(100):
        update_td_error_mean_square(mean_square, updates, th.tensor([[1.0, 1.0]]), 0.9)
    np.testing.assert_allclose(td_error_scale(mean_square, updates, 0.9).numpy(), [1.0, 1.0], rtol=1e-3)
