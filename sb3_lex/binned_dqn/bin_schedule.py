"""
Coarse-to-fine bins (Growing Q-Networks: Seyde et al., 2024), a schedule on ``num_timesteps``: from env step
``step`` on, each action dimension uses ``bins`` of its bins, evenly spaced with both ends. On Ant, 3 of the 7 bins
for the first 50k steps gave a steadier gait over three seeds (benchmarks/RESULTS.md, "GB3-7").
"""

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

BinStages = Sequence[tuple[int, int]]


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


class BinSchedule:
    """
    ``[(step, bins), ...]``: steps start at 0 and rise, bins start at >= 2 and rise (e.g. ``[(0, 3), (50_000, 7)]``).

    :param stages: the (env step, bins) pairs
    :raises ValueError: naming what is wrong with them
    """

    def __init__(self, stages: BinStages) -> None:
        pairs = list(stages) if isinstance(stages, Sequence) and not isinstance(stages, str) else None
        if not pairs or not all(isinstance(pair, Sequence) and len(pair) == 2 and all(map(_is_int, pair)) for pair in pairs):
            raise ValueError(f"bin_schedule must be None or a non-empty list of (env step, bins) int pairs, got {stages!r}")
        steps, bins = [int(step) for step, _ in pairs], [int(n) for _, n in pairs]
        rising = all(b > a for a, b in itertools.pairwise(steps)) and all(b > a for a, b in itertools.pairwise(bins))
        if steps[0] != 0 or bins[0] < 2 or not rising:
            raise ValueError(f"bin_schedule's steps must start at 0 and rise, its bins start at >= 2 and rise, got {stages!r}")
        self.stages = list(zip(steps, bins, strict=True))

    def check_bins(self, bins_per_dimension: np.ndarray) -> None:
        """:raises ValueError: unless every dimension has the schedule's final bins, and each stage's grid is on them"""
        finest = int(bins_per_dimension[0])
        if np.any(bins_per_dimension != finest):
            raise ValueError(f"bin_schedule needs equal bins per dimension, got {bins_per_dimension.tolist()}")
        if self.stages[-1][1] != finest or any((finest - 1) % (bins - 1) for _, bins in self.stages):
            raise ValueError(
                f"bin_schedule {self.stages} must end at the action space's {finest} bins, and bins - 1 must divide "
                f"{finest - 1} at every stage"
            )

    def stride(self, num_timesteps: int) -> int:
        """:return: the step between the bins in use at ``num_timesteps`` (1: all of them)"""
        finest = self.stages[-1][1]
        bins = next(bins for step, bins in reversed(self.stages) if step <= num_timesteps)
        return (finest - 1) // (bins - 1)

    def next_change(self, num_timesteps: int) -> int | None:
        """:return: the env step of the next stage after ``num_timesteps`` (None: the last stage has begun)"""
        return next((step for step, _ in self.stages if step > num_timesteps), None)
