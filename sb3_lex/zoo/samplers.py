"""
Optuna samplers for ``sb3-lex train -optimize``, in rl_zoo3's form: ``sample_<algo>_params(trial, n_actions, n_envs,
additional_args) -> hyperparameters`` and a converter from a finished trial's params back to hyperparameters
(``--trial-id``), registered in ``rl_zoo3.hyperparams_opt`` by :func:`sb3_lex.zoo.registration.register`.

The number of bins is a setting of the ``MultiDiscreteToBox`` env wrapper, not of the model: the samplers suggest
``n_bins`` (when the entry bins a Box env) and the experiment manager builds the trial's envs with it.
"""

from typing import Any

import optuna
from torch import nn

#: net_arch choices (names, because Optuna's categorical values must be scalars)
NET_ARCHS: dict[str, list[int]] = {
    "small": [64, 64],
    "medium": [256, 256],
    "big": [512, 512],
    "funnel": [512, 128],
}
ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}
N_BINS_CHOICES = (3, 5, 7, 11, 21)
#: the trial's user attribute that says whether ``n_bins`` applies (the entry has a MultiDiscreteToBox wrapper)
N_BINS_APPLIES = "n_bins_applies"
#: trial params that are not constructor arguments
_ENV_PARAMS = ("n_bins",)


def convert_binned_dqn_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    :param params: a trial's params (``trial.params``)
    :return: the constructor arguments they stand for (``n_bins`` left out: it belongs to the env wrapper)
    """
    hyperparams = {key: value for key, value in params.items() if key not in _ENV_PARAMS}
    policy_kwargs = {}
    if "net_arch" in hyperparams:
        policy_kwargs["net_arch"] = list(NET_ARCHS[hyperparams.pop("net_arch")])
    if "activation_fn" in hyperparams:
        policy_kwargs["activation_fn"] = ACTIVATIONS[hyperparams.pop("activation_fn")]
    if "train_freq" in hyperparams:
        # One gradient step per env step, whatever the update period
        hyperparams["gradient_steps"] = hyperparams["train_freq"]
    if policy_kwargs:
        hyperparams["policy_kwargs"] = policy_kwargs
    return hyperparams


def _suggest_binned_dqn(trial: optuna.Trial) -> None:
    trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True)
    trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995, 0.998])
    trial.suggest_categorical("batch_size", [32, 64, 128, 256])
    trial.suggest_categorical("train_freq", [1, 4, 8])
    trial.suggest_int("target_update_interval", 100, 20_000, log=True)
    trial.suggest_float("exploration_fraction", 0.05, 0.5)
    trial.suggest_float("exploration_final_eps", 0.0, 0.2)
    trial.suggest_categorical("net_arch", list(NET_ARCHS))
    trial.suggest_categorical("activation_fn", list(ACTIVATIONS))
    if trial.user_attrs.get(N_BINS_APPLIES, False):
        trial.suggest_categorical("n_bins", list(N_BINS_CHOICES))


def sample_binned_dqn_params(
    trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """
    BinnedDQN: learning rate, discount, batch, update period, target updates, exploration, layers, activation, bins.

    :param trial: the Optuna trial
    :param n_actions: rl_zoo3's action count for noise objects (unused: the envs are binned)
    :param n_envs: number of envs (unused)
    :param additional_args: rl_zoo3's extra arguments (unused)
    :return: the constructor arguments of the trial
    """
    _suggest_binned_dqn(trial)
    return convert_binned_dqn_params(trial.params)


def convert_lex_dqn_params(params: dict[str, Any]) -> dict[str, Any]:
    """
    :param params: a trial's params
    :return: the constructor arguments they stand for
    """
    return convert_binned_dqn_params(params)


def sample_lex_dqn_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    LexDQN: BinnedDQN's search space plus the update rule (and its loss threshold), the selection rule and the
    relative and TD-error slacks.

    :param trial: the Optuna trial
    :param n_actions: unused
    :param n_envs: unused
    :param additional_args: unused
    :return: the constructor arguments of the trial
    """
    _suggest_binned_dqn(trial)
    if trial.suggest_categorical("lex_update", ["joint", "threshold"]) == "threshold":
        trial.suggest_float("loss_threshold", 0.01, 2.0, log=True)
    trial.suggest_categorical("selection", ["sequential", "intersection"])
    trial.suggest_float("slack", 0.0, 0.1)
    trial.suggest_float("td_error_slack", 0.0, 3.0)
    return convert_lex_dqn_params(trial.params)
