"""Shared fixtures: DDS kept on this host on a domain of its own, rclpy contexts, child nodes."""
import os
import random
import signal
import subprocess
import sys
import time

import pytest

# Before anything imports rclpy: discovery stays on localhost, on a domain no other run uses.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random().randint(1, 100)))
if 'AMENT_PREFIX_PATH' not in os.environ:
    os.environ['AMENT_PREFIX_PATH'] = sys.prefix


@pytest.fixture
def ros_domain(monkeypatch):
    """Pick a fresh ROS_DOMAIN_ID for one test (so concurrent node tests never see each other)."""
    domain = str(random.Random().randint(101, 232))  # Fast DDS allows 0..232; 1..100 are the runs'
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    return domain


@pytest.fixture
def ros_context(ros_domain):
    """Provide an initialised rclpy context of this test's domain; shut down afterwards."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_domain))
    yield ctx
    rclpy.try_shutdown(context=ctx)


def spin_until(executor, condition, timeout):
    """Spin `executor` until `condition()` is true or `timeout` [s] passes; return condition()."""
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return condition()


class Child:
    """A node in a child process that is always stopped: SIGINT, then SIGTERM, then SIGKILL."""

    def __init__(self, args, **kwargs):
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, **kwargs)

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send `sig`, wait up to `timeout` [s]; return (exit code, output)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                out, _ = self.proc.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                out, _ = self.proc.communicate()
            return None, out
        return self.proc.returncode, out


@pytest.fixture
def child_process():
    """Start child node processes by calling the fixture with their argv; all stop at the end."""
    children = []

    def start(args, **kwargs):
        child = Child(args, **kwargs)
        children.append(child)
        return child

    yield start
    for child in children:
        child.stop(signal.SIGKILL, timeout=5)
