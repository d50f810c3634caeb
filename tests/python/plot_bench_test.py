#!/usr/bin/python3
"""scripts/plot-bench.py on the committed bench-results/: every plot is written, none skipped.

Usage: plot_bench_test.py SOURCE_DIR OUT_DIR. Exits 77 (ctest: skipped) without matplotlib."""
import os
import subprocess
import sys

try:
    import matplotlib  # noqa: F401
except ImportError:
    print("skipped: python3-matplotlib is not installed (scripts/install-deps.sh installs it)")
    sys.exit(77)

source, out = sys.argv[1], sys.argv[2]
for name in os.listdir(out) if os.path.isdir(out) else []:
    os.remove(os.path.join(out, name))
run = subprocess.run([sys.executable, os.path.join(source, "scripts", "plot-bench.py"),
                      "--results", os.path.join(source, "bench-results"), "--out", out],
                     capture_output=True, text=True)
print(run.stdout, run.stderr)
assert run.returncode == 0, "plot-bench.py failed"
assert "skipped" not in run.stdout, "a plot was skipped: its results are missing from bench-results/"
for name in ("checks-throughput.png", "esdf-error.png", "plan-families.png", "frame-time.png"):
    path = os.path.join(out, name)
    assert os.path.isfile(path), f"{name} was not written"
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n", f"{name} is not a PNG"
    assert os.path.getsize(path) > 10000, f"{name} is nearly empty ({os.path.getsize(path)} bytes)"
print("ok: 4 plots")
