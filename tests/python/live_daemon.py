"""A clearanced for the Python tests: started on an ephemeral loopback port, stopped with SIGTERM
(and required to exit cleanly)."""
import os
import signal
import subprocess
import time


def wait_for_file(path, tries=1000):
    """The stripped contents of `path` once it exists and is not empty (10 ms between tries)."""
    for _ in range(tries):
        if os.path.exists(path):
            with open(path) as f:
                text = f.read().strip()
            if text:
                return text
        time.sleep(0.01)
    raise AssertionError(f"{path} never appeared")


class LiveDaemon:
    """clearanced at `path` with its map directory and log in `work_dir`, a 5 cm map."""

    def __init__(self, path, work_dir):
        port_file = os.path.join(work_dir, "port")
        self.log = open(os.path.join(work_dir, "daemon.log"), "w")
        self.process = subprocess.Popen([path, "--listen", "127.0.0.1:0", "--port-file", port_file, "--map-dir",
                                         os.path.join(work_dir, "maps"), "--voxel-size", "0.05"], stderr=self.log)
        self.address = "127.0.0.1:" + wait_for_file(port_file)

    def stop(self):
        self.process.send_signal(signal.SIGTERM)
        code = self.process.wait(timeout=30)
        self.log.close()
        assert code == 0, "clearanced did not exit cleanly"
