"""A batch's runs as Ray tasks: past one machine, with the local engine's semantics.

Each run is one Ray task (`run_on_node`) that declares what it needs: CPUs, the memory of its
benchmark's simulator (`RESOURCES`: LIBERO about 2 GB), so Ray never packs more sessions onto a node
than fit, and a share of a GPU where the adapter renders on one (ManiSkill) and the cluster has GPUs.
Ray runs a task again when its worker process or its node is lost, up to `retries` times (default
3); a run that fails in itself (the run reports the error in its meta) is not retried, as locally.

Results reach the driver one of two ways (`results`):

* ``driver`` (the default; any cluster): the run writes into a staging folder on its node
  (``$TMPDIR/faea-ray/<key>``), and the whole task folder comes back through Ray's object store as
  one tar (videos included: typically well under 10 MB) and is unpacked into the output root here;
* ``shared``: the output root is the same path on every node (NFS, a cluster file system): the run
  writes straight into it and only the meta travels.

The driver decides what runs (the same selection, resume and summary as the local engine). In each
Ray worker process the runs share one warm `WorkerPool` (`faea.server.worker.pool`): a Ray worker that runs
several tasks pays the simulator's process start and imports once.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import socket
import sys
import tarfile
import tempfile
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import anyio

from faea.contract.errors import FaeaError
from faea.launcher.batch import _set_aside
from faea.launcher.run import RunRequest, describe_error, run_task
from faea.server.worker.pool import WorkerPool

ResultsMode = Literal["driver", "shared"]
DEFAULT_RETRIES = 3
INSTALL_HINT = (
    "--engine ray needs Ray, which is not installed here. Install it with `pip install 'faea[ray]'` "
    "(`make install` does), or leave out --engine ray to run on this machine"
)


class RayUnavailableError(FaeaError):
    """`--engine ray` without Ray installed; the message says how to install it."""


class RayConnectionError(FaeaError):
    """The Ray cluster named by --address cannot be reached or refused us."""


class InfeasibleRunError(FaeaError):
    """No node of the cluster has what one run reserves: Ray would queue it forever."""


def _cannot_connect(address: str | None, exc: BaseException) -> str:
    reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    where = f"the Ray cluster at {address}" if address else "a Ray cluster"
    return (
        f"cannot connect to {where}: {reason}. Check the address (the head's `ray start --head` prints it; "
        "`auto` finds a cluster started on this machine). A cluster with token authentication (Ray's default) "
        "also needs RAY_AUTH_MODE=token and its token here (~/.ray/auth_token or RAY_AUTH_TOKEN): see docs/scale.md"
    )


@dataclass(frozen=True)
class RunResources:
    """What one run needs on a node: the agent, the server and its simulator worker together."""

    memory_gb: float  # peak resident memory, rounded up (bench/batch_throughput.py measures it)
    num_cpus: float = 1.0
    gpu_share: float = 0.0  # of a GPU, where the adapter uses one and the cluster has GPUs


RESOURCES: dict[str, RunResources] = {
    "fake": RunResources(memory_gb=0.5),
    "metaworld": RunResources(memory_gb=1.0),
    "robosuite": RunResources(memory_gb=1.5),
    "libero": RunResources(memory_gb=2.5),  # a LIBERO simulator alone peaks at 1.5-1.9 GB
    # SAPIEN renders on a CUDA device when it sees one: four single-env sessions share a GPU.
    "maniskill": RunResources(memory_gb=3.0, gpu_share=0.25),
}
UNKNOWN = RunResources(memory_gb=2.0)
# What a Ray task runs, given a request, its folder and the node's warm workers: an agent's run by
# default (`run_agent`), a policy's rollout for `faea eval` (`faea.launcher.evaluate.rollout_on_node`).
Job = Callable[[Any, Path, WorkerPool], Awaitable[dict[str, Any]]]


async def run_agent(request: RunRequest, folder: Path, workers: WorkerPool) -> dict[str, Any]:
    return await run_task(request, folder, on_notice=lambda _: None, workers=workers)


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(INSTALL_HINT) from None
    return ray


@dataclass(frozen=True)
class RemoteOutcome:
    meta: dict[str, Any] | None  # None when the run raised (`error` says what)
    error: str | None
    files: bytes | None  # the task folder as a tar, in ``driver`` mode


class RayEngine:
    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        parallel: int | None = None,
        results: ResultsMode = "driver",
        retries: int = DEFAULT_RETRIES,
        memory_gb: float | None = None,
        gpus: float | None = None,
        stream: Any = sys.stderr,
        job: Job = run_agent,
    ) -> None:
        self.ray = import_ray()  # fail before anything starts
        self.job = job
        self.address, self.parallel, self.results = address, parallel, results
        self.retries, self.memory_gb, self.gpus = retries, memory_gb, gpus
        self.stream = stream
        self.capacity = parallel or 1
        self._owns_connection = False
        self._cluster_gpus = 0.0
        self._remote: Any = None
        self._feasible: set[tuple[float, int, float]] = set()

    async def __aenter__(self) -> RayEngine:
        ray = self.ray
        if not ray.is_initialized():
            # Workers' output stays in the cluster's logs (and the dashboard), not on our stderr.
            try:
                context = ray.init(address=self.address, log_to_driver=False, namespace="faea")
            except (ConnectionError, RuntimeError) as exc:
                raise RayConnectionError(_cannot_connect(self.address, exc)) from None
            self._owns_connection = True
            where = f"the Ray cluster at {self.address}" if self.address else "a Ray instance on this machine"
            url = getattr(context, "dashboard_url", None)
            dashboard = f"http://{url}" if url else "not running on this cluster (it needs ray[default])"
            print(f"faea: running on {where}; Ray dashboard: {dashboard}", file=self.stream, flush=True)
        resources = ray.cluster_resources()
        self._cluster_gpus = float(resources.get("GPU", 0.0))
        self.capacity = self.parallel or max(1, int(resources.get("CPU", 1.0)))
        self._remote = ray.remote(run_on_node)
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._owns_connection:
            self.ray.shutdown()  # ends this job: Ray stops any of its tasks still running

    def options(self, request: RunRequest) -> dict[str, Any]:
        """The Ray task options of one run: its resources, retries and a name for the dashboard."""
        need = RESOURCES.get(request.benchmark, UNKNOWN)
        gpus = self.gpus if self.gpus is not None else (need.gpu_share if self._cluster_gpus else 0.0)
        return {
            "num_cpus": need.num_cpus,
            "memory": int((self.memory_gb or need.memory_gb) * 2**30),
            "num_gpus": gpus,
            "max_retries": self.retries,
            "retry_exceptions": False,
            "name": f"faea {request.benchmark}/{request.task} seed {request.seed}",
        }

    def check_feasible(self, request: RunRequest, options: dict[str, Any]) -> None:
        """Refuse a run that no node can hold (Ray would leave it pending for ever)."""
        need = (options["num_cpus"], options["memory"], options["num_gpus"])
        if need in self._feasible:
            return
        for node in self.ray.nodes():
            have = node.get("Resources", {}) if node.get("Alive") else {}
            if all(have.get(k, 0.0) >= v for k, v in zip(("CPU", "memory", "GPU"), need, strict=True) if v):
                self._feasible.add(need)
                return
        raise InfeasibleRunError(
            f"no node of the Ray cluster has {need[0]:g} CPU, {need[1] / 2**30:.1f} GB of memory"
            f"{f' and {need[2]:g} GPU' if need[2] else ''} for a {request.benchmark} run; "
            "add such a node, or lower --memory-per-run / --gpus-per-run (docs/scale.md)"
        )

    async def run(self, request: RunRequest, folder: Path) -> dict[str, Any]:
        options = self.options(request)
        self.check_feasible(request, options)
        shared = str(folder.resolve()) if self.results == "shared" else None
        ref = self._remote.options(**options).remote(request, shared, staging_key(folder), self.job)
        try:
            outcome: RemoteOutcome = await ref
        except anyio.get_cancelled_exc_class():  # Ctrl-C: stop the run where it runs
            self.ray.cancel(ref, force=True)
            raise
        if outcome.files is not None:
            unpack(outcome.files, folder)
        if outcome.error is not None:  # what the local engine records for a run that raised
            return {"success": False, "stop_reason": f"error: {outcome.error}"}
        assert outcome.meta is not None
        return outcome.meta


def staging_key(folder: Path) -> str:
    """A node-side staging name for a driver folder: the same for every attempt of that run."""
    return hashlib.sha1(f"{socket.gethostname()}:{folder.resolve()}".encode()).hexdigest()[:16]


def pack(folder: Path) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz", compresslevel=1) as tar:
        tar.add(folder, arcname=".")
    return buffer.getvalue()


def unpack(data: bytes, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        if hasattr(tarfile, "data_filter"):  # refuse links and paths that leave the folder
            tar.extractall(folder, filter="data")
        else:  # pragma: no cover - Python without PEP 706
            tar.extractall(folder)


# --- on the node -------------------------------------------------------------------------------

_POOL: WorkerPool | None = None
_POOL_DEVICES: str | None = None


def run_on_node(request: Any, shared_folder: str | None, key: str, job: Job = run_agent) -> RemoteOutcome:
    """One run in a Ray worker process: into the shared root, or a staging folder sent back whole."""
    import ray

    if not ray.get_gpu_ids():
        # Ray leaves CUDA_VISIBLE_DEVICES alone for a task without GPUs: hide the node's GPUs from
        # the simulator, so a run only ever renders on a GPU that Ray gave it.
        os.environ["CUDA_VISIBLE_DEVICES"] = ""
    if shared_folder is not None:
        folder = Path(shared_folder)
        _set_aside(folder)  # an attempt lost with its worker or node left it: kept beside it
    else:
        folder = Path(tempfile.gettempdir()) / "faea-ray" / key
        shutil.rmtree(folder, ignore_errors=True)  # an earlier attempt's staging copy on this node
    folder.mkdir(parents=True, exist_ok=True)
    meta, error = None, None
    try:
        meta = anyio.run(_run_warm, request, folder, job)
    except Exception as exc:
        error = describe_error(exc)
    files = None
    if shared_folder is None:
        files = pack(folder)
        shutil.rmtree(folder, ignore_errors=True)
    return RemoteOutcome(meta, error, files)


async def _run_warm(request: Any, folder: Path, job: Job) -> dict[str, Any]:
    """`job` on this Ray worker's warm pool (rebuilt if the GPUs it may use changed)."""
    global _POOL, _POOL_DEVICES
    devices = os.environ.get("CUDA_VISIBLE_DEVICES")
    if _POOL is not None and devices != _POOL_DEVICES:
        await _POOL.close()
        _POOL = None
    if _POOL is None:
        _POOL, _POOL_DEVICES = WorkerPool(1), devices
    return await job(request, folder, _POOL)
