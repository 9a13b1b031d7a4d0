"""
Executors: who runs the runs. Each gives every run to :func:`~sb3_lex.benchmark.execute.execute_run` (which starts
the run's training process) and calls ``on_result`` as runs end.

- :class:`LocalExecutor`: ``workers`` runs at a time on this machine (a training process each, one torch thread
  each, so N workers use N cores).
- :class:`RayExecutor`: every run a Ray task with its CPU request, retried when the worker that runs it dies (it
  then resumes from its checkpoint), on an existing cluster (``address``) or on a local Ray it starts itself,
  listening on localhost only, its dashboard off unless asked for.
"""

import contextlib
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

from sb3_lex.benchmark.execute import RunResult, execute_run, mark_failed
from sb3_lex.benchmark.runs import BenchmarkError, BenchmarkRun

ResultCallback = Callable[[RunResult], None]
#: Ray's switch between a single-node Ray on localhost ("0") and one that other machines can join
LOCAL_ONLY_ENV_VAR = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


class LocalExecutor:
    """
    Run ``workers`` runs at a time on this machine.

    :param workers: how many runs train at once (one core each)
    """

    name = "local"

    def __init__(self, workers: int = 1) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise BenchmarkError(f"--workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self.stop = threading.Event()

    @property
    def parallelism(self) -> int:
        """:return: how many runs train at once"""
        return self.workers

    def run(self, runs: Sequence[BenchmarkRun], output: str, on_result: ResultCallback, tick: Callable[[], None],
            tick_seconds: float = 30.0) -> None:  # fmt: skip
        """
        :param runs: the runs to bring to completion
        :param output: the output folder
        :param on_result: called (in this thread) with each run's result
        :param tick: called every ``tick_seconds`` while runs are going (the progress display)
        :param tick_seconds: the period of ``tick``
        :raises KeyboardInterrupt: after the training processes have stopped and written their checkpoints
        """
        with ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="benchmark-run") as pool:
            futures: dict[Future, BenchmarkRun] = {pool.submit(execute_run, run, output, self.stop): run for run in runs}
            try:
                pending = set(futures)
                while pending:
                    done, pending = wait(pending, timeout=tick_seconds, return_when=FIRST_COMPLETED)
                    for future in done:
                        on_result(_result(future, futures[future], output))
                    if not done:
                        tick()
            except KeyboardInterrupt:
                # Ctrl-C reached the training processes too; make sure every one stops, then record them
                self.stop.set()
                for future in futures:
                    future.cancel()
                for future in futures:
                    if not future.cancelled():
                        on_result(_result(future, futures[future], output))
                raise


def _result(future: Future, run: BenchmarkRun, output: str) -> RunResult:
    try:
        return future.result()
    except Exception as error:  # a fault of the runner itself (disk full, ...): the run is failed, the others go on
        return mark_failed(run, output, f"{type(error).__name__}: {error}")


class RayExecutor:
    """
    Run every run as a Ray task.

    :param address: the cluster to join (``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``); None: start a local Ray
        on this machine (localhost only)
    :param cpus_per_run: the CPU request of each task
    :param workers: the CPUs of a local Ray (None: this machine's); ignored with ``address``
    :param max_retries: how often a task whose worker died is run again
    :param dashboard: start the dashboard of a local Ray (on localhost)
    """

    name = "ray"

    def __init__(self, address: str | None = None, cpus_per_run: float = 1.0, workers: int | None = None,
                 max_retries: int = 3, dashboard: bool = False) -> None:  # fmt: skip
        if not cpus_per_run > 0:
            raise BenchmarkError(f"--cpus-per-run must be > 0, got {cpus_per_run!r}")
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise BenchmarkError(f"--workers must be an integer >= 1, got {workers!r}")
        if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
            raise BenchmarkError(f"--max-retries must be an integer >= 0, got {max_retries!r}")
        if address is None:
            # A single-node Ray: every server on 127.0.0.1 instead of all interfaces (without it, the GCS and the
            # raylet listen on 0.0.0.0 even with node_ip_address 127.0.0.1). Read by Ray when imported, and by the
            # processes a local Ray starts.
            os.environ[LOCAL_ONLY_ENV_VAR] = "0"
        try:
            import ray
            import ray._private.ray_constants as ray_constants
        except ImportError:
            raise BenchmarkError('--executor ray needs Ray: pip install "sb3_lex[ray]"') from None
        if address is None:
            ray_constants.ENABLE_RAY_CLUSTER = False  # in case Ray was imported before the variable was set
        self.ray = ray
        self.address, self.cpus_per_run, self.workers = address, cpus_per_run, workers
        self.max_retries, self.dashboard = max_retries, dashboard
        self._started = False

    @property
    def parallelism(self) -> int:
        """:return: how many runs the cluster trains at once (its CPUs over the request of a run)"""
        if not self.ray.is_initialized():
            return max(1, int((self.workers or os.cpu_count() or 1) // self.cpus_per_run))
        return max(1, int(self.ray.cluster_resources().get("CPU", 1) // self.cpus_per_run))

    def start(self) -> None:
        """Join the cluster, or start a local Ray (localhost only, dashboard off unless asked for)."""
        if self.ray.is_initialized():
            return
        kwargs: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
        if self.address is not None:
            try:
                self.ray.init(address=self.address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise BenchmarkError(f"cannot join the Ray cluster at --address {self.address}: {error}") from None
        else:
            self.ray.init(
                num_cpus=self.workers or os.cpu_count(),
                include_dashboard=self.dashboard,
                dashboard_host="127.0.0.1",
                _node_ip_address="127.0.0.1",
                **kwargs,
            )
        self._started = True

    def shutdown(self) -> None:
        """Leave the cluster (a local Ray stops)."""
        if self._started and self.ray.is_initialized():
            self.ray.shutdown()
        self._started = False

    def run(self, runs: Sequence[BenchmarkRun], output: str, on_result: ResultCallback, tick: Callable[[], None],
            tick_seconds: float = 30.0) -> None:  # fmt: skip
        """
        :param runs: the runs to bring to completion
        :param output: the output folder: a shared one on a cluster (every task writes its run there)
        :param on_result: called (in this thread) with each run's result
        :param tick: called every ``tick_seconds`` while runs are going (the progress display)
        :param tick_seconds: the period of ``tick``
        :raises KeyboardInterrupt: after the tasks have been cancelled (their training processes write a checkpoint)
        """
        ray = self.ray
        self.start()
        try:
            # retry_exceptions=False: a crashing run is a failed run; only the death of a worker is retried
            task = ray.remote(_ray_task).options(num_cpus=self.cpus_per_run, max_retries=self.max_retries,
                                                 retry_exceptions=False)  # fmt: skip
            refs = {task.remote(run, os.path.abspath(output)): run for run in runs}
            pending = list(refs)
            try:
                while pending:
                    done, pending = ray.wait(pending, num_returns=1, timeout=tick_seconds)
                    for ref in done:
                        try:
                            on_result(RunResult(**ray.get(ref)))
                        except ray.exceptions.RayError as error:
                            on_result(mark_failed(refs[ref], output, f"Ray task failed after its retries: {error}"))
                    if not done:
                        tick()
            except KeyboardInterrupt:
                for ref in pending:
                    ray.cancel(ref)  # a KeyboardInterrupt in the task: its training process stops and saves
                for ref in pending:
                    with contextlib.suppress(ray.exceptions.RayError, TimeoutError):
                        on_result(RunResult(**ray.get(ref, timeout=300)))
                raise
        finally:
            self.shutdown()


def _ray_task(run: BenchmarkRun, output: str) -> dict[str, Any]:
    """The body of a run's Ray task (a plain dict crosses the object store without the package's classes)."""
    return execute_run(run, output).to_dict()
