"""fleetrec.bench.cpu: the CPU of a server on a port, of PostgreSQL, of waited-for children."""

from __future__ import annotations

import subprocess
import sys

from fleetrec.bench.cpu import CpuUse, cpu_by_group, cpu_meter


def test_a_busy_child_is_counted_as_the_generator() -> None:
    with cpu_meter(port=1) as use:  # no server listens on port 1
        subprocess.run([sys.executable, "-c", "sum(i * i for i in range(3_000_000))"], check=True)
    assert use.seconds["generator"] > 0.05
    assert use.seconds["server"] == 0.0


def test_a_process_whose_command_names_the_port_is_the_server() -> None:
    spinning = subprocess.Popen([sys.executable, "-c", "while True: pass", "--port", "54322"])
    try:
        before = cpu_by_group(54322)["server"]
        subprocess.run([sys.executable, "-c", "import time; time.sleep(0.3)"], check=True)
        assert cpu_by_group(54322)["server"] > before
    finally:
        spinning.kill()
        spinning.wait()


def test_per_unit_is_milliseconds_and_a_total() -> None:
    use = CpuUse({"server": 1.0, "postgres": 0.5, "generator": 0.25})
    assert use.per(1000) == {"server": 1.0, "postgres": 0.5, "generator": 0.25, "total": 1.75}
    assert use.per(0) == {}
