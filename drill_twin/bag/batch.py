"""Write a batch run (``drill-twin simulate ... --bag PATH``) as the bag a live recording gives.

The messages come from the simulator node's own pure builders (nodes/_ros_io.py:
`state_messages`, `metrics_messages`, `params_message`) and its `MetricsWindow`, so a batch bag
holds the same topics, types, offered QoS, fields and CDR bytes as a live run recorded by the
recorder node (``/clock`` is not written, as the recorder never records it). The ``params`` topic
gets one message, at the first sample's time and before it; every trajectory sample becomes one
message per state topic, its log time the sample's simulated time; the windowed stick-slip
metrics follow the sample at which they fall due.
"""
from pathlib import Path
from typing import Any, Union

from .constants import CLOCK_TOPIC, DEFAULT_COMPRESSION
from .ros import MessageWriter

__all__ = ['write_trajectory_bag', 'DEFAULT_NAMESPACE']

DEFAULT_NAMESPACE = '/drill'  # the namespace the live twin runs in (drill_twin.live)


def write_trajectory_bag(trajectory: Any, path: Union[str, Path], overwrite: bool = False,
                         namespace: str = DEFAULT_NAMESPACE,
                         compression: str = DEFAULT_COMPRESSION,
                         metrics_period: float = 1.0) -> Path:
    """Write every sample of a batch trajectory into a new bag directory.

    Parameters
    ----------
    trajectory : drill_twin.model.simulator.Trajectory
        The sampled outputs (``trajectory[name]``, ``trajectory.flags()``) and their
        ``params``, SI units, t in [s].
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
    from ..model.kernel import OUTPUTS
    from ..model.simulator import BitState
    from ..nodes import _ros_io as io

    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''

    def name(topic: str) -> str:
        return topic if topic.startswith('/') else f'{prefix}/{topic}'

    params = trajectory.params
    columns = {key: trajectory[key] for key in OUTPUTS}
    flags = trajectory.flags()
    window = io.MetricsWindow(params.severity_window, metrics_period)
    with MessageWriter(path, overwrite=overwrite, compression=compression) as bag:
        for topic, (cls, qos) in io.PUBLICATIONS.items():
            if name(topic) != CLOCK_TOPIC:
                bag.add_topic(name(topic), cls, qos)
        if len(columns['t']):
            bag.write_message(name(io.PARAMS), io.params_message(params),
                              int(round(float(columns['t'][0]) * 1e9)))
        for i in range(len(columns['t'])):
            state = BitState(**{key: float(col[i]) for key, col in columns.items()},
                             **{key: bool(flag[i]) for key, flag in flags.items()})
            now_ns = int(round(state.t * 1e9))
            for topic, msg in io.state_messages(state):
                bag.write_message(name(topic), msg, now_ns)
            metrics = window.push(state)
            if metrics is not None:
                for topic, msg in io.metrics_messages(metrics):
                    bag.write_message(name(topic), msg, now_ns)
    return Path(path)
