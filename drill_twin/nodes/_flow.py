"""The simulator's flow control: step only as fast as an acknowledging node (a recorder) writes.

The recorder acknowledges on its ``~/ack`` (rosgraph_msgs/Clock) the oldest of the newest stamps
it wrote on the state and drive-loop topics; `FlowControl.held_back` holds the next tick while it
would run more than `ticks` publish periods ahead of that. Without an acknowledgement for
`timeout` [s wall] it steps on (warned once) and holds again with the next one.
"""
from __future__ import annotations

import time
from typing import Any

__all__ = ['FlowControl']


class FlowControl:
    """Acknowledgement bookkeeping (module docstring); `topic` '' is off.

    Parameters
    ----------
    node : rclpy.node.Node
        For the logger.
    topic : str
        The acknowledgement topic ('' = no flow control).
    ticks : int
        Publish periods the simulator may run ahead of the last acknowledgement.
    timeout : float
        Without an acknowledgement for this long, step on [s wall].
    """

    def __init__(self, node: Any, topic: str, ticks: int, timeout: float) -> None:
        self._node, self.topic = node, topic
        self.ticks, self.timeout = int(ticks), float(timeout)
        self.waits = 0
        self._lost = False
        self.reset()

    def reset(self) -> None:
        """Start again at t = 0 (a simulator reset)."""
        self.acked, self._wall = 0.0, time.monotonic()

    def acknowledged(self, t: float) -> None:
        """Note an acknowledgement of simulated time `t` [s]."""
        self.acked, self._wall = t, time.monotonic()
        if self._lost:
            self._lost = False
            self._node.get_logger().info(f'acknowledgements on {self.topic} again')

    def held_back(self, t_next: float, publish_period: float) -> bool:
        """Tell whether the tick that reaches `t_next` [s] must wait (module docstring)."""
        if not self.topic:
            return False
        if t_next - self.acked <= self.ticks * publish_period + 1e-9:
            return False
        if time.monotonic() - self._wall > self.timeout:
            if not self._lost:
                self._lost = True
                self._node.get_logger().warning(
                    f'no acknowledgement on {self.topic} for {self.timeout:g} s: stepping on '
                    'without flow control')
            return False
        self.waits += 1
        return True
