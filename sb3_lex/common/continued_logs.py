"""
The logs a resumed run continues, so that they read as those of the run that was never killed:

- :func:`continue_tensorboard_run`: the TensorBoard run's event files cut at the checkpoint's step (what the killed
  attempt logged after it is dropped, see :func:`~sb3_lex.common.event_files.truncate_event_files`) and a writer
  with ``purge_step`` (:class:`ContinuedTensorBoardOutputFormat`: a TensorBoard that is running drops those values
  too);
- :func:`truncate_monitor_file`: a ``Monitor`` file cut at the checkpoint's step, so that the resumed run appends its
  episodes to the run's own.
"""

import csv
import json
import os
import zipfile
from pathlib import Path

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat, configure
from stable_baselines3.common.utils import get_latest_run_id
from torch.utils.tensorboard import SummaryWriter

from sb3_lex.common.event_files import TruncatedEventFile, truncate_event_files

__all__ = [
    "ContinuedTensorBoardOutputFormat",
    "continue_tensorboard_run",
    "saved_num_timesteps",
    "truncate_monitor_file",
]


class ContinuedTensorBoardOutputFormat(TensorBoardOutputFormat):
    """
    SB3's TensorBoard output whose ``SummaryWriter`` has a ``purge_step``: TensorBoard drops what the folder's earlier
    event files hold at that step or later (the values an attempt that was killed logged after its checkpoint).

    :param folder: the TensorBoard run folder
    :param purge_step: the first step of the continued run (the checkpoint's step + 1)
    """

    def __init__(self, folder: str, purge_step: int) -> None:
        # SB3's __init__ opens SummaryWriter(folder) without a purge_step: open the writer here instead
        self.writer = SummaryWriter(log_dir=folder, purge_step=purge_step)
        self._is_closed = False


def continue_tensorboard_run(model: BaseAlgorithm, tb_log_name: str) -> list[TruncatedEventFile] | None:
    """
    Prepare the TensorBoard run that ``model.learn(..., reset_num_timesteps=False)`` continues (SB3's newest
    ``<tensorboard_log>/<tb_log_name>_<n>``): cut its event files at ``model.num_timesteps`` and give the model a
    logger whose writer has ``purge_step=num_timesteps + 1`` (the outputs SB3 would configure, otherwise the same).

    :param model: the model about to continue
    :param tb_log_name: the ``tb_log_name`` of its ``learn``
    :return: what was cut, None when the model logs no TensorBoard or has a logger of its own (left as it is)
    """
    if model.tensorboard_log is None or model._custom_logger:
        return None
    folder = os.path.join(model.tensorboard_log, f"{tb_log_name}_{get_latest_run_id(model.tensorboard_log, tb_log_name)}")
    truncated = truncate_event_files(folder, model.num_timesteps)
    logger: Logger = configure(folder, ["stdout"] if model.verbose >= 1 else [])
    logger.output_formats.append(ContinuedTensorBoardOutputFormat(folder, model.num_timesteps + 1))
    model.set_logger(logger)
    if model.verbose >= 1:
        print(f"Logging to {folder} (continued at step {model.num_timesteps})")
        for cut in truncated:
            what = "removed" if cut.removed else f"kept {cut.kept} records"
            damage = f", and what follows the damage ({cut.damage})" if cut.damage else ""
            print(f"  {cut.path.name}: dropped {cut.dropped} records after step {model.num_timesteps}{damage}; {what}")
    return truncated


def truncate_monitor_file(path: str | os.PathLike, env_steps: int) -> tuple[int, int, float | None]:
    """
    Cut SB3's ``Monitor`` file (``<rank>.monitor.csv``) of an attempt that was killed at a checkpoint: keep the
    episodes that ended by ``env_steps`` steps of this env (the lengths ``l`` summed), drop the later ones and a line
    the kill cut short, so that the resumed run appends its episodes to the run's own.

    :param path: the Monitor file
    :param env_steps: the checkpoint's steps of this env (``num_timesteps // n_envs``)
    :return: the episodes kept, the lines dropped, and the ``t_start`` of the file's header (None when unreadable)
    """
    path = Path(path)
    lines = path.read_text().splitlines(keepends=True)
    if len(lines) < 2 or not lines[0].startswith("#"):
        return 0, 0, None
    try:
        t_start = float(json.loads(lines[0][1:])["t_start"])
    except (ValueError, KeyError, TypeError):
        t_start = None
    columns = next(csv.reader([lines[1]]))
    if "l" not in columns:
        return 0, 0, t_start
    length_column, kept, total = columns.index("l"), lines[:2], 0
    for line in lines[2:]:
        row = next(csv.reader([line]), [])
        if not line.endswith("\n") or len(row) != len(columns):
            break  # a line the kill cut short
        try:
            total += int(float(row[length_column]))
        except ValueError:
            break
        if total > env_steps:
            break
        kept.append(line)
    dropped = len(lines) - len(kept)
    if dropped:
        temporary = path.with_name(path.name + ".tmp")
        temporary.write_text("".join(kept))
        os.replace(temporary, path)  # a kill now leaves the whole file or the cut one
    return len(kept) - 2, dropped, t_start


def saved_num_timesteps(model_path: str | os.PathLike) -> int:
    """
    :param model_path: a model's zip (SB3's ``save``)
    :return: its ``num_timesteps`` (read from the zip's ``data``, without loading the model)
    """
    with zipfile.ZipFile(model_path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])
