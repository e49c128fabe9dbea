"""The lockstep worker pool: many genomes' episodes, serially, on a process pool or on Ray.

A *job* is one episode: a program (a compiled :class:`~trainers.policies.network.Program` of a
NEAT genome, or an :class:`~trainers.policies.mlp.MLPProgram`) and the episode's seed. Jobs
run in chunks; a chunk is one :class:`~swarm_envs.core.sim.SwarmSim` with one world per job, each
world's agents running that world's program (the shared policy of the paper). Physics, sensing and
fitness are the task's own: nothing here re-implements them.

A world's episode depends only on its program and its seed (the sim and the compiled network are
batch-independent), and seeds derive from (run seed, generation, genome key, trial), so fitness does
not depend on the backend, on the number of workers or on how jobs are chunked.

Failures end a run with one clear error, never a hang: a task that cannot be pickled (a class
defined inside a function) is found before the first job and evaluated in this process with one
warning; an exception raised by the task in a worker (or a job that cannot be sent) shuts the pool
down and raises :class:`~trainers.cli.CommandError` naming it; a worker process that dies is
replaced and its chunks run again (up to ``MAX_CRASH_RETRIES`` times).
"""

from __future__ import annotations

import importlib.util
import math
import os
import pickle
import signal
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from trainers.cli import CommandError
from trainers.experiments import TaskSpec
from trainers.policies.network import BatchProgram
from trainers.rollouts import episode_seed, evaluation_seeds, run_lockstep

__all__ = [
    "BACKENDS",
    "LockstepPool",
    "TaskSpec",
    "episode_seed",
    "evaluation_seeds",
    "lockstep_fitness",
]

BACKENDS = ("serial", "process", "ray")
MAX_CRASH_RETRIES = 3


def lockstep_fitness(task, programs, seeds, max_worlds: int = 64):
    """Episode fitness and control steps of ``programs[i]`` on seed ``seeds[i]``, in lockstep.

    Returns (fitness (J,), steps (J,)). Outputs o of the network drive the agents as
    ``task.unit_to_action(2 o - 1)``.
    """
    programs, seeds = list(programs), [int(s) for s in seeds]
    if len(programs) != len(seeds):
        raise ValueError(f"programs ({len(programs)}) and seeds ({len(seeds)}) must pair up")

    def controller(chunk):
        network = batch_of(programs[chunk])
        return lambda obs: task.unit_to_action(2.0 * network(obs) - 1.0)

    return run_lockstep(task, seeds, max_worlds, controller)


def batch_of(programs):
    """The lockstep evaluator of a chunk's programs: compiled NEAT genomes (``Program``), or any
    program type with a ``batch(programs)`` of its own (the ES trainer's ``MLPProgram``)."""
    batch = getattr(type(programs[0]), "batch", None)
    return BatchProgram(programs) if batch is None else batch(programs)


_TASKS: dict = {}


def _run_chunk(spec: TaskSpec, programs, seeds, max_worlds):
    # runs in a worker: build each task once per process (an instance arrives with the spec)
    if spec.is_instance:
        return lockstep_fitness(spec.make_task(in_worker=True), programs, seeds, max_worlds)
    key = (spec.label, repr(sorted(spec.env_kwargs.items())))
    if key not in _TASKS:
        _TASKS[key] = spec.make_task(in_worker=True)
    return lockstep_fitness(_TASKS[key], programs, seeds, max_worlds)


def _ignore_sigint():
    # Ctrl-C is the main process's to handle (it checkpoints and shuts the pool down)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LockstepPool:
    """Runs jobs on the chosen backend; reuse it across generations, then :meth:`close`.

    Args:
        spec: the :class:`TaskSpec` (picklable, so workers anywhere can build the task).
        backend: ``serial``, ``process`` (local processes) or ``ray``.
        workers: processes (process backend) or CPUs for a local Ray; default all cores.
        address: an existing Ray cluster (``ray start --head`` prints it); None starts a local one.
        max_worlds: worlds per lockstep chunk.
    """

    def __init__(self, spec, backend="process", workers=None, address=None, max_worlds=64):
        self.check_options(backend, workers, address, max_worlds)
        self.spec, self.backend, self.max_worlds = spec, backend, max_worlds
        self.workers = workers or os.cpu_count() or 1
        self._pool = None
        self._task = None
        if backend != "serial" and not self._can_send_task():
            self.backend = "serial"
        if self.backend == "ray":
            self._start_ray(address)

    def _can_send_task(self) -> bool:
        """Whether worker processes can receive the task; if not, say so once (the run goes on
        in this process, with the same results)."""
        try:
            pickle.dumps(self.spec)
        except Exception as error:  # PicklingError, AttributeError (a local class), TypeError...
            warnings.warn(
                f"the task cannot be sent to worker processes ({type(error).__name__}: {error}); "
                "evaluating in this process instead (define the task's class or factory at "
                "module level to use several workers)",
                RuntimeWarning,
                stacklevel=3,
            )
            return False
        return True

    @staticmethod
    def check_options(backend="process", workers=None, address=None, max_worlds=64) -> None:
        """Raise ValueError for settings the constructor would refuse (nothing is started), so a
        command line can check them before it writes anything."""
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if workers is not None and (
            isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
        ):
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        if isinstance(max_worlds, bool) or not isinstance(max_worlds, int) or max_worlds < 1:
            raise ValueError(f"max_worlds must be a positive integer, got {max_worlds!r}")
        if address is not None and backend != "ray":
            raise ValueError("address is only used with backend='ray'")
        if address is not None and not str(address).strip():
            raise ValueError("address must name a Ray cluster, got ''")
        if backend == "ray" and importlib.util.find_spec("ray") is None:
            raise ValueError(
                "backend 'ray' needs Ray: pip install 'swarm-envs[ray]' (or pip install ray)"
            )

    # ------------------------------------------------------------------ backends
    def _start_ray(self, address):
        try:
            import ray
        except ImportError:
            raise ValueError(
                "backend 'ray' needs Ray: pip install 'swarm-envs[ray]' (or pip install ray)"
            ) from None
        self._ray = ray
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            if address is None:
                ray.init(
                    num_cpus=self.workers,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
        # Ray re-runs a chunk whose worker died
        self._remote = ray.remote(max_retries=MAX_CRASH_RETRIES)(_run_chunk)

    def _new_pool(self):
        return ProcessPoolExecutor(max_workers=self.workers, initializer=_ignore_sigint)

    def _chunks(self, n_jobs):
        lanes = 1 if self.backend == "serial" else self.workers
        n_chunks = lanes * max(1, math.ceil(n_jobs / (lanes * self.max_worlds)))
        size = max(1, math.ceil(n_jobs / n_chunks))
        return [slice(s, min(s + size, n_jobs)) for s in range(0, n_jobs, size)]

    def run(self, programs, seeds):
        """(fitness (J,), steps (J,)) of the jobs, in job order. Never returns a silent 0."""
        programs, seeds = list(programs), [int(s) for s in seeds]
        chunks = self._chunks(len(seeds))
        if self.backend == "serial":
            if self._task is None:
                self._task = self.spec.make_task()
            results = [
                lockstep_fitness(self._task, programs[c], seeds[c], self.max_worlds) for c in chunks
            ]
        elif self.backend == "process":
            results = self._run_on_pool(programs, seeds, chunks)
        else:
            refs = [
                self._remote.remote(self.spec, programs[c], seeds[c], self.max_worlds)
                for c in chunks
            ]
            try:
                results = self._ray.get(refs)
            except Exception as error:  # RayTaskError: the task raised in a worker
                raise _worker_failed(error) from error
        fitness = np.concatenate([r[0] for r in results])
        steps = np.concatenate([r[1] for r in results])
        if fitness.shape != (len(seeds),) or not np.isfinite(fitness).all():
            raise RuntimeError("evaluation returned missing or non-finite fitness values")
        return fitness, steps

    def _run_on_pool(self, programs, seeds, chunks):
        results = [None] * len(chunks)
        pending = set(range(len(chunks)))
        for attempt in range(MAX_CRASH_RETRIES + 1):
            if self._pool is None:
                self._pool = self._new_pool()
            futures = {
                self._pool.submit(
                    _run_chunk,
                    self.spec,
                    programs[chunks[i]],
                    seeds[chunks[i]],
                    self.max_worlds,
                ): i
                for i in pending
            }
            crashed = False
            for future in as_completed(futures):
                try:
                    results[futures[future]] = future.result()
                    pending.discard(futures[future])
                except BrokenProcessPool:
                    crashed = True
                except Exception as error:  # the task raised in a worker, or a job did not pickle
                    self._pool.shutdown(wait=False, cancel_futures=True)
                    self._pool = None
                    raise _worker_failed(error) from error
            if not pending:
                return results
            if crashed:
                # a worker died: its chunks (and the pool's unfinished ones) run again
                warnings.warn(
                    f"a worker process died; re-evaluating {len(pending)} chunk(s) "
                    f"(retry {attempt + 1} of {MAX_CRASH_RETRIES})",
                    RuntimeWarning,
                    stacklevel=2,
                )
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
        raise RuntimeError(
            f"workers kept crashing: {len(pending)} chunk(s) failed {MAX_CRASH_RETRIES + 1} times"
        )

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self.backend == "ray" and self._owns_ray:
            self._ray.shutdown()


def _worker_failed(error: Exception) -> CommandError:
    return CommandError(
        f"evaluating the task in a worker failed: {type(error).__name__}: {error} "
        "(backend='serial', or --backend serial, runs it in this process with the full traceback)"
    )
