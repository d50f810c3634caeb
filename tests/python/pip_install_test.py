#!/usr/bin/python3
"""`pip install ./clients/python` into a fresh virtual environment, then the package's example
against a live clearanced, run from outside the checkout without PYTHONPATH.

Usage: pip_install_test.py SOURCE_DIR CLEARANCED WORK_DIR. Offline (no package index): the venv
sees Debian's grpcio, protobuf and setuptools (--system-site-packages, --no-build-isolation).
Exits 77 (ctest: skipped) without python3-venv."""
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from live_daemon import LiveDaemon  # noqa: E402

source, daemon_path, work = sys.argv[1], sys.argv[2], sys.argv[3]
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
venv = os.path.join(work, "venv")
if subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", venv]).returncode != 0:
    print("skipped: python3 -m venv failed (apt install python3-venv)")
    sys.exit(77)
python = os.path.join(venv, "bin", "python")
env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CLEARANCE_PYTHON_STUBS")}
package = os.path.join(source, "clients", "python")
install = subprocess.run([python, "-m", "pip", "install", "--no-build-isolation", "--no-index", package],
                         capture_output=True, text=True, env=env)
print(install.stdout[-2000:], install.stderr[-2000:])
assert install.returncode == 0, "pip install ./clients/python failed"
# The in-tree build's leftovers stay out of the checkout's status (they are in .gitignore).
where = subprocess.run([python, "-c", "import clearance_client, clearance.v1.map_service_pb2 as m;"
                        "print(clearance_client.__file__); print(m.__file__)"],
                       capture_output=True, text=True, env=env, cwd=work)
print(where.stdout, where.stderr)
assert where.returncode == 0, "the installed package does not import"
for path in where.stdout.split():
    assert path.startswith(venv), f"{path} is not the installed package (outside {venv})"

daemon = LiveDaemon(daemon_path, work)
try:
    # A copy of the example outside the checkout: only the installed package can serve it.
    example = os.path.join(work, "query_example.py")
    shutil.copy(os.path.join(package, "examples", "query_example.py"), example)
    run = subprocess.run([python, example, "--server", daemon.address], capture_output=True, text=True, env=env,
                         cwd=work, timeout=120)
    print(run.stdout, run.stderr)
    assert run.returncode == 0, "the example failed"
    assert "map version" in run.stdout, "the example printed no map version"
finally:
    daemon.stop()
print("ok: installed with pip, the example ran without PYTHONPATH")
