import json
import re

import pytest

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.common import naming
from sb3_lex.common.naming import (
    constructor_defaults,
    folder_name,
    make_run_record,
    model_tags,
    read_run_record,
    register_label_defaults,
    run_label,
    write_run_record,
)

# the original study's LexDQN: threshold rule, relative slack only, intersection of the preferred sets
LEX = dict(n_bins=20, lex_update="threshold", loss_threshold=0.5, slack=0.01, td_error_slack=0.0,
           selection="intersection", batch_size=128, policy_kwargs=dict(net_arch=[512, 512]))  # fmt: skip


def test_the_study_label():
    assert run_label("lex_dqn", "Ant-v4", LEX, "[HLT,5FWD,CST]") == (
        "Ant-v4 [LEX] [20S] [LT-5] [SL-01] [INT] | [HLT,5FWD,CST] [512,128]"
    )
    weighted = dict(n_bins=20, batch_size=64, target_update_interval="episode", exploration_schedule="episodic",
                    policy_kwargs=dict(net_arch=[256, 256], bias=False))  # fmt: skip
    assert run_label("binned_dqn", "Ant", weighted, "ORG+HLT") == "Ant [BIN] [EP] [EPS] [20S] [NOB] | [ORG] [HLT] [256,64]"
    assert run_label("binned_dqn", "Ant-v4", {}) == "Ant-v4 [BIN] | [ENV] [64,32]"


def test_the_label_is_a_pure_function_of_the_hyperparameters():
    reordered = dict(reversed(list(LEX.items())))
    label = run_label("lex_dqn", "Ant-v4", LEX, "[HLT,5FWD,CST]")
    assert label == run_label("lex_dqn", "Ant-v4", reordered, "[HLT, 5FWD, CST]")
    # a left-out argument labels as its default; an untagged one does not change the label
    defaults = {"slack": 0.01, "batch_size": 32}
    assert run_label("lex_dqn", "Ant-v4", {}, "[FWD]") == run_label("lex_dqn", "Ant-v4", defaults, "[FWD]")
    assert run_label("lex_dqn", "Ant-v4", LEX, "[FWD]") == run_label("lex_dqn", "Ant-v4", {**LEX, "learning_rate": 1}, "[FWD]")



def test_the_label_reads_the_defaults_the_algorithms_hand_over(monkeypatch):
    # sb3_lex.algos hands BinnedDQN and LexDQN over; LexDQN's defaults include BinnedDQN's, which its **kwargs reach
    assert naming._LABEL_CLASSES["binned_dqn"] is BinnedDQN and naming._LABEL_CLASSES["lex_dqn"] is LexDQN
    defaults = constructor_defaults(LexDQN)
    assert defaults["slack"] == 0.01 and defaults["batch_size"] == 32 and defaults["target_update_interval"] == 10000
    assert defaults["lex_update"] == "joint" and constructor_defaults(BinnedDQN)["n_bins"] is None

    class Agent:
        def __init__(self, policy, env, n_bins: int = 9, batch_size: int = 256) -> None: ...

    monkeypatch.setattr(naming, "_LABEL_CLASSES", dict(naming._LABEL_CLASSES))
    assert run_label("my_agent", "Ant-v4", {}) == "Ant-v4 [MY_AGENT] | [ENV] [64,32]"
    register_label_defaults("my_agent", Agent)
    assert run_label("my_agent", "Ant-v4", {}) == "Ant-v4 [MY_AGENT] [9S] | [ENV] [64,256]"
    assert run_label("my_agent", "Ant-v4", {"n_bins": 3}) == "Ant-v4 [MY_AGENT] [3S] | [ENV] [64,256]"
    with pytest.raises(ValueError, match="algo_class must be a class"):
        register_label_defaults("my_agent", Agent(None, None))


@pytest.mark.parametrize(
    "change, tag",
    [
        (dict(n_bins=11), "[11S]"),
        (dict(loss_threshold=0.3), "[LT-3]"),
        (dict(lex_update="joint"), "[SL-01] [INT]"),
        (dict(slack=0.1), "[SL-1]"),
        (dict(slack=0.0), "[SL0]"),
        (dict(slack=[0.01, 0.1]), "[SL-01,-1]"),
        (dict(td_error_slack=3.0), "[SL-01] [TS3] [INT]"),
        (dict(absolute_slack=0.25), "[SL-01] [AS-25] [INT]"),
        (dict(selection="sequential"), "[SL-01] |"),
        (dict(selection="lagrangian"), "[LEX] [20S] [LT-5] [LAG] |"),
        (dict(selection="lagrangian", lagrangian_kwargs=dict(base_weights=[1, 0.2, 1])), "[LAG] [LB1,-2,1] |"),
        (dict(batch_size=64), "[512,64]"),
        (dict(policy_kwargs=dict(net_arch=[512, 128])), "[512-128,128]"),
        (dict(policy_kwargs=dict(net_arch=[256, 256, 256])), "[256x3,128]"),
        (dict(policy_kwargs=dict(net_arch=[512, 512], bias=False)), "[NOB]"),
    ],
)
def test_the_label_changes_with_every_tagged_hyperparameter(change, tag):
    base = run_label("lex_dqn", "Ant-v4", LEX, "[HLT,5FWD,CST]")
    changed = run_label("lex_dqn", "Ant-v4", {**LEX, **change}, "[HLT,5FWD,CST]")
    assert changed != base and tag in changed
    assert run_label("lex_dqn", "Ant-v4", LEX, "[5FWD,HLT,CST]") != base  # the priority order is tagged


def test_folder_names_are_safe_and_keep_labels_apart():
    label = run_label("lex_dqn", "Ant-v4", LEX, "[HLT,5FWD,-0.5*CST]")
    name = folder_name(label)
    assert name == "Ant-v4_LEX_20S_LT-5_SL-01_INT__HLT,5FWD,-0.5CST_512,128"
    assert re.fullmatch(r"[A-Za-z0-9.,+=_-]+", name)
    other = folder_name(run_label("lex_dqn", "Ant-v4", {**LEX, "n_bins": 21}, "[HLT,5FWD,-0.5*CST]"))
    assert other != name
    long_a, long_b = "Env " + "[TAG] " * 60 + "| [A]", "Env " + "[TAG] " * 60 + "| [B]"
    assert len(folder_name(long_a)) <= 150 and folder_name(long_a) != folder_name(long_b)
    assert folder_name("../../etc") == "_....etc"  # no separator, not hidden
    for bad in ("[]|[]", " / "):
        with pytest.raises(ValueError, match="no character a folder name can keep"):
            folder_name(bad)


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="algo must be an algorithm name"):
        run_label("Lex DQN", "Ant-v4", {})
    with pytest.raises(ValueError, match="env_id must be a non-empty string"):
        run_label("lex_dqn", "", {}, "[FWD]")
    with pytest.raises(ValueError, match="A lex_dqn run needs objectives"):
        run_label("lex_dqn", "Ant-v4", {})
    with pytest.raises(ValueError, match="A tagged number must be finite and >= 0"):
        model_tags("lex_dqn", {"slack": -1.0})
    with pytest.raises(ValueError, match="hyperparams must be a mapping"):
        run_label("binned_dqn", "Ant-v4", [("n_bins", 3)])


def test_the_run_record_round_trips_as_json(tmp_path):
    hyperparams = {**LEX, "learning_rate": lambda progress: 1e-3 * progress, "replay_buffer_class": dict}
    record = make_run_record("lex_dqn", "Ant-v4", hyperparams, "[HLT,5FWD,CST]", seed=4, n_timesteps=1000)
    assert set(record) == {"label", "algo", "env", "seed", "objectives", "tags", "hyperparams", "n_timesteps"}
    assert record["tags"] == {"model": ["LEX", "20S", "LT-5", "SL-01", "INT"], "reward": "[HLT,5FWD,CST]", "size": "[512,128]"}
    assert record["hyperparams"]["replay_buffer_class"] == "builtins.dict"
    assert "lambda" in record["hyperparams"]["learning_rate"]
    assert make_run_record("binned_dqn", "Ant-v4", {}, "[5FWD,HLT]")["objectives"] == "5FWD+HLT"
    write_run_record(tmp_path, record)
    assert read_run_record(tmp_path) == json.loads(json.dumps(record)) and not list(tmp_path.glob("*.tmp"))
    with pytest.raises(FileNotFoundError, match=r"has no run\.json"):
        read_run_record(tmp_path / "elsewhere")


def test_the_lagrangian_tag_reads_back():
    from sb3_lex.analysis.tags import parse_label

    label = run_label("lex_dqn", "Ant-v4", {"selection": "lagrangian"}, "[5FWD,HLT,CST]")
    assert parse_label(label).hyperparams["selection"] == "lagrangian"
    assert "[SL" not in label  # the per-step slacks do not apply


def test_lexsac_and_sb3s_sac_labels_read_their_own_defaults():
    import sb3_lex  # noqa: F401 (the algorithms hand over their defaults)

    assert run_label("lex_sac", "Ant-v4", {}, "[HLT,5FWD,CST]") == "Ant-v4 [LEXSAC] | [HLT,5FWD,CST] [256,256]"
    assert run_label("sac", "Ant-v4", {"batch_size": 128}, "5FWD+HLT+CST") == "Ant-v4 [SAC] | [5FWD] [HLT] [CST] [256,128]"
    assert make_run_record("lex_sac", "Ant-v4", {}, "[HLT,5FWD,CST]", 0)["objectives"] == "[HLT,5FWD,CST]"
    with pytest.raises(ValueError, match="A lex_sac run needs objectives"):
        run_label("lex_sac", "Ant-v4", {})
