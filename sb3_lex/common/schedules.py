"""
Schedules on ``num_timesteps`` that change a Q-network while it trains, as callbacks:

- :class:`PeriodicResetCallback`: periodic resets (Nikishin et al., ICML 2022; D'Oro et al., ICLR 2023), which kept
  a walking Ant from losing its gait late in training (benchmarks/RESULTS.md, "periodic resets").

In a zoo YAML: ``callback: [{sb3_lex.common.schedules.PeriodicResetCallback: {interval: 70000, layers: 1}}]``.
"""

from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from torch import nn

from sb3_lex.common.checks import check_int


def reset_q_network(model: Any, layers: int | None = None) -> None:
    """
    Re-initialise a DQN-family model's Q-network as a new one would be, copy it into the target network and drop its
    optimizer moments. The replay buffer is kept.

    :param model: a BinnedDQN or LexDQN (``q_net``, ``q_net_target``, ``policy.optimizer``)
    :param layers: how many of the Q-network's linear layers to reset, counted from the output (1: the output layer;
        with the LayerNorms between them), or None: the whole network with its features extractor
    :raises ValueError: when the network has fewer linear layers than ``layers``
    """
    online, target = list(model.q_net.q_net), list(model.q_net_target.q_net)
    if layers is None:
        online, target = [model.q_net.features_extractor, *online], [model.q_net_target.features_extractor, *target]
        first = 0
    else:
        linear_at = [i for i, module in enumerate(online) if isinstance(module, nn.Linear)]
        if layers > len(linear_at):
            raise ValueError(f"PeriodicResetCallback's layers={layers}, but the Q-network has {len(linear_at)} linear layers")
        first = linear_at[-layers]
    optimizer_state = model.policy.optimizer.state
    for module, target_module in zip(online[first:], target[first:], strict=True):
        for layer in module.modules():
            if hasattr(layer, "reset_parameters"):
                layer.reset_parameters()
        target_module.load_state_dict(module.state_dict())
        for parameter in module.parameters():
            optimizer_state.pop(parameter, None)


class PeriodicResetCallback(BaseCallback):
    """
    Every ``interval`` env steps (at ``interval``, ``2 * interval``, ...), reset the last ``layers`` linear layers of
    the model's Q-network (:func:`reset_q_network`), keeping the replay buffer. The count of resets goes with a
    checkpoint's resume state, so a resumed run resets where the uninterrupted one would; a model trained further
    with ``-i`` counts the resets it has passed as done.

    :param interval: env steps between resets (>= 1)
    :param layers: linear layers to reset, counted from the output (>= 1), or None: the whole network
    :param verbose: 1: print each reset
    """

    def __init__(self, interval: int, layers: int | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        check_int("PeriodicResetCallback's interval", interval, minimum=1)
        if layers is not None:
            check_int("PeriodicResetCallback's layers (None: the whole network)", layers, minimum=1)
        self.interval = int(interval)
        self.layers = layers
        self.n_resets: int | None = None  # set when training starts, or by load_resume_state

    def _on_training_start(self) -> None:
        if self.n_resets is None:
            self.n_resets = self.num_timesteps // self.interval

    def _on_step(self) -> bool:
        assert self.n_resets is not None
        if self.num_timesteps >= (self.n_resets + 1) * self.interval:
            reset_q_network(self.model, self.layers)
            self.n_resets += 1
            self.logger.record("train/n_resets", self.n_resets)
            if self.verbose:
                print(f"PeriodicResetCallback: reset {self.layers or 'all'} layer(s) at {self.num_timesteps} steps")
        return True

    def resume_state(self) -> dict[str, Any]:
        """:return: the resets done (saved with each checkpoint)"""
        return {"n_resets": self.n_resets}

    def load_resume_state(self, state: dict[str, Any]) -> None:
        """:param state: a :meth:`resume_state`"""
        self.n_resets = state["n_resets"]
