"""Write a batch run (``drill-twin simulate ... --bag PATH``) as the bag a live recording gives.

The messages come from the simulator node's own pure builders (`drill_twin.interface.messages`:
`state_messages`, `metrics_messages`, `params_message`) and its `MetricsWindow`, so a batch bag
holds the same topics, types, offered QoS, fields and CDR bytes as a live run recorded by the
recorder node, but for ``/clock`` and ``/diagnostics``, which the recorder adds (a batch run has
no clock to follow and no stepping to diagnose; the log times are the simulated times). The
``params`` topic gets one message, at the first sample's time and before it; every trajectory
sample becomes one message per state topic, its log time the sample's simulated time; the
windowed stick-slip metrics follow the sample at which they fall due.

The state along the string (``profile``, ``markers``, ``profile/stuck``) is written when the
caller gives the profiles: a list of (t, x, omega, tau) as
`drill_twin.interface.messages.sampled_profile` takes them, optionally with a fifth element, the
`Simulator.stuck` mask (none stuck without it), e.g. from `run_profiled`, which runs a simulator
once in chunks of 1 / profile_rate and samples the string between them (the same samples as one
`Simulator.run`). Without profiles the bag has neither topic.
"""
import math
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from drill_twin.analysis.window import MetricsWindow
from drill_twin.bag import MessageWriter
from drill_twin.bag.constants import CLOCK_TOPIC, DEFAULT_COMPRESSION
from drill_twin.interface import messages as io
from drill_twin.interface import topics
from drill_twin.errors import ConfigError
from drill_twin.model.signals import COLUMNS, BitState

__all__ = ['write_trajectory_bag', 'run_profiled', 'DEFAULT_NAMESPACE']

DEFAULT_NAMESPACE = topics.NAMESPACE


def write_trajectory_bag(trajectory: Any, path: Union[str, Path], overwrite: bool = False,
                         namespace: str = DEFAULT_NAMESPACE,
                         compression: str = DEFAULT_COMPRESSION,
                         metrics_period: float = 1.0,
                         profiles: Optional[Sequence[tuple]] = None) -> Path:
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
    profiles : sequence of (t, x, omega, tau), optional
        The string at times t [s] (x [m], omega [rad/s], tau = G J dPhi/dx [N m] at the grid
        points; `run_profiled` gives them): written as ``profile`` and ``markers`` messages at
        log time t, the markers' angles interpolated from the trajectory's phi and theta.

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
    profiles = sorted(profiles or (), key=lambda p: p[0])
    skipped = () if profiles else tuple(topics.PROFILE_TOPICS)
    pending = iter(_string_messages(trajectory, profiles))
    due = next(pending, None)
    with MessageWriter(path, overwrite=overwrite, compression=compression) as bag:
        for topic, (cls, qos) in io.PUBLICATIONS.items():
            if name(topic) != CLOCK_TOPIC and topic not in skipped:
                bag.add_topic(name(topic), cls, qos)
        if len(columns[0]):
            bag.write_message(name(topics.PARAMS), io.params_message(params),
                              int(round(float(columns[0][0]) * 1e9)))
        for row in zip(*columns):
            state = BitState(*(float(x) for x in row))
            now_ns = int(round(state.t * 1e9))
            while due is not None and due[0] <= now_ns:   # the string, in time order
                bag.write_message(name(due[1]), due[2], due[0])
                due = next(pending, None)
            for topic, msg in io.state_messages(state, params):
                bag.write_message(name(topic), msg, now_ns)
            metrics = window.push(state)
            if metrics is not None:
                for topic, msg in io.metrics_messages(metrics):
                    bag.write_message(name(topic), msg, now_ns)
        while due is not None:
            bag.write_message(name(due[1]), due[2], due[0])
            due = next(pending, None)
    return Path(path)


def _string_messages(trajectory: Any, profiles: Sequence[tuple]):
    """Yield (log time [ns], topic, message): ``profile``, ``markers``, ``profile/stuck``."""
    if not profiles:
        return
    t = trajectory['t']
    markers, names = None, None
    for when, x, omega, tau, *held in profiles:
        x = np.asarray(x, dtype=np.float64)
        stuck = np.asarray(held[0], dtype=bool) if held else np.zeros(x.shape, dtype=bool)
        if markers is None or markers.x.shape != x.shape or not np.array_equal(markers.x, x):
            markers, names = io.StringMarkers(x, trajectory.params), io.profile_names(x)
        phi = float(np.interp(when, t, trajectory['phi'])) if len(t) else 0.0
        theta = float(np.interp(when, t, trajectory['theta'])) if len(t) else 0.0
        ns = int(round(float(when) * 1e9))
        yield ns, topics.PROFILE, io.profile_message(when, x, omega, tau, names)
        yield ns, topics.MARKERS, markers.message(when, omega, phi, theta, stuck)
        yield ns, topics.PROFILE_STUCK, io.stuck_message(when, x, stuck, names)


def run_profiled(sim: Any, duration: float, sample_period: float, profile_rate: float,
                 progress: Optional[Callable[[float, float], None]] = None
                 ) -> tuple[Any, list[tuple]]:
    """Run `sim` once for `duration` [s], sampling the string every 1 / `profile_rate` [s].

    The run goes in chunks of 1 / profile_rate (a whole number of `sample_period`s) with the
    string sampled (`messages.sampled_profile`) at the start and after each chunk; the samples
    are those one ``sim.run(duration, sample_period)`` gives (the simulator continues its sample
    times across calls).

    Parameters
    ----------
    sim : drill_twin.model.simulator.Simulator
        The simulator, at its start.
    duration, sample_period : float
        As `Simulator.run` [s].
    profile_rate : float
        Profiles per simulated second [Hz], in (0, 1 / sample_period].
    progress : callable, optional
        ``progress(t_done, duration)`` after each chunk [s].

    Returns
    -------
    (Trajectory, list of (t, x, omega, tau, stuck))
        The sampled outputs, and the string at t = 0, 1 / profile_rate, ... (`stuck`: the
        `Simulator.stuck` mask)

    Raises
    ------
    ConfigError
        A rate outside that range, or a bad duration or sample period (`Simulator.run`).
    """
    from drill_twin.model.simulator import Trajectory

    if not (math.isfinite(profile_rate) and 0.0 < profile_rate <= 1.0 / sample_period + 1e-9):
        raise ConfigError('profile_rate', profile_rate,
                          f'in (0, {1.0 / sample_period:g}] Hz (at most one per sample)')
    per_chunk = max(1, int(round(1.0 / (profile_rate * sample_period))))
    samples = int(round(duration / sample_period))
    profiles = [(*io.sampled_profile(sim), sim.stuck())]
    parts, done = [], 0
    while done < samples:
        n = min(per_chunk, samples - done)
        parts.append(sim.run(n * sample_period, sample_period).data)
        done += n
        profiles.append((*io.sampled_profile(sim), sim.stuck()))
        if progress is not None:
            progress(done * sample_period, duration)
    if not parts:   # too short for one sample: let run name the problem
        sim.run(duration, sample_period)
    data = np.concatenate(parts)
    return Trajectory(data=data, params=sim.params, start=sim.start), profiles
