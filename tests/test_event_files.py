"""
TensorBoard event files of a resumed run: cut at the checkpoint's step (what the killed attempt logged after it is
dropped, a record the kill cut short too), and TensorBoard's ``purge_step`` honoured by the report's reader.
"""

from pathlib import Path

import numpy as np
from torch.utils.tensorboard import SummaryWriter

from sb3_lex.analysis.load import load_run, read_event_file
from sb3_lex.common.event_files import session_start_steps, truncate_event_files


def _write(folder: Path, steps: range, purge_step: int | None = None, value: float = 0.0) -> Path:
    with SummaryWriter(str(folder), purge_step=purge_step) as writer:
        path = Path(writer.file_writer.event_writer._file_name)
        for step in steps:
            writer.add_scalar("episode/reward", value + step, step)
    return path


def test_event_files_are_cut_at_a_step(tmp_path: Path) -> None:
    killed = _write(tmp_path, range(1, 11))
    killed.write_bytes(killed.read_bytes()[:-7])  # the kill cut the last record short
    later = _write(tmp_path, range(8, 11))  # only steps after the cut: nothing of it is kept
    (cut_killed, cut_later) = truncate_event_files(tmp_path, 5)
    assert (cut_killed.path, cut_killed.kept, cut_killed.dropped) == (killed, 6, 4)  # the file version, steps 1-5
    assert "cut" in cut_killed.damage and cut_later.removed and not later.exists()
    contents = read_event_file(killed)
    assert contents.problem is None and contents.scalars["episode/reward"].steps.tolist() == [1, 2, 3, 4, 5]
    assert truncate_event_files(tmp_path, 5) == []  # nothing left to cut: the file is not rewritten
    assert truncate_event_files(tmp_path / "nowhere", 5) == []


def test_the_reader_honours_purge_step(tmp_path: Path) -> None:
    # an attempt killed after step 10 that had a checkpoint at 5, resumed with SummaryWriter(purge_step=6)
    first = _write(tmp_path / "LexDQN_1", range(1, 11), value=0.0)
    second = _write(tmp_path / "LexDQN_1", range(6, 13), purge_step=6, value=100.0)
    other = _write(tmp_path / "test_phase", range(20, 21))  # another TensorBoard run of the run folder: not purged
    assert session_start_steps(second) == [6] and session_start_steps(first) == []
    run = load_run(tmp_path, [first, second, other])
    curve = run.scalars["episode/reward"]
    assert curve.steps.tolist() == [*range(1, 6), *range(6, 13), 20]
    np.testing.assert_array_equal(curve.values[:5], np.arange(1, 6))
    np.testing.assert_array_equal(curve.values[5:12], 100.0 + np.arange(6, 13))
    (purged,) = [problem for problem in run.problems if problem.kind == "purged values"]
    assert purged.path == str(first) and "5 values at step 6 or later" in purged.message
