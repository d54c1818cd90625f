"""Write a batch run (``drill-twin simulate ... --bag PATH``) as the bag a live recording gives.

The messages come from the simulator node's own pure builders (`drill_twin.interface.messages`:
`state_messages`, `metrics_messages`, `params_message`) and its `MetricsWindow`, so a batch bag
holds the same topics, types, offered QoS, fields and CDR bytes as a live run recorded by the
recorder node (``/clock`` is not written, as the recorder never records it). The ``params`` topic
gets one message, at the first sample's time and before it; every trajectory sample becomes one
message per state topic, its log time the sample's simulated time; the windowed stick-slip
metrics follow the sample at which they fall due.
"""
from pathlib import Path
from typing import Any, Union

from drill_twin.analysis.window import MetricsWindow
from drill_twin.bag import MessageWriter
from drill_twin.bag.constants import CLOCK_TOPIC, DEFAULT_COMPRESSION
from drill_twin.interface import messages as io
from drill_twin.interface import topics
from drill_twin.model.signals import COLUMNS, BitState

__all__ = ['write_trajectory_bag', 'DEFAULT_NAMESPACE']

DEFAULT_NAMESPACE = topics.NAMESPACE


def write_trajectory_bag(trajectory: Any, path: Union[str, Path], overwrite: bool = False,
                         namespace: str = DEFAULT_NAMESPACE,
                         compression: str = DEFAULT_COMPRESSION,
                         metrics_period: float = 1.0) -> Path:
    """Write every sample of a batch trajectory into a new bag directory.

    Parameters
    ----------
    trajectory : drill_twin.model.simulator.Trajectory
        The sampled outputs (``trajectory[name]``) and their ``params``, SI units, t in [s].
    path : str or Path
        The bag directory to create.
    overwrite : bool
        Replace an existing bag at ``path``.
    namespace : str
        Namespace of the topic names (``/drill`` gives ``/drill/bit/wrench`` ...).
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression.
    metrics_period : float
        Period of the windowed metrics (``bit/severity`` ...), as the sim node's parameter of
        that name [s] of simulated time; the window is ``trajectory.params.severity_window``.

    Returns
    -------
    Path
        The bag directory.

    Raises
    ------
    BagError
        If the bag exists (and ``overwrite`` is false) or cannot be written.
    ValueError
        If a sample is not finite (from ``state_messages``).
    """
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''

    def name(topic: str) -> str:
        return topic if topic.startswith('/') else f'{prefix}/{topic}'

    params = trajectory.params
    columns = [trajectory[key] for key in COLUMNS]
    window = MetricsWindow.of(params, metrics_period)
    with MessageWriter(path, overwrite=overwrite, compression=compression) as bag:
        for topic, (cls, qos) in io.PUBLICATIONS.items():
            if name(topic) != CLOCK_TOPIC:
                bag.add_topic(name(topic), cls, qos)
        if len(columns[0]):
            bag.write_message(name(topics.PARAMS), io.params_message(params),
                              int(round(float(columns[0][0]) * 1e9)))
        for row in zip(*columns):
            state = BitState(*(float(x) for x in row))
            now_ns = int(round(state.t * 1e9))
            for topic, msg in io.state_messages(state, params):
                bag.write_message(name(topic), msg, now_ns)
            metrics = window.push(state)
            if metrics is not None:
                for topic, msg in io.metrics_messages(metrics):
                    bag.write_message(name(topic), msg, now_ns)
    return Path(path)
