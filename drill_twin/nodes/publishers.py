"""The simulator's publishers: one per topic of `interface.topics.TOPICS`, fed by the pure builders.

Per published state (``publish_rate``): ``joint_states``, ``bit/wrench``, the stamped depth of cut
and W0 set-point, the Float64 scalars and ``bit/regime``; the drive measurement on its own
(`publish_measurement`, through the sensors `sensors`: every ``measurement_rate`` with the ideal
drive, every control period with the drive loop); every ``metrics_period`` the windowed
metrics; every 1 / ``profile_rate`` the string (``profile``, ``markers``, ``profile/stuck``);
``params`` latched;
/clock.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node

from drill_twin.interface import messages, topics
from drill_twin.nodes._measurement import SurfaceSensors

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
        self._markers: messages.StringMarkers | None = None
        self._names: list[str] = []
        self.sensors = SurfaceSensors()   # the measurement's sensors (the node configures them)

    def profile_messages(self, profile, state, params, stuck=None) -> tuple:
        """Build ``profile``, ``markers`` and ``profile/stuck`` of one `sampled_profile`.

        `profile` is (t, x, omega, tau), `stuck` its mask (`Simulator.stuck`; None: no point
        stuck).

        The profile is stamped with its own time, the markers with the state's (`state`, a
        `BitState`: the angles phi and theta that turn the bit and top-drive arrows). Built
        apart from `publish_profile` so the simulator builds them before a tick's deadline.

        Raises
        ------
        ValueError
            A value is not finite.
        """
        t, x, omega, tau = profile
        markers = self._markers
        if (markers is None or markers.x.shape != x.shape or not np.array_equal(markers.x, x)
                or markers.omega_red != 3.0 * params.Omega0):   # a new grid (a reset)
            markers = self._markers = messages.StringMarkers(x, params)
            self._names = messages.profile_names(x)
        if stuck is None:
            stuck = np.zeros(x.shape, dtype=bool)
        return (messages.profile_message(t, x, omega, tau, self._names),
                markers.message(state.t, omega, state.phi, state.theta, stuck),
                messages.stuck_message(t, x, stuck, self._names))

    def readers(self) -> dict[str, int]:
        """Return the /diagnostics values ``readers <topic>`` (`messages.writer_readers`)."""
        return messages.writer_readers(self._pubs)

    def publish_profile(self, built: tuple) -> None:
        """Publish what `profile_messages` built."""
        profile_msg, markers_msg, stuck_msg = built
        self._pubs[topics.PROFILE].publish(profile_msg)
        self._pubs[topics.MARKERS].publish(markers_msg)
        self._pubs[topics.PROFILE_STUCK].publish(stuck_msg)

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
            if topic != topics.DRIVE_MEASUREMENT:   # on its own schedule: `publish_measurement`
                self._pubs[topic].publish(msg)

    def publish_measurement(self, state) -> None:
        """Publish the top_drive/measurement of a `BitState` as `sensors` read it."""
        self._pubs[topics.DRIVE_MEASUREMENT].publish(self.sensors.message(state))

    def publish_metrics(self, metrics) -> None:
        """Publish the windowed stick-slip metrics (`analysis.window.WindowMetrics`)."""
        for topic, msg in messages.metrics_messages(metrics):
            self._pubs[topic].publish(msg)

    def publish_params(self, params) -> None:
        """Publish (latched) the parameters of the running simulator."""
        self._pubs[topics.PARAMS].publish(messages.params_message(params))
