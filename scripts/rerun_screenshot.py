#!/usr/bin/env python3
"""Screenshot Rerun's viewer on a recording, without a display: rerun_screenshot.py RUN.rrd OUT.png

Starts the viewer headless on a free loopback port (1280x800), streams the recording into it,
waits until its start-up notifications have faded, saves a screenshot, stops the viewer.

Why not `rerun RUN.rrd --headless --screenshot-to OUT.png`: that works, but shoots the moment the
file is loaded, while the viewer's start-up notices (software renderer, gRPC port) still cover
the top right of the window.

Needs `pip install rerun-sdk==0.36.3` and a Vulkan driver (`apt-get install -y mesa-vulkan-drivers`:
the viewer then renders on the CPU).
"""

import os
import socket
import subprocess
import sys
import time

import rerun as rr
import rerun.experimental as rx
import rerun_cli

SETTLE_S = 8.0


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(port, timeout_s=60.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.2)
    sys.exit(f"the viewer did not listen on port {port} within {timeout_s} s")


def wait_for_file(path, timeout_s=60.0):
    """The viewer writes the picture after answering the request: wait until it is complete."""
    deadline, last = time.monotonic() + timeout_s, -1
    while time.monotonic() < deadline:
        size = os.path.getsize(path) if os.path.exists(path) else 0
        if size > 0 and size == last:
            return
        last = size
        time.sleep(0.5)
    sys.exit(f"the viewer wrote no screenshot to {path} within {timeout_s} s")


def main(rrd, png):
    # The viewer binary itself (not the `rerun` wrapper script), so that stopping it stops it.
    viewer_bin = os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
    port = free_port()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    viewer = subprocess.Popen(
        [viewer_bin, "--headless", "--bind", "127.0.0.1", "--port", str(port), "--window-size", "1280x800",
         "--hide-welcome-screen"],
        stdout=subprocess.DEVNULL,
    )
    try:
        wait_for(port)
        rr.init("multicon")
        rr.connect_grpc(url)
        rr.log_file_from_path(rrd)
        time.sleep(SETTLE_S)
        rr.disconnect()
        if os.path.exists(png):
            os.remove(png)
        rx.ViewerClient.connect(url).save_screenshot(png)
        wait_for_file(png)
    finally:
        viewer.terminate()
        viewer.wait(timeout=30)
    print(f"screenshot: {png}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
