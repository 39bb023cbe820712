"""What the C allocator does with freed memory, chosen per kind of process (glibc only; elsewhere
these do nothing).

glibc serves blocks above its mmap threshold (at most 32 MB by default) with fresh mmaps and
unmaps them when freed, and keeps smaller freed blocks in its heaps, returning them to the system
only from the top of a heap. Two kinds of process want the opposite of each other:

- the PPO trainer re-allocates the same tens of MB of activations every minibatch: keeping freed
  memory in the heap saves re-faulting them in (~17 % faster update at the same peak memory,
  docs/training.md): `keep_freed_memory_in_the_heap`;
- an evaluation worker runs one episode after another, each leaving megabytes of freed but
  retained heap behind (pybullet worlds, maps, planner layers): returning it after each episode
  keeps the worker at its one-episode footprint instead of its heaps' high-water mark
  (benchmarks/bench_eval.py follows a worker's RSS over 200 episodes): `return_freed_memory`.
"""

import ctypes

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
"""glibc mallopt parameters (malloc.h)."""


def _libc():
    try:
        return ctypes.CDLL("libc.so.6")
    except OSError:
        return None


def keep_freed_memory_in_the_heap() -> None:
    """Serve and keep large blocks in the heap instead of mmapping and unmapping them."""
    libc = _libc()
    if libc is not None:
        libc.mallopt(M_MMAP_THRESHOLD, 1 << 30)
        libc.mallopt(M_TRIM_THRESHOLD, (1 << 31) - 1)


def return_freed_memory() -> None:
    """Give the free memory of the heaps back to the system (malloc_trim)."""
    libc = _libc()
    if libc is not None:
        libc.malloc_trim(0)
