"""
``sb3-lex gif``: a short GIF (or MP4) of trained agents side by side, each greedy, each in a panel with its name.

::

    MUJOCO_GL=egl sb3-lex gif runs/main/scalar_5FWD_HLT_CST__s0 runs/main/lex_5FWD-HLT-CST__s0 \\
        -o docs/_static/ant_walking.gif --labels "BinnedDQN 5FWD+HLT+CST" "LexDQN [5FWD,HLT,CST]" --steps 300

(the main job's runs, ``sb3-lex benchmark main -o runs/main``). Written below a folder the report reads (``-o
runs/main/ant_walking.gif``), the GIF is on the report's page too.

Each agent is a run folder of ``sb3-lex train`` (rl_zoo3's ``logs/<algo>/<env>_<n>/``) or of ``sb3-lex benchmark``
(``runs/<grid>/<point>__s<seed>/``), or a model ``.zip`` inside one (``rl_model_<N>_steps.zip``, ...). A run folder
gives its best model, ``best_model.zip``, as the test phase does (its final ``<env>.zip`` when it has none: a run
without evaluations); ``--model final`` takes the final ``<env>.zip``, ``--model NAME.zip`` that file of each run
folder. The env is built as ``sb3-lex enjoy`` builds it: the run's
``<env>/config.yml`` (its ``env_wrapper``: ``MultiDiscreteToBox`` and the reward wrapper), its ``args.yml`` env
kwargs, its saved ``VecNormalize`` statistics; the model is loaded without its replay buffer.

MuJoCo envs render offscreen: ``--gl egl`` (EGL: a GPU, or Mesa's software EGL on a CPU) or ``--gl osmesa``
(OSMesa, CPU), which sets ``MUJOCO_GL``; the default is ``$MUJOCO_GL``, else ``egl``. The camera follows the
agent's root body (``--camera fixed``: the env's own camera). An agent whose episode ends (a fall, the time limit)
keeps its last frame, its label saying at which step it ended.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import zipfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_lex.common.errors import CommandError
from sb3_lex.common.naming import read_run_record

__all__ = [
    "GL_BACKENDS",
    "Agent",
    "GifResult",
    "build_parser",
    "main",
    "make_gif",
    "probe_gl",
    "resolve_agent",
]

#: the values of ``--gl`` / ``MUJOCO_GL`` that render offscreen
GL_BACKENDS = ("egl", "osmesa", "glfw")
OUTPUT_SUFFIXES = (".gif", ".mp4")
_LABEL_BAND = 22  # pixels of the label band at the top of each panel
_GAP = 4  # pixels between panels


@dataclass(frozen=True)
class Agent:
    """
    One trained agent, found from a run folder or a model file.

    :param model_path: the model ``.zip``
    :param run_folder: its run folder
    :param algo: the algorithm (``binned_dqn``, ``lex_dqn``, an SB3 name)
    :param env_id: the env id
    :param label: the panel's default label: the algorithm and the reward tags (``LexDQN [HLT,5FWD,CST]``,
        ``BinnedDQN [ENV]``)
    """

    model_path: Path
    run_folder: Path
    algo: str
    env_id: str
    label: str


@dataclass(frozen=True)
class GifResult:
    """
    What :func:`make_gif` wrote.

    :param path: the output file
    :param frames: frames written
    :param size: (width, height) of a frame, all panels
    :param panels: number of panels (agents)
    :param labels: the panels' labels, left to right
    :param ended: per agent, the step its episode ended at (None: it ran every step)
    :param forward: per agent, how far its root body moved along x (metres; None: not a MuJoCo env)
    """

    path: Path
    frames: int
    size: tuple[int, int]
    panels: int
    labels: list[str]
    ended: list[int | None]
    forward: list[float | None]


# --- finding agents -------------------------------------------------------------------------------------------------


def _env_folders(run: Path) -> list[Path]:
    """rl_zoo3 keeps a run's hyperparameters in ``<run>/<env>/config.yml``."""
    return sorted(p.parent for p in run.glob("*/config.yml") if p.is_file())


def _read_record(run: Path) -> dict[str, Any]:
    """The run's ``run.json`` (:func:`~sb3_lex.common.naming.read_run_record`), empty when it has none (rl_zoo3's own runs)."""
    try:
        record = read_run_record(run)
    except FileNotFoundError:
        return {}
    except (ValueError, OSError) as error:
        raise CommandError(f"{run / 'run.json'}: not a readable run record ({error})") from None
    return record if isinstance(record, dict) else {}


def _model_of(run: Path, env_id: str, model: str, given: str) -> Path:
    """The model of a run folder that ``--model`` names (see :func:`resolve_agent`)."""
    from sb3_lex.evaluation.test_phase import NoModelError, find_model

    try:
        return find_model(run, env_id, model)
    except ValueError as error:
        raise CommandError(f"--model: {error}") from None
    except NoModelError as error:
        models = sorted(p.name for p in run.glob("*.zip"))
        others = f"; give one of its models: {', '.join(models)}" if models else " (and no other .zip)"
        raise CommandError(f"agent {given!r}: {error}{others}") from None


def resolve_agent(path: str | os.PathLike[str], model: str = "best") -> Agent:
    """
    Find the model, the algorithm and the env of an agent.

    :param path: a run folder (``run.json`` and/or ``<env>/config.yml``, ``<env>.zip``), or a model ``.zip`` in one
    :param model: which model of a run folder: ``"best"`` (``best_model.zip``, as the test phase; the final
        ``<env>.zip`` when the run has none), ``"final"`` (``<env>.zip``), or the name of a ``.zip`` in the folder;
        a ``path`` that is a model ``.zip`` is that model
    :return: the agent
    :raises CommandError: naming the path and what is missing (no such path, not a run folder, no model, an algorithm
        that cannot be told)
    """
    from rl_zoo3.utils import ALGOS

    from sb3_lex.zoo.registration import register

    register()
    given = Path(path)
    if not given.exists():
        raise CommandError(f"agent {str(path)!r}: no such file or folder (give a run folder or a model .zip in one)")
    if given.is_file() and given.suffix != ".zip":
        raise CommandError(f"agent {str(path)!r}: a file that is not a model .zip (give a run folder or a model .zip)")
    run = given.parent if given.is_file() else given
    record = _read_record(run)
    env_folders = _env_folders(run)
    env_id = record.get("env") if isinstance(record.get("env"), str) else None
    if env_id is None and len(env_folders) == 1:
        env_id = env_folders[0].name
    if env_id is None:
        raise CommandError(
            f"agent {str(path)!r}: {run} is not a run folder of sb3-lex train or sb3-lex benchmark (no run.json with an"
            f" env, {'several' if env_folders else 'no'} <env>/config.yml)"
        )
    import gymnasium as gym

    if env_id not in gym.registry:
        raise CommandError(f"agent {str(path)!r}: its env {env_id!r} is not registered with gymnasium here")
    if not (run / env_id).is_dir():
        raise CommandError(f"agent {str(path)!r}: {run} has no {env_id}/ folder (its config.yml and normalisation)")
    algo = record.get("algo") if isinstance(record.get("algo"), str) else None
    if algo is None and run.parent.name in ALGOS:  # rl_zoo3's <folder>/<algo>/<env>_<n>/
        algo = run.parent.name
    if algo is None or algo not in ALGOS:
        raise CommandError(
            f"agent {str(path)!r}: cannot tell its algorithm ({algo!r}; run.json has no known 'algo' and the folder is not"
            f" under <algo>/); algorithms: {', '.join(sorted(ALGOS))}"
        )
    model_path = given if given.is_file() else _model_of(run, env_id, model, str(path))
    algo_name = getattr(ALGOS[algo], "__name__", algo)
    tags = record.get("tags") if isinstance(record.get("tags"), dict) else {}
    reward = tags.get("reward") or record.get("objectives")  # "[5FWD,HLT,CST]", "[ENV]" (the env's own reward)
    label = f"{algo_name} {reward}" if isinstance(reward, str) and reward else algo_name
    return Agent(model_path, run, algo, env_id, label)


# --- the GL backend -------------------------------------------------------------------------------------------------


def probe_gl(backend: str) -> str | None:
    """
    Check that a MuJoCo offscreen GL backend can make a context here.

    :param backend: one of :data:`GL_BACKENDS`
    :return: None when it works, else why not (the error)
    :raises CommandError: for a backend that is not one of :data:`GL_BACKENDS`
    """
    if backend not in GL_BACKENDS:
        raise CommandError(f"unknown GL backend {backend!r}; MUJOCO_GL / --gl must be one of {', '.join(GL_BACKENDS)}")
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None  # a context that failed half-made complains when it is collected
    try:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            elif backend == "osmesa":
                from mujoco.osmesa import GLContext
            else:
                from mujoco.glfw import GLContext
            context = GLContext(8, 8)
            context.make_current()
            context.free()
            problem = None
        except Exception as error:  # ImportError, RuntimeError, OpenGL's NullFunctionError, GLError...
            problem = f"{type(error).__name__}: {error}".strip()
        gc.collect()
    finally:
        sys.unraisablehook = hook
    return problem


@contextmanager
def _gl_backend(backend: str) -> Iterator[None]:
    previous = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = backend
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MUJOCO_GL", None)
        else:
            os.environ["MUJOCO_GL"] = previous


# --- the env and the model, as sb3-lex enjoy builds them ------------------------------------------------------------


def _is_mujoco(env_id: str) -> bool:
    import gymnasium as gym

    entry_point = gym.spec(env_id).entry_point
    module = entry_point if isinstance(entry_point, str) else getattr(entry_point, "__module__", "")
    return "mujoco" in str(module)


def _env_kwargs(agent: Agent, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """rl_zoo3 enjoy's env kwargs: the config's, then those of the command line it recorded in ``args.yml``."""
    import yaml

    kwargs: dict[str, Any] = dict(hyperparams.pop("env_kwargs", None) or {})
    args_path = agent.run_folder / agent.env_id / "args.yml"
    if args_path.is_file():
        with open(args_path, encoding="utf-8") as file:
            loaded = yaml.load(file, Loader=yaml.UnsafeLoader)  # rl_zoo3's own file, read as rl_zoo3 enjoy reads it
        if isinstance(loaded, dict) and loaded.get("env_kwargs"):
            kwargs.update(loaded["env_kwargs"])
    return kwargs


def _build(agent: Agent, seed: int, width: int, height: int) -> tuple[Any, Any]:
    """:return: the VecEnv (one env, ``render_mode="rgb_array"``) and the model, as ``sb3-lex enjoy`` builds them"""
    from rl_zoo3.utils import ALGOS, create_test_env, get_saved_hyperparams

    from sb3_lex.zoo.commands import _replay_algos

    hyperparams, stats_path = get_saved_hyperparams(str(agent.run_folder / agent.env_id))
    env_kwargs = _env_kwargs(agent, hyperparams)
    env_kwargs["render_mode"] = "rgb_array"
    if _is_mujoco(agent.env_id):
        env_kwargs.update(width=width, height=height)
    env = create_test_env(
        agent.env_id,
        n_envs=1,
        stats_path=stats_path,
        seed=seed,
        log_dir=None,
        should_render=False,
        hyperparams=hyperparams,
        env_kwargs=env_kwargs,
    )
    custom_objects = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}  # as rl_zoo3 enjoy
    with _replay_algos():
        try:
            model = ALGOS[agent.algo].load(str(agent.model_path), env=env, custom_objects=custom_objects, device="cpu")
        except (ValueError, KeyError, RuntimeError, EOFError, zipfile.BadZipFile) as error:  # spaces, a damaged file
            env.close()
            why = f"cannot load it as {agent.algo} on {agent.env_id}: {error}"
            raise CommandError(f"agent {agent.model_path}: {why}") from None
    return env, model


def _mujoco_env(env: Any) -> Any:
    """:return: the MuJoCo env below a one-env VecEnv (and its VecNormalize), None for another env"""
    envs = getattr(env.unwrapped, "envs", [])  # env.unwrapped: the DummyVecEnv below VecNormalize
    base = envs[0].unwrapped if envs else None
    return base if hasattr(base, "mujoco_renderer") and hasattr(base, "data") else None


class _FollowCamera:
    """The free camera of a MuJoCo env, kept looking at its root body (body 1) at every frame."""

    def __init__(self, mujoco_env: Any) -> None:
        self.mujoco_env = mujoco_env

    def update(self) -> None:
        renderer = self.mujoco_env.mujoco_renderer
        target = np.array(self.mujoco_env.data.xpos[1], dtype=np.float64)
        viewer = getattr(renderer, "viewer", None)
        if viewer is not None:
            viewer.cam.lookat[:] = target
        else:  # the viewer is made at the first render, with these camera settings
            renderer.default_cam_config = {**(renderer.default_cam_config or {}), "lookat": target}


def _frame(env: Any, camera: _FollowCamera | None, size: tuple[int, int]) -> np.ndarray:
    from PIL import Image

    if camera is not None:
        camera.update()
    image = env.get_images()[0]
    if image is None:
        raise CommandError("the env rendered no image (render_mode='rgb_array' is not supported by it)")
    frame = np.asarray(image, dtype=np.uint8)[..., :3]
    if frame.shape[1::-1] != size:
        frame = np.asarray(Image.fromarray(frame).resize(size, Image.BILINEAR))
    return frame


# --- drawing ----------------------------------------------------------------------------------------------------------


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # a Pillow without FreeType
        return ImageFont.load_default()


def _labelled(frame: np.ndarray, label: str, note: str, font: Any) -> np.ndarray:
    """The frame under a dark band with the label on the left and the note (the step) on the right."""
    from PIL import Image, ImageDraw

    image = Image.new("RGB", (frame.shape[1], frame.shape[0] + _LABEL_BAND), (20, 20, 20))
    image.paste(Image.fromarray(frame), (0, _LABEL_BAND))
    draw = ImageDraw.Draw(image)
    note_width = draw.textlength(note, font=font) if note else 0
    text = label
    while text and draw.textlength(text, font=font) > image.width - note_width - 14:
        text = text[:-2] + "\u2026" if len(text) > 1 else ""
    draw.text((5, 4), text, fill=(255, 255, 255), font=font)
    if note:
        draw.text((image.width - note_width - 5, 4), note, fill=(200, 200, 200), font=font)
    return np.asarray(image)


def _compose(panels: Sequence[np.ndarray]) -> np.ndarray:
    height = panels[0].shape[0]
    gap = np.full((height, _GAP, 3), 255, dtype=np.uint8)
    parts: list[np.ndarray] = []
    for i, panel in enumerate(panels):
        if i:
            parts.append(gap)
        parts.append(panel)
    return np.concatenate(parts, axis=1)


def _write(path: Path, frames: Sequence[np.ndarray], fps: float) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".mp4":
        from moviepy import ImageSequenceClip  # what SB3's VecVideoRecorder (sb3-lex record-video) writes with

        even = [np.pad(f, ((0, f.shape[0] % 2), (0, f.shape[1] % 2), (0, 0)), mode="edge") for f in frames]
        clip = ImageSequenceClip(even, fps=fps)
        clip.write_videofile(str(path), codec="libx264", audio=False, logger=None)
        clip.close()
        return
    # one palette for every frame (from a few frames spread over the clip) and no dithering: a small GIF
    sample = np.concatenate([frames[i] for i in np.linspace(0, len(frames) - 1, min(len(frames), 8)).astype(int)], axis=0)
    palette = Image.fromarray(sample).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=max(20, round(1000 / fps)),
        loop=0,
        optimize=False,
        disposal=1,
    )


# --- the command ------------------------------------------------------------------------------------------------------


def _parse_size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit() or int(width) < 16 or int(height) < 16:
        raise CommandError(f"--size {text!r}: expected WIDTHxHEIGHT of at least 16x16 pixels, e.g. 320x240")
    return int(width), int(height)


def make_gif(
    agents: Sequence[str | os.PathLike[str] | Agent],
    output: str | os.PathLike[str],
    *,
    labels: Sequence[str] | None = None,
    steps: int = 300,
    every: int = 2,
    fps: float = 10.0,
    size: tuple[int, int] = (320, 240),
    seed: int = 0,
    gl: str | None = None,
    camera: str = "follow",
    model: str = "best",
) -> GifResult:
    """
    Play each agent greedily for ``steps`` steps from the same seed and write their frames side by side.

    :param agents: run folders or model ``.zip`` files (see :func:`resolve_agent`), or agents
    :param output: the ``.gif`` or ``.mp4`` to write
    :param labels: one label per agent (default: its algorithm and objectives, ``LexDQN [HLT,5FWD,CST]``)
    :param steps: env steps per agent
    :param every: keep one frame every ``every`` steps
    :param fps: frames per second of the output (Ant-v4 runs 20 steps a second: ``every=2, fps=10`` is real time)
    :param size: (width, height) of one panel, the label band included
    :param seed: the env seed (the same for every agent)
    :param gl: the MuJoCo GL backend, one of :data:`GL_BACKENDS` (default: ``$MUJOCO_GL``, else ``egl``)
    :param camera: ``"follow"`` (the camera looks at the agent's root body) or ``"fixed"`` (the env's camera)
    :param model: the model of each run folder: ``"best"``, ``"final"`` or a zip's name (see :func:`resolve_agent`)
    :return: what was written
    :raises CommandError: for a bad agent path, label count, number, size, output suffix, camera, model or GL backend,
        or a backend that cannot render here
    """
    if not agents:
        raise CommandError("give at least one agent (a run folder or a model .zip)")
    out = Path(output)
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise CommandError(f"-o {str(output)!r}: the output must end in {' or '.join(OUTPUT_SUFFIXES)}")
    out = out.with_suffix(out.suffix.lower())
    if labels is not None and len(labels) != len(agents):
        raise CommandError(f"--labels: {len(labels)} labels for {len(agents)} agents; give one label per agent")
    if steps < 1 or every < 1 or not (fps > 0 and math.isfinite(fps)):
        raise CommandError(f"--steps and --every must be >= 1 and --fps > 0, got {steps}, {every} and {fps}")
    if camera not in ("follow", "fixed"):
        raise CommandError(f"--camera {camera!r}: expected follow or fixed")
    width, height = size
    if width < 16 or height < 16 + _LABEL_BAND:
        raise CommandError(f"size {width}x{height}: a panel needs at least 16x{16 + _LABEL_BAND} pixels")
    resolved = [agent if isinstance(agent, Agent) else resolve_agent(agent, model) for agent in agents]
    backend = gl or os.environ.get("MUJOCO_GL") or "egl"
    needs_gl = any(_is_mujoco(agent.env_id) for agent in resolved)
    if needs_gl:
        problem = probe_gl(backend)
        if problem is not None:
            others = [b for b in GL_BACKENDS if b != backend]
            raise CommandError(
                f"MUJOCO_GL={backend} cannot render here ({problem}); try --gl {' or --gl '.join(others)}", exit_code=1
            )
    elif backend not in GL_BACKENDS:
        raise CommandError(f"unknown GL backend {backend!r}; MUJOCO_GL / --gl must be one of {', '.join(GL_BACKENDS)}")
    names = list(labels) if labels is not None else [agent.label for agent in resolved]
    font = _font(13)
    panel_size = (width, height - _LABEL_BAND)
    columns: list[list[np.ndarray]] = []
    ended: list[int | None] = []
    forward: list[float | None] = []
    with _gl_backend(backend):
        for agent, name in zip(resolved, names, strict=True):
            frames, end, moved = _play(agent, name, steps, every, seed, panel_size, camera, font)
            columns.append(frames)
            ended.append(end)
            forward.append(moved)
    frames = [_compose(panels) for panels in zip(*columns, strict=True)]
    _write(out, frames, fps)
    return GifResult(out, len(frames), (frames[0].shape[1], frames[0].shape[0]), len(resolved), names, ended, forward)


def _play(
    agent: Agent, name: str, steps: int, every: int, seed: int, size: tuple[int, int], camera: str, font: Any
) -> tuple[list[np.ndarray], int | None, float | None]:
    """One agent's panel frames (one every ``every`` steps, the first before any step), the step its episode ended at,
    and how far its root body moved along x."""
    env, model = _build(agent, seed, *size)
    try:
        mujoco_env = _mujoco_env(env)
        follow = _FollowCamera(mujoco_env) if camera == "follow" and mujoco_env is not None else None
        obs = env.reset()
        start_x = float(mujoco_env.data.xpos[1][0]) if mujoco_env is not None else None
        x = start_x
        try:
            last = _frame(env, follow, size)
        except CommandError:
            raise
        except Exception as error:  # the GL context fails at the first render
            raise CommandError(f"rendering {agent.env_id} failed: {type(error).__name__}: {error}", exit_code=1) from None
        frames = [_labelled(last, name, "t=0", font)]
        end: int | None = None
        for step in range(1, steps + 1):
            if end is None:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, dones, _ = env.step(action)
                if dones[0]:
                    end = step  # the env has reset: the panel keeps the frame before the end
                else:
                    last = _frame(env, follow, size)
                    x = float(mujoco_env.data.xpos[1][0]) if mujoco_env is not None else None
            if step % every == 0:
                note = f"t={step}" if end is None else f"ended at t={end}"
                frames.append(_labelled(last, name, note, font))
        moved = x - start_x if x is not None and start_x is not None else None
        return frames, end, moved
    finally:
        env.close()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sb3-lex gif``."""
    parser = argparse.ArgumentParser(
        prog="sb3-lex gif",
        description="A short GIF (or MP4) of trained agents side by side, each greedy from the same seed, each panel "
        "labelled. MuJoCo envs render offscreen with --gl egl (GPU, or Mesa's software EGL) or osmesa.",
        epilog="example (the main job's runs): sb3-lex gif runs/main/scalar_5FWD_HLT_CST__s0 runs/main/lex_5FWD-HLT-CST__s0 "
        '-o docs/_static/ant_walking.gif --labels "BinnedDQN 5FWD+HLT+CST" "LexDQN [5FWD,HLT,CST]" --steps 300',
    )
    parser.add_argument(
        "agents", nargs="+", metavar="RUN_OR_MODEL", help="run folders of sb3-lex train / benchmark, or model .zip in them"
    )
    parser.add_argument(
        "--model",
        default="best",
        metavar="best|final|NAME.zip",
        help="the model of each run folder: best (best_model.zip, as the test phase; <env>.zip when the run has none), "
        "final (<env>.zip) or NAME.zip, that file of the folder (default: best); an agent given as a .zip is that model",
    )
    parser.add_argument("-o", "--output", required=True, help="the .gif (or .mp4) to write (required)")
    parser.add_argument("--labels", nargs="+", default=None, help="one label per agent (default: algorithm and objectives)")
    parser.add_argument("--steps", type=int, default=300, help="env steps per agent (default 300)")
    parser.add_argument("--every", type=int, default=2, help="keep one frame every N steps (default 2)")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10: real time on Ant)")
    parser.add_argument("--size", default="320x240", help="WIDTHxHEIGHT of one panel, label included (default 320x240)")
    parser.add_argument("--seed", type=int, default=0, help="env seed, the same for every agent (default 0)")
    parser.add_argument(
        "--gl", default=None, choices=GL_BACKENDS, help="MuJoCo offscreen GL backend (default: $MUJOCO_GL, else egl)"
    )
    parser.add_argument(
        "--camera", default="follow", choices=("follow", "fixed"), help="follow the agent (default) or the env's camera"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """
    ``sb3-lex gif``.

    :param argv: the arguments after ``gif`` (None: ``sys.argv[1:]``)
    :return: 0 when the file is written
    :raises CommandError: for bad input (a message and exit status 2) or a GL backend that cannot render (1)
    """
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    result = make_gif(
        args.agents,
        args.output,
        labels=args.labels,
        steps=args.steps,
        every=args.every,
        fps=args.fps,
        size=_parse_size(args.size),
        seed=args.seed,
        gl=args.gl,
        camera=args.camera,
        model=args.model,
    )
    parts = []
    for label, end, moved in zip(result.labels, result.ended, result.forward, strict=True):
        episode = "ran every step" if end is None else f"episode ended at step {end}"
        parts.append(f"{label}: {episode}" + (f", moved {moved:+.1f} m along x" if moved is not None else ""))
    size_mb = result.path.stat().st_size / 1e6
    print(f"{result.path}: {result.frames} frames of {result.size[0]}x{result.size[1]} ({size_mb:.1f} MB); {'; '.join(parts)}")
    return 0
