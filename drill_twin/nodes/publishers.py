"""The simulator's publishers: one per topic of `interface.topics.TOPICS`, fed by the pure builders.

Per published state (``publish_rate``): ``joint_states``, ``bit/wrench``, the Float64 scalars and
``bit/regime``; every ``metrics_period`` the windowed metrics; ``params`` latched; /clock.
"""
from __future__ import annotations

from rclpy.node import Node

from drill_twin.interface import messages, topics

__all__ = ['StatePublisher']


class StatePublisher:
    """The simulator's publishers of `messages.PUBLICATIONS`.

    Parameters
    ----------
    node : rclpy.node.Node
        The simulator node (publishers are created on it).
    """

    def __init__(self, node: Node) -> None:
        self._pubs = {topic: node.create_publisher(cls, topic, qos)
                      for topic, (cls, qos) in messages.PUBLICATIONS.items()}

    def publish_clock(self, t: float) -> None:
        """Publish /clock at simulated time `t` [s]."""
        self._pubs[topics.CLOCK].publish(messages.clock_msg(t))

    def publish(self, state, params) -> None:
        """Publish /clock and every state topic of one `BitState` (all finite, checked first).

        Raises
        ------
        ValueError
            A field of `state` is not finite (nothing of this state is published).
        """
        built = messages.state_messages(state, params)
        self.publish_clock(state.t)
        for topic, msg in built:
            self._pubs[topic].publish(msg)

    def publish_metrics(self, metrics) -> None:
        """Publish the windowed stick-slip metrics (`analysis.window.WindowMetrics`)."""
        for topic, msg in messages.metrics_messages(metrics):
            self._pubs[topic].publish(msg)

    def publish_params(self, params) -> None:
        """Publish (latched) the parameters of the running simulator."""
        self._pubs[topics.PARAMS].publish(messages.params_message(params))
