"""Write a batch run (``drill-twin simulate ... --bag PATH``) as the bag a live recording gives.

The messages are built by the simulator node's own ``StatePublisher`` (nodes/_ros_io.py), handed a
stand-in node whose publishers write into a :class:`~drill_twin.bag.ros.MessageWriter` instead of
DDS: the same topics, types, fields and CDR bytes as a live run recorded by the recorder node
(``/clock`` is not written, as the recorder never records it). Every trajectory sample becomes one
message per topic; its log time is the sample's simulated time.
"""
from pathlib import Path
from typing import Any, Union

from .constants import CLOCK_TOPIC, DEFAULT_COMPRESSION
from .ros import MessageWriter

__all__ = ['write_trajectory_bag', 'DEFAULT_NAMESPACE']

DEFAULT_NAMESPACE = '/drill'  # the namespace the live twin runs in (drill_twin.live)


class _BagPublisher:
    """Duck-typed rclpy publisher: ``publish(msg)`` appends ``msg`` at the current sample time."""

    def __init__(self, capture: '_CaptureNode', topic: str, msg_type: type, qos: Any) -> None:
        self._capture, self._topic = capture, topic
        if topic != CLOCK_TOPIC:
            capture.bag.add_topic(topic, msg_type, qos)

    def publish(self, msg: Any) -> None:
        if self._topic != CLOCK_TOPIC:
            self._capture.bag.write_message(self._topic, msg, self._capture.now_ns)


class _CaptureNode:
    """Duck-typed rclpy node for ``StatePublisher``: resolves names in ``namespace``."""

    def __init__(self, bag: MessageWriter, namespace: str) -> None:
        self.bag, self.now_ns = bag, 0
        self._namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''

    def create_publisher(self, msg_type: type, topic: str, qos: Any, *args, **kwargs):
        name = topic if topic.startswith('/') else f'{self._namespace}/{topic}'
        return _BagPublisher(self, name, msg_type, qos)


def write_trajectory_bag(trajectory: Any, path: Union[str, Path], overwrite: bool = False,
                         namespace: str = DEFAULT_NAMESPACE,
                         compression: str = DEFAULT_COMPRESSION) -> Path:
    """Write every sample of a batch trajectory into a new bag directory.

    Parameters
    ----------
    trajectory : drill_twin.model.simulator.Trajectory
        The sampled outputs (``trajectory[name]``, ``trajectory.flags()``), SI units, t in [s].
    path : str or Path
        The bag directory to create.
    overwrite : bool
        Replace an existing bag at ``path``.
    namespace : str
        Namespace of the topic names (``/drill`` gives ``/drill/bit/wrench`` ...).
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression.

    Returns
    -------
    Path
        The bag directory.

    Raises
    ------
    BagError
        If the bag exists (and ``overwrite`` is false) or cannot be written.
    ValueError
        If a sample is not finite (from ``StatePublisher``).
    """
    from ..model.kernel import OUTPUTS
    from ..model.simulator import BitState
    from ..nodes._ros_io import StatePublisher

    columns = {name: trajectory[name] for name in OUTPUTS}
    flags = trajectory.flags()
    with MessageWriter(path, overwrite=overwrite, compression=compression) as bag:
        capture = _CaptureNode(bag, namespace)
        publisher = StatePublisher(capture)
        for i in range(len(columns['t'])):
            state = BitState(**{name: float(col[i]) for name, col in columns.items()},
                             **{name: bool(flag[i]) for name, flag in flags.items()})
            capture.now_ns = int(round(state.t * 1e9))
            publisher.publish(state)
    return Path(path)
