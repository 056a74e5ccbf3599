"""`growpath bench --quick` runs and prints its one table (no test asserts a time)."""

import subprocess
import sys


def test_bench_quick_prints_the_table():
    run = subprocess.run([sys.executable, "-m", "growpath.cli", "bench", "--quick"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert [c.strip() for c in lines[0].split(" | ")] == ["section", "measure", "ours", "reference", "ratio", "goal", "met"]
    for section in ("1 growth", "2 cost", "3 search", "4 scaling", "5 parallel", "6 memory", "8 batch"):
        assert any(line.startswith(section) for line in lines), (section, run.stdout)
    assert "bit-for-bit identical: True" in run.stdout
    assert "identical bits: True" in run.stdout and "Ray on 2 CPUs" in run.stdout  # the batch section, Ray skipped
    assert lines[-1].startswith("growpath bench --quick:")
