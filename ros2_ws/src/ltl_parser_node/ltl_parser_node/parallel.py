"""Data-parallel training on one machine: N worker processes, one thread each (gloo, loopback).

Why: the trainer is one process doing per-example beam search on one thread, so a run used one
core of the machine's two. Here every worker starts from the same weights and owns a fixed share
of the training examples (index mod N), so an example's remembered formulas and reward caches stay
in one process; every worker walks the same epoch order, scores only the examples it owns, and
the gradients are summed over the workers before each optimiser step, so all take the step one
process would have taken on the whole batch. `Trainer` (train.py) holds the loop and calls the
group at each point where workers must agree; `SOLO`, the group of one, makes each call a no-op.
"""
from __future__ import annotations

import datetime
import os
import socket
import sys
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence, TypeVar

import numpy as np
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

T = TypeVar("T")
TIMEOUT_SECONDS = 600.0
"""How long a worker waits for the others at a collective before it fails the run: longer than
any one step or epoch-end share of dev scoring, short enough that a stuck worker ends the run."""


class WorkerError(RuntimeError):
    """A worker failed (raised, was killed, or waited past the timeout); the run is over."""


@dataclass(frozen=True)
class Group:
    """The workers a trainer runs with, as seen from one of them (rank of size)."""

    rank: int = 0
    size: int = 1

    @property
    def lead(self) -> bool:
        """The worker that writes files and shows progress."""
        return self.rank == 0

    def owns(self, index: int) -> bool:
        """Whether training example ``index`` is this worker's."""
        return index % self.size == self.rank

    def sum(self, values: Sequence[float]) -> list[float]:
        """Each value summed over the workers."""
        if self.size == 1:
            return list(values)
        total = torch.tensor(values, dtype=torch.float64)
        dist.all_reduce(total)
        return total.tolist()

    def any(self, flag: bool) -> bool:
        """True for every worker if it is true for one: decisions (stop now) taken jointly, so
        no worker waits at a collective the others have left."""
        return self.sum([float(flag)])[0] > 0

    def gather(self, value: T) -> list[T]:
        """Every worker's value (picklable), in rank order."""
        if self.size == 1:
            return [value]
        values: list[Any] = [None] * self.size
        dist.all_gather_object(values, value)
        return values

    def broadcast_(self, tensors: Iterable[torch.Tensor]) -> None:
        """Overwrite each tensor in place with the lead's: the same start for every worker."""
        if self.size > 1:
            for tensor in tensors:
                dist.broadcast(tensor.data, src=0)

    def sum_grads_(self, params: Sequence[torch.nn.Parameter], values: Sequence[float]) \
            -> list[float]:
        """Sum the parameters' gradients (and ``values``) over the workers, in one message. A
        parameter no worker gave a gradient keeps None, so Adam leaves it alone as one process
        would (a zero gradient would still move it by its momentum)."""
        if self.size == 1:
            return list(values)
        grads = [p.grad.reshape(-1) if p.grad is not None else torch.zeros(p.numel())
                 for p in params]
        has = torch.tensor([float(p.grad is not None) for p in params])
        flat = torch.cat([*grads, has, torch.tensor(values, dtype=torch.float32)])
        dist.all_reduce(flat)
        sizes = [p.numel() for p in params]
        parts = torch.split(flat, [*sizes, len(params), len(values)])
        for param, grad, had in zip(params, parts, parts[len(params)]):
            param.grad = grad.view_as(param).clone() if had > 0 else None
        return parts[-1].tolist()


SOLO = Group()


def stratified_order(n: int, lanes: int, rng: np.random.Generator) -> list[int]:
    """A random order of range(n) in which every run of ``lanes`` positions from the start (a
    batch) holds one index of each residue mod ``lanes`` while they last: a worker owning a
    residue class mod N (N dividing ``lanes``) then gets the same share of every batch, so no
    worker idles at the step waiting for one dealt more examples. The same for any N."""
    perm = rng.permutation(n)
    by_lane = [[int(i) for i in perm if i % lanes == lane] for lane in range(lanes)]
    return [lane[k] for k in range(max(map(len, by_lane), default=0))
            for lane in by_lane if k < len(lane)]


def launch(workers: int, target: Callable[..., T], *args: Any,
           timeout: float = TIMEOUT_SECONDS) -> T:
    """``target(group, *args)`` on ``workers`` processes (spawned; here for one), the lead's
    result returned. A worker that fails ends them all: WorkerError naming the cause."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if workers == 1:
        return target(SOLO, *args)
    results = mp.get_context("spawn").SimpleQueue()
    try:
        mp.spawn(_worker, args=(workers, _free_port(), timeout, target, args, results),
                 nprocs=workers, join=True)
    except (mp.ProcessRaisedException, mp.ProcessExitedException) as exc:
        raise WorkerError(_cause(_drained(results), exc)) from None
    return next(payload for kind, _, payload in _drained(results) if kind == "result")


def _worker(rank: int, size: int, port: int, timeout: float, target: Callable[..., T],
            args: tuple, results: Any) -> None:
    torch.set_num_threads(1)
    os.environ["GLOO_SOCKET_IFNAME"] = "lo"  # workers talk over loopback only
    try:
        dist.init_process_group("gloo", init_method=f"tcp://127.0.0.1:{port}", rank=rank,
                                world_size=size, timeout=datetime.timedelta(seconds=timeout))
        result = target(Group(rank, size), *args)
        if rank == 0:
            results.put(("result", rank, result))
        dist.barrier()  # a worker leaving while the lead still wrote its files crashed in gloo
        dist.destroy_process_group()
    except Exception as exc:
        # the others then fail at their next collective: report which error came first
        kind = "collective" if isinstance(exc, dist.DistError) or "gloo" in str(exc) \
            else "error"
        line = (str(exc).strip().splitlines() or [""])[0]
        results.put((kind, rank, f"{type(exc).__name__}: {line}"))
        raise
    # Done, its result and files written: leave without the interpreter's teardown. In one CI
    # run a worker that had trained its last epoch died of SIGABRT ("terminate called without
    # an active exception"), which is what gloo's threads do when torn down under a process.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _drained(results: Any) -> list[tuple[str, int, Any]]:
    found = []
    while not results.empty():
        found.append(results.get())
    return found


def _cause(reports: list[tuple[str, int, Any]], exc: Exception) -> str:
    """One line: a worker's own error before the others' failures at a collective it left
    (a lost peer, a timeout), else what the process exit says."""
    for wanted in ("error", "collective"):
        for kind, rank, line in reports:
            if kind == wanted:
                return f"worker {rank} failed: {line}"
    if isinstance(exc, mp.ProcessExitedException):
        return f"worker {exc.error_index} died (exit code {exc.exit_code})"
    return f"worker {getattr(exc, 'error_index', '?')} failed"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
