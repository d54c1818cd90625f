"""The view's frames: Foxglove's own ``foxglove.FrameTransforms`` for the 3-D panel (no tf needed).

One tree rooted at the markers' frame ``drill`` (z up, the top drive at the origin): ``top_drive``
at the origin turned about z by the top-drive angle theta, ``bit`` at z = -(L1 + L2) turned by the
bit angle phi -- so the string (markers, frame ``drill``), the bit's wrench (frame ``bit``) and the
top drive's commands (frame ``top_drive``) sit in one scene. One FrameTransforms message per
``joint_states`` message, at its header stamp (simulated time); the depth comes from the latched
``params`` topic. Sent while a client subscribes to the channel (`topics.VIEW_FRAMES`).
"""
from __future__ import annotations

import math
from typing import Optional

import yaml
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from drill_twin.interface import topics

__all__ = ['FramePublisher', 'FRAME_BIT', 'FRAME_TOP_DRIVE']

FRAME_BIT, FRAME_TOP_DRIVE = 'bit', 'top_drive'   # the frames the twin's messages name


class FramePublisher:
    """Turn ``joint_states`` (+ ``params``) into FrameTransforms on a channel of the server.

    Parameters
    ----------
    foxglove : module
        The foxglove-sdk module.
    context : foxglove.Context
        The server's context.
    namespace : str
        The twin's namespace (``/drill``): the channel is ``<namespace>/frames``.
    """

    def __init__(self, foxglove, context, namespace: str) -> None:
        from foxglove.channels import FrameTransformsChannel
        from foxglove import messages
        self._m = messages
        prefix = namespace.rstrip('/')
        self.topic = f'{prefix}/{topics.VIEW_FRAMES}'
        self.joint_topic = f'{prefix}/{topics.JOINT_STATES}'
        self.params_topic = f'{prefix}/{topics.PARAMS}'
        self._channel = FrameTransformsChannel(self.topic, context=context)
        self.depth: Optional[float] = None   # L1 + L2 [m], once params arrived
        self.watched = lambda: True          # set by the view: is the channel subscribed?
        self.sent = 0

    @property
    def consumers(self) -> dict:
        """Topic -> callback ``(data, log_time)`` for the topic forwarder."""
        return {self.joint_topic: self.on_joint_states, self.params_topic: self.on_params}

    def on_params(self, data: bytes, log_time: int) -> None:
        """Take the string's length L1 + L2 [m] from a ``params`` message (YAML)."""
        try:
            raw = yaml.safe_load(deserialize_message(data, String).data)
            depth = float(raw['L1']) + float(raw['L2'])
        except (yaml.YAMLError, KeyError, TypeError, ValueError):
            return
        if math.isfinite(depth):
            self.depth = depth

    def transforms(self, theta: float, phi: float, stamp_ns: int):
        """Return the FrameTransforms at `stamp_ns` [ns] for angles theta, phi [rad]."""
        m = self._m
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = m.Timestamp(sec=sec, nsec=nsec)

        def frame(child: str, z: float, angle: float):
            half = 0.5 * angle
            return m.FrameTransform(
                timestamp=stamp, parent_frame_id=topics.MARKER_FRAME, child_frame_id=child,
                translation=m.Vector3(x=0.0, y=0.0, z=z),
                rotation=m.Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)))
        return m.FrameTransforms(transforms=[frame(FRAME_TOP_DRIVE, 0.0, theta),
                                             frame(FRAME_BIT, -self.depth, phi)])

    def on_joint_states(self, data: bytes, log_time: int) -> None:
        """Send the frames of one ``joint_states`` message (nothing before params arrived)."""
        if self.depth is None or not self.watched():
            return
        msg = deserialize_message(data, JointState)
        angle = dict(zip(msg.name, msg.position))
        if FRAME_TOP_DRIVE in angle and FRAME_BIT in angle:
            self._channel.log(self.transforms(angle[FRAME_TOP_DRIVE], angle[FRAME_BIT],
                                              log_time), log_time=log_time)
            self.sent += 1
