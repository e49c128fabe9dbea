"""The test suite's cost: CPU seconds per test (its own process and the children it waited for).

    python bench/bench_suite.py                      # the whole suite, top 25
    python bench/bench_suite.py --top 40 -- -m "not wheel" tests/test_compare.py

Wall time on a shared machine says more about the neighbours than about the suite, so this
prints CPU seconds (user + system), which hold under load: each test's own process time plus
what its subprocesses used (``RUSAGE_CHILDREN``, counted once they are waited for), setup and
teardown included (a module fixture is charged to the first test that needs it). The total of
CPU seconds over two cores is the suite's floor on an idle 2-core machine with two pytest
workers; the wall time, the machine and its load are printed beside it.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from trainers.machine import cpu_name  # noqa: E402


def cpu_seconds() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


class CpuPerTest:
    """A pytest plugin: CPU seconds from each test's setup to its teardown."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(self, item, nextitem):
        start = cpu_seconds()
        yield
        self.seconds[item.nodeid] = cpu_seconds() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--top", type=int, default=25, help="how many of the costliest tests")
    parser.add_argument("pytest_args", nargs="*", help="passed to pytest (after --)")
    args = parser.parse_args(argv)
    plugin = CpuPerTest()
    load_start, wall_start, cpu_start = os.getloadavg(), time.perf_counter(), cpu_seconds()
    # -n 0: in this process, whatever addopts says, so each test's CPU is counted here
    argv = ["-q", "-n", "0", "-p", "no:cacheprovider", *args.pytest_args]
    status = pytest.main(argv, plugins=[plugin])
    wall, cpu = time.perf_counter() - wall_start, cpu_seconds() - cpu_start
    by_file: dict[str, float] = {}
    for nodeid, seconds in plugin.seconds.items():
        by_file[nodeid.split("::")[0]] = by_file.get(nodeid.split("::")[0], 0.0) + seconds
    print(f"\n{len(plugin.seconds)} tests: {cpu:.0f} CPU s in all, {wall:.0f} s wall")
    print(f"machine: {cpu_name()}, {os.cpu_count()} cores; load average at start {load_start}")
    print(f"load average at end {os.getloadavg()}; Python {platform.python_version()}")
    print(f"\ncostliest {args.top} tests (CPU s)")
    for nodeid, seconds in sorted(plugin.seconds.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"{seconds:8.1f}  {nodeid}")
    print("\nper file (CPU s)")
    for name, seconds in sorted(by_file.items(), key=lambda kv: -kv[1]):
        print(f"{seconds:8.1f}  {name}")
    return int(status)


if __name__ == "__main__":
    sys.exit(main())
