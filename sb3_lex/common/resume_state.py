"""
The resume state of a checkpoint (``<prefix>_resume_state_<steps>_steps.pkl``, written by
:class:`~sb3_lex.common.checkpoints.ResumableCheckpointCallback`): what a run needs besides its model, replay buffer
and VecNormalize statistics to go on as the run that was never killed.

- the random generators (Python, numpy, torch, the action space's);
- the training envs (each sub-env of a ``DummyVecEnv``, pickled, with its ``Monitor`` counters) and the model's last
  observation; envs that do not pickle faithfully (gymnasium's MuJoCo envs, whose ``EzPickle`` rebuilds a fresh env;
  a wrapper holding local functions, such as :class:`~sb3_lex.MultiObjectiveReward`) restart at the checkpoint's
  step with a new episode;
- the logger's values not yet written;
- the state of the callbacks that keep one (``resume_state()`` / ``load_resume_state(state)``:
  :class:`~sb3_lex.common.callbacks.RewardComponentsCallback`'s running means,
  :class:`~sb3_lex.evaluation.LexEvalCallback`'s evaluation env).

:func:`capture_resume_state` makes it, :func:`load_resume_state` loads it beside a model and
:func:`restore_resume_state` puts it back just before training continues
(:func:`~sb3_lex.common.checkpoints.resume_learning` does both).
"""

import io
import os
import pickle
import random
import weakref
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EventCallback
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.utils import configure_logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

__all__ = [
    "capture_resume_state",
    "env_states",
    "load_resume_state",
    "restore_env_states",
    "restore_resume_state",
    "take_resume_state",
    "write_resume_state",
]

#: resume states loaded with a model, taken by resume_learning (kept beside the model, never saved with it)
_PENDING: "weakref.WeakKeyDictionary[BaseAlgorithm, dict[str, Any]]" = weakref.WeakKeyDictionary()


def write_resume_state(state: dict[str, Any], path: str | os.PathLike) -> None:
    """
    :param state: a state of :func:`capture_resume_state`
    :param path: the file to write (``<prefix>_resume_state_<steps>_steps.pkl``; the checkpoint callback writes it to
        a temporary name, then renames it)
    """
    with open(path, "wb") as file:
        pickle.dump(state, file, protocol=pickle.HIGHEST_PROTOCOL)


def _none() -> None:
    return None


class _EnvPickler(pickle.Pickler):
    """pickle, with a ``Monitor``'s open results file left out (the resumed run's Monitor gets its own)."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, ResultsWriter):
            return _none, ()
        return NotImplemented


def _dumps_env(env: gym.Env) -> bytes:
    buffer = io.BytesIO()
    _EnvPickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(env)
    return buffer.getvalue()


def _dummy_vec_env(venv: Any) -> DummyVecEnv | None:
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv if isinstance(venv, DummyVecEnv) else None


def _monitor(env: gym.Env) -> Monitor | None:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, Monitor):
            return env
        env = env.env
    return None


def env_states(venv: VecEnv | None) -> dict[str, Any]:
    """
    The state of a vectorised env's sub-envs, to carry an env over a restart: each sub-env of a ``DummyVecEnv``
    pickled (a ``Monitor``'s open file left out) with the seeds and options of its next reset.

    :param venv: the env (``VecNormalize`` and other wrappers are looked through)
    :return: ``{"envs": [bytes, ...], "seeds": ..., "options": ...}``, or ``{"why": ...}`` when the envs cannot be
        carried over: not a ``DummyVecEnv`` (sub-processes), an env whose pickle rebuilds a fresh env (gymnasium's
        ``EzPickle``, e.g. the MuJoCo envs) or that does not pickle (a lambda in a wrapper, an open file)
    """
    dummy = _dummy_vec_env(venv)
    if dummy is None:
        return {"why": f"{type(venv).__name__} keeps its envs out of reach (only a DummyVecEnv's are saved)"}
    envs = []
    for env in dummy.envs:
        if isinstance(env.unwrapped, gym.utils.EzPickle):
            return {"why": f"{type(env.unwrapped).__name__} pickles as a fresh env (gymnasium's EzPickle), so it restarts"}
        try:
            envs.append(_dumps_env(env))
        except Exception as error:  # any env attribute may refuse pickling
            return {"why": f"{type(env.unwrapped).__name__} does not pickle ({type(error).__name__}: {error}), so it restarts"}
    return {"envs": envs, "seeds": list(dummy._seeds), "options": list(dummy._options)}


def restore_env_states(venv: VecEnv | None, saved: dict[str, Any]) -> str | None:
    """
    Put the sub-envs saved by :func:`env_states` in place of ``venv``'s: each restored sub-env's ``Monitor`` writes to
    the file of the one it replaces, which is closed without that file.

    :param venv: the freshly built env of the resumed run
    :param saved: what :func:`env_states` returned
    :return: None when restored, else why not
    """
    if "envs" not in saved:
        return saved.get("why", "the envs were not saved")
    dummy = _dummy_vec_env(venv)
    if dummy is None or len(dummy.envs) != len(saved["envs"]):
        return f"the envs were saved from {len(saved['envs'])} DummyVecEnv sub-envs, the run has {type(venv).__name__}"
    restored = [pickle.loads(data) for data in saved["envs"]]
    for index, env in enumerate(restored):
        fresh, fresh_monitor, monitor = dummy.envs[index], _monitor(dummy.envs[index]), _monitor(env)
        if monitor is not None and fresh_monitor is not None:
            monitor.results_writer, fresh_monitor.results_writer = fresh_monitor.results_writer, None
        fresh.close()
        dummy.envs[index] = env
    dummy._seeds, dummy._options = list(saved["seeds"]), list(saved["options"])
    return None


def _walk_callbacks(callback: Any) -> Iterator[BaseCallback]:
    if isinstance(callback, list | tuple):
        for item in callback:
            yield from _walk_callbacks(item)
    elif isinstance(callback, CallbackList):
        yield from _walk_callbacks(callback.callbacks)
    elif isinstance(callback, BaseCallback):
        yield callback
        if isinstance(callback, EventCallback) and callback.callback is not None:
            yield from _walk_callbacks(callback.callback)


def _stateful_callbacks(callback: Any) -> dict[str, Any]:
    """The callbacks that keep a resume state (``resume_state()`` / ``load_resume_state(state)``), by class and rank."""
    found: dict[str, Any] = {}
    for item in _walk_callbacks(callback):
        if callable(getattr(item, "resume_state", None)) and callable(getattr(item, "load_resume_state", None)):
            name = type(item).__qualname__
            rank = sum(key.split(":")[0] == name for key in found)
            found[f"{name}:{rank}"] = item
    return found


def capture_resume_state(model: BaseAlgorithm, callback: Any = None, with_envs: bool = True) -> dict[str, Any]:
    """
    What a checkpoint needs besides the model, its replay buffer and VecNormalize statistics for the resumed run to be
    the run that was never killed (see the module's docstring).

    :param model: the model being trained
    :param callback: its callbacks (a list, ``CallbackList`` or callback): those with ``resume_state()`` are saved
    :param with_envs: save the training envs (False: the model's last step was not stored, its envs are a step ahead)
    :return: the state (plain pickle: built-in types, numpy arrays and bytes)
    """
    logger = model.logger
    scalar = (int, float, str, np.number)
    cuda = th.cuda.is_available() and th.cuda.is_initialized()
    return {
        "format": 1,
        "num_timesteps": int(model.num_timesteps),
        "random": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": th.get_rng_state().numpy(),
        "cuda": [rng.numpy() for rng in th.cuda.get_rng_state_all()] if cuda else None,
        "action_space": model.action_space.np_random.bit_generator.state,
        "last": {
            "obs": getattr(model, "_last_obs", None),
            "episode_starts": getattr(model, "_last_episode_starts", None),
            "original_obs": getattr(model, "_last_original_obs", None),
        },
        "envs": env_states(model.env) if with_envs else {"why": "training ended inside a step that was not stored"},
        "logger": {
            "values": {key: value for key, value in logger.name_to_value.items() if isinstance(value, scalar)},
            "counts": dict(logger.name_to_count),
            "excluded": dict(logger.name_to_excluded),
        },
        "callbacks": {key: item.resume_state() for key, item in _stateful_callbacks(callback).items()},
    }


def load_resume_state(model: BaseAlgorithm, path: str | os.PathLike) -> None:
    """
    Load a checkpoint's resume state for ``model``; :func:`~sb3_lex.common.checkpoints.resume_learning` restores it
    (it is kept beside the model, never saved with it).

    :param model: the model loaded from the same checkpoint
    :param path: ``<prefix>_resume_state_<steps>_steps.pkl``
    :raises ValueError: when the state is of another step than the model
    """
    with open(path, "rb") as file:
        state = pickle.load(file)
    if state.get("num_timesteps") != model.num_timesteps:
        raise ValueError(
            f"{path} is the resume state of step {state.get('num_timesteps')}, but the model is at step {model.num_timesteps}"
        )
    _PENDING[model] = state


def take_resume_state(model: BaseAlgorithm) -> dict[str, Any] | None:
    """
    :param model: a model
    :return: the resume state :func:`load_resume_state` loaded for it (forgotten from now on), None when there is none
    """
    return _PENDING.pop(model, None)


def restore_resume_state(model: BaseAlgorithm, state: dict[str, Any], callback: Any = None) -> list[str]:
    """
    Restore a state of :func:`capture_resume_state` into a model loaded from the same checkpoint, just before its
    training continues.

    :param model: the model
    :param state: the state
    :param callback: the callbacks the training continues with (those with ``load_resume_state`` get theirs)
    :return: what could not be restored (each a sentence), empty when everything was
    """
    notes = []
    why = restore_env_states(model.env, state["envs"])
    if why is None:
        # the envs go on where they were: no reset when learning starts
        model._last_obs = state["last"]["obs"]
        model._last_episode_starts = state["last"]["episode_starts"]
        model._last_original_obs = state["last"]["original_obs"]
    else:
        notes.append(f"the training env restarts with a new episode ({why})")
    random.setstate(state["random"])
    np.random.set_state(state["numpy"])
    th.set_rng_state(th.from_numpy(state["torch"]))
    if state.get("cuda") is not None and th.cuda.is_available():
        th.cuda.set_rng_state_all([th.from_numpy(s) for s in state["cuda"]])
    model.action_space.np_random.bit_generator.state = state["action_space"]
    if getattr(model, "_logger", None) is None:  # no TensorBoard run to continue: the logger learn() would make
        model.set_logger(configure_logger(model.verbose, None, "", reset_num_timesteps=False))
    logger = model.logger
    logger.name_to_value.update(state["logger"]["values"])
    logger.name_to_count.update(state["logger"]["counts"])
    logger.name_to_excluded.update(state["logger"]["excluded"])
    callbacks = _stateful_callbacks(callback)
    for key, saved in state["callbacks"].items():
        if key in callbacks:
            # a callback that follows the episodes under way drops them when the env restarts
            callbacks[key].load_resume_state({**saved, "env_restored": why is None})
        else:
            notes.append(f"no callback {key.split(':')[0]} to restore its state into")
    return notes
