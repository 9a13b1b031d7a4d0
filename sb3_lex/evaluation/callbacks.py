"""
:class:`LexEvalCallback`: SB3's ``EvalCallback`` that also logs the components, objectives and inactive
terminations of its greedy episodes and keeps the best model by a chosen metric.
"""

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from sb3_lex.common.callbacks import EpisodeTotals
from sb3_lex.evaluation.cutoffs import INACTIVE_TERMINATION, InactivityTermination

__all__ = ["BEST_MODEL_RECORD", "LexEvalCallback"]

#: the file beside ``best_model.zip`` that says by which metric it is best, its value and its step
BEST_MODEL_RECORD = "best_model.json"


class LexEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` (greedy episodes every ``eval_freq`` calls, ``eval/mean_reward``, ``eval/mean_ep_length``,
    ``evaluations.npz``) that also logs, over the same episodes:

    - ``eval/mean_<COMPONENT>`` and ``eval/mean_obj<k>``: the mean episode sums of each component and objective;
    - ``eval/inactive_terminations``: the share of episodes cut by
      :class:`~sb3_lex.evaluation.cutoffs.InactivityTermination` (logged when ``eval_env`` has that wrapper);

    feeds the return-level rule of a model whose ``lagrangian_kwargs`` say ``feedback="evaluation"`` (LexDQN,
    LexSAC) with each evaluation's objective returns, and keeps ``best_model.zip`` by ``best_metric``, with
    ``best_model.json`` beside it (metric, value, step).
    Build the evaluation env with the test-phase cut-offs inside ``Monitor`` (see
    :func:`sb3_lex.evaluation.test_phase.make_test_env`), else SB3 does not count the episodes they cut.
    A resumed run (``model.num_timesteps > 0`` when learning starts) keeps its earlier evaluations in
    ``evaluations.npz`` and the best value of ``best_model.json``, evaluates at the steps an uninterrupted run would
    (calls are counted from the model's step) and, with the checkpoint's resume state, on the same episodes.

    :param eval_env: the evaluation env
    :param best_metric: ``"scalar_reward"`` (the mean return of the reward the agent learns from: the scalar that
        the evaluation env's ``step`` returns, after the reward wrappers, such as the weighted sum of
        :class:`~sb3_lex.MultiObjectiveReward`), ``"reward"`` (SB3's mean return, ``eval/mean_reward``: Monitor's
        episode return, which is the env's own reward where Monitor sits below the reward wrappers, as in rl_zoo3's
        envs), ``"length"``, ``"obj<k>"`` (the mean sum of objective k), a component's name (``"FWD"``), or
        ``"lexicographic"``: the objectives' means ``(obj1, ..., objK)`` compared in order, a later objective deciding
        where the earlier ones tie exactly (a health reward at its maximum in every episode: ``[HLT,5FWD,CST]`` would
        otherwise keep the first model that stands for 1000 steps). None: ``"lexicographic"`` for a model with
        objectives (LexDQN), else ``"scalar_reward"``; a resumed run keeps the metric of its ``best_model.json``
    :param callback_on_new_best: called when the best metric improves
    :param callback_after_eval: called after every evaluation
    :param n_eval_episodes: episodes per evaluation
    :param eval_freq: evaluate every ``eval_freq`` calls (env steps of a single env)
    :param log_path: folder of ``evaluations.npz``
    :param best_model_save_path: folder of ``best_model.zip`` and ``best_model.json``
    :param deterministic: greedy actions
    :param render: render the episodes
    :param verbose: verbosity level
    :param warn: warn when ``eval_env`` has no Monitor
    """

    def __init__(
        self,
        eval_env: Any,
        best_metric: str | None = None,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        n_eval_episodes: int = 5,
        eval_freq: int = 10000,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool = True,
        render: bool = False,
        verbose: int = 1,
        warn: bool = True,
    ) -> None:
        if best_metric is not None and not isinstance(best_metric, str):
            raise ValueError(
                f"best_metric must be 'scalar_reward', 'reward', 'length', 'obj<k>', 'lexicographic' or a component's "
                f"name, got {best_metric!r}"
            )
        # The parent's best model follows the mean return: this class keeps its own, by best_metric
        super().__init__(
            eval_env,
            callback_on_new_best=None,
            callback_after_eval=callback_after_eval,
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            log_path=log_path,
            best_model_save_path=None,
            deterministic=deterministic,
            render=render,
            verbose=verbose,
            warn=warn,
        )
        self.best_metric = best_metric
        self.lex_best_model_save_path = best_model_save_path
        self.callback_on_new_best_metric = callback_on_new_best
        if callback_on_new_best is not None:
            callback_on_new_best.parent = self
        # a number, or ("lexicographic") a tuple of the objectives' means; None before the first evaluation
        self.best_metric_value: float | tuple[float, ...] | None = None
        self.last_metric_value: float | tuple[float, ...] | None = None
        #: the values of each episode of the last evaluation (see :class:`EpisodeTotals`), with ``"cutoff"`` flags
        self.last_episodes: list[dict[str, float]] = []
        self._totals: list[EpisodeTotals] = []
        self._counts_inactivity = bool(np.any(self.eval_env.env_is_wrapped(InactivityTermination)))

    def _init_callback(self) -> None:
        super()._init_callback()
        # a resumed run's best_model.json: its metric (a run started with another default keeps its own) and value
        record = self._best_model_record() if self.model.num_timesteps > 0 else None
        if self.best_metric is None:
            self.best_metric = (record or {}).get("metric") or (
                "lexicographic" if (getattr(self.model, "n_objectives", None) or 0) >= 1 else "scalar_reward"
            )
        if self.lex_best_model_save_path is not None:
            os.makedirs(self.lex_best_model_save_path, exist_ok=True)
        if self.callback_on_new_best_metric is not None:
            self.callback_on_new_best_metric.init_callback(self.model)
        if self.model.num_timesteps > 0:
            self._continue_earlier_evaluations(record)
        # count calls from the model's step, as an uninterrupted run would have: evaluations fall on the same steps
        self.n_calls = self.model.num_timesteps // max(1, self.model.n_envs)

    def resume_state(self) -> dict[str, Any]:
        """
        :return: the evaluation env's state (see :func:`sb3_lex.common.checkpoints.env_states`), saved with each
            checkpoint so that a resumed run's evaluations play the episodes an uninterrupted run would have
        """
        from sb3_lex.common.checkpoints import env_states

        return {"eval_env": env_states(self.eval_env)}

    def load_resume_state(self, state: dict[str, Any]) -> None:
        """:param state: a :meth:`resume_state`: the evaluation env goes on where it was (when it can be restored)"""
        from sb3_lex.common.checkpoints import restore_env_states

        restore_env_states(self.eval_env, state["eval_env"])

    def _best_model_record(self) -> dict[str, Any] | None:
        if self.lex_best_model_save_path is None:
            return None
        record_path = Path(self.lex_best_model_save_path) / BEST_MODEL_RECORD
        return json.loads(record_path.read_text()) if record_path.is_file() else None

    def _continue_earlier_evaluations(self, record: dict[str, Any] | None) -> None:
        """A resumed run: keep the evaluations made before its checkpoint, and the best value so far."""
        if self.log_path is not None and os.path.isfile(f"{self.log_path}.npz"):
            with np.load(f"{self.log_path}.npz") as earlier:
                keep = earlier["timesteps"] <= self.model.num_timesteps
                self.evaluations_timesteps = earlier["timesteps"][keep].tolist()
                self.evaluations_results = earlier["results"][keep].tolist()
                self.evaluations_length = earlier["ep_lengths"][keep].tolist()
        if record is not None and record.get("metric") == self.best_metric:
            value = record["value"]
            self.best_metric_value = tuple(float(v) for v in value) if isinstance(value, list) else float(value)

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        """Called by ``evaluate_policy`` for every env at every step: sum the episodes it counts."""
        super()._log_success_callback(locals_, globals_)
        env_index, info = locals_["i"], locals_["info"]
        while len(self._totals) <= env_index:
            self._totals.append(EpisodeTotals())
        self._totals[env_index].add(float(locals_["reward"]), info)
        if not locals_["done"]:
            return
        values = self._totals[env_index].values()
        self._totals[env_index] = EpisodeTotals()
        if locals_.get("is_monitor_wrapped", False) and "episode" not in info:
            return  # not the episode's real end: evaluate_policy does not count it
        values["inactive"] = float(bool(info.get(INACTIVE_TERMINATION, False)))
        self.last_episodes.append(values)
        # the logger keeps the last value recorded before the parent's dump: the mean over every episode so far
        for name in values:
            if name not in ("reward", "length", "inactive"):
                self.logger.record(f"eval/mean_{name}", float(np.mean([episode[name] for episode in self.last_episodes])))
        if self._counts_inactivity:
            self.logger.record("eval/inactive_terminations", float(np.mean([e["inactive"] for e in self.last_episodes])))

    def _feed_return_level_rule(self) -> None:
        """A model whose return-level rule takes ``feedback="evaluation"``: fold in this evaluation's episodes."""
        rule = getattr(self.model, "lagrangian", None)
        if rule is None or rule.settings.feedback != "evaluation":
            return
        keys = [f"obj{k}" for k in range(1, rule.n_objectives + 1)]
        if not all(set(keys) <= set(episode) for episode in self.last_episodes):
            raise ValueError(
                f"lagrangian_kwargs['feedback']='evaluation' needs the objectives {keys} of every evaluation episode "
                "(info['vector_reward']): wrap the evaluation env as the training env (MultiObjectiveReward)"
            )
        returns = [[episode[key] for key in keys] for episode in self.last_episodes]
        if rule.fold_evaluation(returns, self.num_timesteps):
            self.model._apply_objective_weights()
            rule.record(self.logger)

    def _metric_value(self) -> float | tuple[float, ...]:
        if self.best_metric == "reward":
            return self.last_mean_reward
        key = self.best_metric
        if key == "scalar_reward":
            return float(np.mean([episode["reward"] for episode in self.last_episodes]))
        available = sorted(set().union(*self.last_episodes) - {"inactive"}) if self.last_episodes else []
        if key == "lexicographic":
            n_objectives = getattr(self.model, "n_objectives", None) or 0
            keys = [f"obj{k}" for k in range(1, n_objectives + 1)]
            if not keys or not set(keys) <= set(available):
                raise ValueError(
                    f"best_metric='lexicographic' needs the objectives obj1..objK of a model with objectives "
                    f"(n_objectives={n_objectives}) in the evaluation episodes; available: {available}"
                )
            return tuple(float(np.mean([episode[k] for episode in self.last_episodes])) for k in keys)
        if key not in available:
            raise ValueError(f"best_metric={key!r} is not a quantity of these evaluation episodes; available: {available}")
        return float(np.mean([episode[key] for episode in self.last_episodes]))

    def _on_step(self) -> bool:
        evaluates = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if evaluates:
            self.last_episodes, self._totals = [], []
        continue_training = super()._on_step()
        if not evaluates:
            return continue_training
        self._feed_return_level_rule()
        self.last_metric_value = value = self._metric_value()
        # tuples compare lexicographically
        if self.best_metric_value is None or value > self.best_metric_value:
            if self.verbose >= 1:
                shown = ", ".join(f"{v:.3f}" for v in value) if isinstance(value, tuple) else f"{value:.3f}"
                print(f"New best {self.best_metric}: {shown}")
            self.best_metric_value = value
            if self.lex_best_model_save_path is not None:
                self.model.save(os.path.join(self.lex_best_model_save_path, "best_model"))
                saved_value = list(value) if isinstance(value, tuple) else value
                record = {"metric": self.best_metric, "value": saved_value, "num_timesteps": self.num_timesteps}
                _write_text_atomically(Path(self.lex_best_model_save_path) / BEST_MODEL_RECORD, json.dumps(record) + "\n")
            if self.callback_on_new_best_metric is not None:
                continue_training = self.callback_on_new_best_metric.on_step() and continue_training
        return continue_training


def _write_text_atomically(path: Path, text: str) -> None:
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)
