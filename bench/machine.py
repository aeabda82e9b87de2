"""What a benchmark's absolute times depend on besides the code: the machine's load and its speed when it ran.

On this kind of VM the same work can take about twice as long in a slow stretch as in a fast one, with the
load average near zero in both (the host's other guests). The speed probe times a fixed single-threaded
interpreter workload, so that two runs' absolute figures can be told apart: a run whose probe took much
longer ran in a slower stretch. The probe is Python work; how well it tracks a benchmark's C code (CasADi,
the solvers) is measured, not assumed (README "Benchmarks"). Ratios against a peer measured in the same
run do not need it. ``python bench/machine.py`` prints the state now.
"""
import os
import statistics
import time

PROBE_REPEATS = 5
PROBE_N = 200_000  # iterations of the probe's loop (about 40 ms in a slow stretch here, CPython 3.11)


def load() -> str:
    """The load average and the cores this process may use: 'a/b/c (1/5/15 min, N cores)'."""
    return '/'.join(f'{v:.2f}' for v in os.getloadavg()) + f' (1/5/15 min, {len(os.sched_getaffinity(0))} cores)'


def _workload() -> int:
    """Interpreter work of the kind a benchmark's Python side does: integer arithmetic, a dict, a list."""
    seen, out = {}, []
    for i in range(PROBE_N):
        seen[i & 1023] = i * i
        if i % 97 == 0:
            out.append(seen[i & 1023] % 7)
    return sum(out)


def probe_ms() -> float:
    """The probe's median time [ms] over PROBE_REPEATS runs (lower: a faster machine); about 0.1-0.2 s in all.
    Comparable between runs on the same Python."""
    times = []
    for _ in range(PROBE_REPEATS):
        start = time.perf_counter()
        _workload()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def state() -> str:
    """'load average …; speed probe … ms': what to print beside a benchmark's figures, at its start and end."""
    return f'load average {load()}; speed probe {probe_ms():.1f} ms (bench/machine.py: lower is faster)'


if __name__ == '__main__':
    print(state())
