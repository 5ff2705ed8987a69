"""A yardstick of this machine's CPU speed, printed by the benchmarks beside their figures:
on a shared virtual machine the same code runs up to 2× slower from one hour to the next,
and this tells a reader which state a run met (compare runs only at a similar yardstick)."""

from __future__ import annotations

import time


def yardstick(rounds: int = 3) -> str:
    """The best of ``rounds`` timings of a fixed pure-Python loop (10 million additions)."""
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        s = 0
        for i in range(10_000_000):
            s += i
        best = min(best, time.perf_counter() - t0)
    return f"CPU yardstick: a 10-million-step Python loop in {best:.2f} s (best of {rounds})"
