"""Spin a test's rclpy node until a condition holds (shared by the tests that drive real node processes)."""

from __future__ import annotations

import time


def wait_for(node, cond, timeout: float, what: str, procs=()) -> None:
    """Spin ``node`` until ``cond()``; fail when ``timeout`` s pass or a process in ``procs`` exits."""
    import rclpy

    deadline = time.monotonic() + timeout
    while not cond():
        for p in procs:
            assert p.poll() is None, f"{p.args[0]} exited ({p.returncode}) waiting for {what}"
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        rclpy.spin_once(node, timeout_sec=0.01)
