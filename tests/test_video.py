"""``sb3-lex gif``: two tiny agents trained on Ant-v4 through ``sb3-lex train``, rendered side by side offscreen."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_lex.cli import main as cli_main
from sb3_lex.common.errors import CommandError
from sb3_lex.zoo.commands import train_main
from sb3_lex.zoo.gif import make_gif, resolve_agent

FAST = ["--eval-freq", "-1", "--num-threads", "1", "--verbose", "0", "--seed", "0"]
TINY = ["learning_starts:32", "buffer_size:200", "batch_size:8", "policy_kwargs:dict(net_arch=[16])"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A BinnedDQN (the env's own reward) and a LexDQN ([5FWD,HLT,CST]) run of 64 steps on Ant-v4."""
    logs = tmp_path_factory.mktemp("logs")
    for algo in ("binned_dqn", "lex_dqn"):
        train_main(["--algo", algo, "--env", "Ant-v4", "-f", str(logs), "-n", "64", *FAST, "-params", *TINY])
    return {algo: logs / algo / "Ant-v4_1" for algo in ("binned_dqn", "lex_dqn")}


# sb3_lex.zoo.gif.probe_gl without importing the package (torch): a fresh process per backend, as PyOpenGL's platform
# is chosen once per process
PROBE = """
import importlib, sys
try:
    context = importlib.import_module("mujoco." + sys.argv[1]).GLContext(8, 8)
    context.make_current()
    context.free()
    print("ok")
except Exception as error:
    print(type(error).__name__ + ": " + str(error).replace(chr(10), " "))
"""


@pytest.fixture(scope="module")
def gl() -> str:
    """The first MuJoCo offscreen GL backend that makes a context here (probed in a fresh process), else skip."""
    reasons = []
    for backend in ("egl", "osmesa"):
        result = subprocess.run([sys.executable, "-c", PROBE, backend], capture_output=True, text=True, timeout=120)
        answer = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else result.stderr.strip()[-300:]
        if answer == "ok":
            return backend
        reasons.append(f"{backend}: {answer}")
    pytest.skip("no MuJoCo offscreen GL backend works here (" + "; ".join(reasons) + ")")


def test_agents_are_found_from_run_folders_and_models(runs):
    scalar = resolve_agent(runs["binned_dqn"])
    assert (scalar.algo, scalar.env_id, scalar.label) == ("binned_dqn", "Ant-v4", "BinnedDQN [ENV]")
    assert scalar.model_path == runs["binned_dqn"] / "Ant-v4.zip"
    lex = resolve_agent(runs["lex_dqn"] / "Ant-v4.zip")
    assert (lex.algo, lex.run_folder, lex.label) == ("lex_dqn", runs["lex_dqn"], "LexDQN [5FWD,HLT,CST]")


def test_a_run_folder_gives_its_best_model_by_default(runs, tmp_path, monkeypatch):
    import shutil

    from sb3_lex.zoo import gif

    run = shutil.copytree(runs["binned_dqn"], tmp_path / "binned_dqn" / "Ant-v4_1")
    for name in ("best_model.zip", "rl_model_32_steps.zip"):
        shutil.copyfile(run / "Ant-v4.zip", run / name)
    assert resolve_agent(run).model_path == run / "best_model.zip"  # as the test phase, not the final <env>.zip
    assert resolve_agent(run, "final").model_path == run / "Ant-v4.zip"
    assert resolve_agent(run, "rl_model_32_steps.zip").model_path == run / "rl_model_32_steps.zip"
    assert resolve_agent(run / "Ant-v4.zip").model_path == run / "Ant-v4.zip"  # a model given is that model
    with pytest.raises(CommandError, match=r"--model: expected best or final, or the file name of a model \.zip"):
        resolve_agent(run, "latest")
    with pytest.raises(CommandError, match=r"has no rl_model_64_steps\.zip .*give one of its models: Ant-v4\.zip, best"):
        resolve_agent(run, "rl_model_64_steps.zip")
    given = []
    monkeypatch.setattr(gif, "make_gif", lambda agents, output, **kwargs: given.append(kwargs["model"]) or 1 / 0)
    for argv, model in (([], "best"), (["--model", "final"], "final")):
        with pytest.raises(ZeroDivisionError):
            gif.main([str(run), "-o", str(tmp_path / "a.gif"), *argv])
        assert given.pop() == model
    assert "(default: best)" in " ".join(gif.build_parser().format_help().split())


def test_two_agents_side_by_side(runs, gl, tmp_path):
    from PIL import Image

    out = tmp_path / "ant.gif"
    result = make_gif([runs["binned_dqn"], runs["lex_dqn"]], out, steps=6, every=2, size=(96, 72), gl=gl)
    assert (result.frames, result.size, result.panels) == (4, (96 * 2 + 4, 72), 2)  # t = 0, 2, 4, 6
    assert result.labels == ["BinnedDQN [ENV]", "LexDQN [5FWD,HLT,CST]"]
    assert all(moved is not None and abs(moved) < 5 for moved in result.forward)
    gif = Image.open(out)
    assert (gif.n_frames, gif.size, gif.info["duration"]) == (4, (196, 72), 100)  # --fps 10
    frames = []
    for index in range(gif.n_frames):
        gif.seek(index)
        frames.append(np.asarray(gif.convert("RGB"), dtype=np.float64))
    last = frames[-1]
    assert last[:, 96:100].min() > 230  # the white gap between the two panels
    for left in (0, 100):
        panel = last[:, left : left + 96]
        band, scene = panel[:22], panel[22:]
        assert band.mean() < 90 and band.max() > 200  # a dark band with a light label
        assert scene.std() > 15  # a rendered scene (the checkered floor, the ant), not a blank
    assert np.abs(frames[0][22:] - frames[-1][22:]).mean() > 0.5  # the ants move
    assert out.stat().st_size < 1_000_000


def test_gif_command_writes_an_mp4_with_labels(runs, gl, tmp_path, capsys):
    out = tmp_path / "ant.mp4"
    argv = ["gif", str(runs["binned_dqn"]), str(runs["lex_dqn"] / "Ant-v4.zip"), "-o", str(out), "--steps", "2",
            "--every", "1", "--size", "64x48", "--labels", "scalar", "lexicographic", "--gl", gl]  # fmt: skip
    assert cli_main(argv) == 0
    printed = capsys.readouterr().out
    assert f"{out}: 3 frames of 132x48" in printed and "scalar: ran every step" in printed and "lexicographic:" in printed
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_gif_command_errors(runs, tmp_path, capsys, monkeypatch):
    run = str(runs["binned_dqn"])
    cases = [
        ([str(tmp_path / "nowhere"), "-o", "a.gif"], "agent '" + str(tmp_path / "nowhere") + "': no such file or folder"),
        ([str(tmp_path), "-o", "a.gif"], "is not a run folder of sb3-lex train or sb3-lex benchmark"),
        ([str(runs["binned_dqn"] / "run.json"), "-o", "a.gif"], "a file that is not a model .zip"),
        ([run, "-o", str(tmp_path / "a.png")], "the output must end in .gif or .mp4"),
        ([run, run, "-o", "a.gif", "--labels", "one"], "--labels: 1 labels for 2 agents"),
        ([run, "-o", "a.gif", "--size", "10x10"], "--size '10x10': expected WIDTHxHEIGHT"),
        ([run, "-o", "a.gif", "--steps", "0"], "--steps and --every must be >= 1"),
    ]
    for argv, message in cases:
        assert cli_main(["gif", *argv]) == 2, argv
        assert message in capsys.readouterr().err, argv
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    assert cli_main(["gif", run, "-o", str(tmp_path / "a.gif")]) == 2
    assert "unknown GL backend 'vulkan'; MUJOCO_GL / --gl must be one of egl, osmesa, glfw" in capsys.readouterr().err
    with pytest.raises(CommandError, match="unknown GL backend 'vulkan'"):
        make_gif([run], tmp_path / "a.gif", gl="vulkan")
    assert not list(tmp_path.glob("*.gif"))


def test_a_damaged_model_is_a_message(runs, gl, tmp_path):
    import shutil

    run = shutil.copytree(runs["lex_dqn"], tmp_path / "lex_dqn" / "Ant-v4_1")
    (run / "Ant-v4.zip").write_bytes(b"not a zip file")
    with pytest.raises(CommandError, match=r"Ant-v4\.zip: cannot load it as lex_dqn on Ant-v4"):
        make_gif([run], tmp_path / "a.gif", steps=2, size=(64, 48), gl=gl)
