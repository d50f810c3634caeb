#!/usr/bin/python3
"""The `clearance` CLI end to end: help, failing fast without a daemon, then against a live
clearanced fed the demo room: info, query verdicts, seeded plans written and re-checked in both
file formats, a robot's load warnings said once, refused states
named by sphere and cause, and `clearance view` answering over HTTP.

Usage: cli_test.py CLEARANCE CLEARANCED WORK_DIR"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from live_daemon import LiveDaemon, wait_for_file  # noqa: E402

cli_path, daemon_path, work = sys.argv[1], sys.argv[2], sys.argv[3]
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)


def run(*args, server=None, ok=True, timeout=120):
    cmd = [cli_path] + (["--server", server] if server else []) + list(args)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if ok:
        assert r.returncode == 0, f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r



r = run("--help")
assert "view" in r.stdout and "plan" in r.stdout and "replay" in r.stdout, r.stdout
# Each command's --help describes that command, not the others.
r = run("plan", "--help")
assert "--start" in r.stdout and "--free-sphere" in r.stdout and "--dataset" not in r.stdout, r.stdout
r = run("replay", "--help")
assert "--frame-stride" in r.stdout and "--start" not in r.stdout, r.stdout
t0 = time.time()
r = run("--server", "127.0.0.1:1", "info", ok=False)
assert r.returncode != 0 and "no clearanced listening at 127.0.0.1:1" in r.stderr, r.stderr
assert time.time() - t0 < 10, "without a daemon the CLI must fail fast"
r = run("info", "--bogus", ok=False)
assert r.returncode == 2 and "not expected: --bogus" in r.stderr, r.stderr
r = run("plan", "--free-sphere", "0.1", "--bounds", "0,0,0,1,1", "--start", "0,0,0", "--goal", "1,1,1", ok=False)
assert r.returncode == 2 and "--bounds" in r.stderr, r.stderr
r = run("query", "1", "nan", "1", ok=False)
assert r.returncode == 2 and "must be a finite number, got 'nan'" in r.stderr, r.stderr

daemon = LiveDaemon(daemon_path, work)
view = None
try:
    server = daemon.address
    # Counts are whole numbers in range, named when they are not; one name per concept.
    for bad in ["2.5", "0", "-3", "1e3", "x"]:
        r = run("replay", "--dataset", "synthetic:room", "--frame-stride", bad, server=server, ok=False)
        assert r.returncode != 0 and f"--frame-stride: must be a whole number in [1, 1000000000], got '{bad}'" in r.stderr, r.stderr
    r = run("replay", "--dataset", "synthetic:room", "--stride", "2", server=server, ok=False)
    assert r.returncode != 0 and "--stride is now --frame-stride" in r.stderr, r.stderr
    # Under a sanitizer (CLEARANCE_UNDER_SANITIZER) every other frame: the same loop; the CLI renders
    # the room 30x slower there, and beside the suite's other tests it took 80-130 s.
    sanitized = os.environ.get("CLEARANCE_UNDER_SANITIZER") == "1"
    stride = ["--frame-stride", "2"] if sanitized else []
    run("replay", "--dataset", "synthetic:room", *stride, server=server, timeout=400 if sanitized else 120)
    info = run("info", server=server).stdout
    version = int(info.split("map version")[1].split()[0])
    assert version > 0, info
    r = run("query", "1.0", "2.0", "1.0", "--radius", "0.3", server=server).stdout
    assert ": free, clearance" in r or ": not free, clearance" in r, r
    r = run("query", "40", "40", "40", "--radius", "0.1", server=server).stdout
    assert ": unknown (its centre was never observed" in r, r
    drone = ["--free-sphere", "0.15", "--bounds", "-4.5,-3.5,0.3,4.5,3.5,2.5"]
    paths = []
    for i, out in enumerate(["a.csv", "b.csv", "c.json"]):
        out = os.path.join(work, out)
        run("plan", *drone, "--start", "2.5,-1.0,1.2", "--goal", "2.5,-3.0,1.2", "--planner", "RRTConnect+chomp",
            "--seed", "5", "--out", out, server=server)
        paths.append(out)
    assert open(paths[0]).read() == open(paths[1]).read(), "the same seed wrote two paths"
    for path in paths:
        r = run("check", *drone, "--states-file", path, "--trajectory", server=server).stdout
        assert "is valid" in r, r
    waypoints = json.load(open(paths[2]))["waypoints"]
    assert len(waypoints) == len(open(paths[0]).read().strip().splitlines()) - 1, "the JSON and CSV disagree"
    # A robot's load warnings are said when it is loaded, not by every later call that finds it loaded.
    arm = ["--urdf", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts", "data",
                                  "demo_arm.urdf")]
    first = run("check", *arm, "--states", "0,0,0,0", server=server)
    again = run("check", *arm, "--states", "0,0,0,0", server=server)
    assert "no SRDF" in first.stderr, first.stderr
    assert "no SRDF" not in again.stderr, again.stderr
    assert again.stdout.splitlines()[0] == first.stdout.splitlines()[0], (first.stdout, again.stdout)
    # A refused state names its first sphere that is not free, and why.
    big = ["--free-sphere", "0.3", "--bounds", "-4.5,-3.5,0.2,4.5,3.5,2.5"]
    r = run("check", *big, "--states", "2.5,-1.0,1.2;1.0,2.0,0.3", server=server).stdout
    assert "state 0: environment    sphere 0 (link_z, r 0.300) at (2.500, -1.000, 1.200): clearance -0.0" in r, r
    assert "state 1: unknown        sphere 0 (link_z, r 0.300) at (1.000, 2.000, 0.300) is in space never observed" in r, r
    r = run("plan", *drone, "--start", "2.5,-1.0,1.2", "--goal", "2.5,-3.0,1.2", "--seed", "-1", server=server, ok=False)
    assert r.returncode != 0 and "--seed: must be a positive integer" in r.stderr, r.stderr

    view_port = os.path.join(work, "view-port")
    view = subprocess.Popen([cli_path, "--server", server, "view", "--listen", "127.0.0.1:0", "--port-file", view_port],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    base = "http://127.0.0.1:" + wait_for_file(view_port)
    page = urllib.request.urlopen(base + "/", timeout=30).read().decode()
    assert "<title>clearance view</title>" in page
    shown = json.load(urllib.request.urlopen(base + "/api/info", timeout=30))
    assert shown["map_version"] == version, (shown["map_version"], version)
    plan = json.load(urllib.request.urlopen(base + "/api/plan", timeout=30))
    assert plan["sequence"] == 3 and plan["sphere_count"] == 1, plan  # the three plans (the bad seed never left)
    try:
        urllib.request.urlopen(base + "/nothing", timeout=30)
        raise AssertionError("an unknown path must be 404")
    except urllib.error.HTTPError as e:
        assert e.code == 404
finally:
    if view is not None:
        view.send_signal(signal.SIGINT)
        assert view.wait(timeout=10) == 0, "clearance view did not stop on SIGINT"
    daemon.stop()
print("ok: the CLI end to end")
