"""benchmarks/lagrangian_curves.py --runs: the return-level rule's curves from a benchmark folder's TensorBoard logs."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
from stable_baselines3.common.logger import configure

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("lagrangian_curves", ROOT / "benchmarks" / "lagrangian_curves.py")
lagrangian_curves = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lagrangian_curves)


def _write_run(root: Path, objectives: str, seed: int) -> None:
    """A run folder as the benchmark writes it: run.json and the rule's keys, the bounds from the third dump on."""
    root.mkdir(parents=True)
    logger = configure(str(root / "LexSAC_1"), ["tensorboard"])
    for i in range(5):
        logger.record("rollout/weight_obj1", 1.0 + i)
        logger.record("rollout/weight_obj2", 0.5)
        logger.record("rollout/return_obj1", 10.0 * i)
        logger.record("rollout/return_obj2", -1.0)
        if i >= 2:
            logger.record("rollout/bound_obj1", 10.0 * i - 5)
        logger.dump(1000 * (i + 1))
    logger.close()
    record = {"label": f"Ant-v4 [LEXSAC] | {objectives} [256,256]", "algo": "lex_sac", "env": "Ant-v4", "seed": seed,
              "objectives": objectives, "tags": {"model": ["LEXSAC"], "reward": objectives, "size": "256,256"}}  # fmt: skip
    (root / "run.json").write_text(json.dumps(record))


def test_reads_a_benchmark_folders_rule_and_plots_it(tmp_path, monkeypatch):
    _write_run(tmp_path / "runs" / "lex_a__s0", "[5FWD,CST]", 0)
    _write_run(tmp_path / "runs" / "lex_b__s1", "[CST,5FWD]", 1)
    (tmp_path / "runs" / "scalar__s0").mkdir()  # no rule logged: left out
    runs = lagrangian_curves.load_runs_folder(tmp_path / "runs")
    assert sorted(runs) == ["[5FWD,CST]", "[CST,5FWD]"] and [r["seed"] for r in runs["[CST,5FWD]"]] == [1]
    trace = runs["[5FWD,CST]"][0]["lagrangian"]
    assert [point["timesteps"] for point in trace] == [1000, 2000, 3000, 4000, 5000]
    assert [point["weights"] for point in trace][3] == [4.0, 0.5] and trace[4]["returns"] == [40.0, -1.0]
    bounds = np.array([point["bounds"][0] for point in trace])
    assert np.isnan(bounds[:2]).all() and bounds[2:].tolist() == [15.0, 25.0, 35.0]  # none before the warm-up
    output = tmp_path / "curves.png"
    monkeypatch.setattr(sys, "argv", ["lagrangian_curves.py", str(tmp_path / "runs"), "--runs", "-o", str(output)])
    lagrangian_curves.main()
    assert output.stat().st_size > 10_000
