"""A drill-twin run read back from its bag: uniformly sampled float64 arrays in SI units.

`load_run` reads a bag recorded live or written by a batch run (the topics of
`drill_twin.interface.topics`): time from the ``joint_states`` header stamps, every signal from that
JointState except the depth of cut, which comes from its Float64 topic aligned to those stamps.

Which parameters produced a bag: the caller's `Params` when given; else the bag's ``<ns>/params``
topic (the simulator publishes its `Params.as_dict()` as YAML there, latched, and batch bags carry
it too; the last message wins); else the file `drill_twin_run.yaml` that `drill_twin.apps.paper`
writes next to its ``metadata.yaml`` (`write_run_info`); else `config/paper.yaml` is assumed
(and the titles say so).

`load_profiles` reads the state along the string (``<ns>/profile``, sensor_msgs/JointState: depth,
omega, torque per grid point) when the bag has it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from drill_twin.bag import BagReader, deserialize
from drill_twin.pipeline.batch import describe
from drill_twin.errors import BagError, ConfigError
from drill_twin.model.params import Params, load_params
from drill_twin.model.signals import JOINTS, SCALAR_TOPICS

__all__ = ['RUN_FILE', 'REQUIRED', 'RunSignals', 'Profiles', 'load_run', 'load_profiles',
           'write_run_info', 'MAX_PROFILES']

RUN_FILE = 'drill_twin_run.yaml'   # provenance file in a bag directory (write_run_info)
REQUIRED = ('omega', 'T', 'W', 'v', 'd')   # the signals `summarize` needs
_UNIFORM_RTOL = 1e-3               # allowed deviation of a time step from the median step [-]
_MAX_LAG = 3                       # receive times may lag the state stamps by this many steps
_Series = tuple[str, np.ndarray, np.ndarray]   # (source, stamps [ns], values)
_JOINT_TYPE, _FLOAT_TYPE = 'sensor_msgs/msg/JointState', 'std_msgs/msg/Float64'
_STRING_TYPE = 'std_msgs/msg/String'
MAX_PROFILES = 4000   # profiles `load_profiles` keeps at most (evenly thinned beyond) [-]


@dataclass(frozen=True, eq=False)
class Profiles:
    """The string along time, read from a bag's ``profile`` topic (SI units).

    Attributes
    ----------
    t : numpy.ndarray
        Profile stamps [s], increasing.
    x : numpy.ndarray
        Depths of the grid points [m], 0 (top drive) to L1 + L2 (bit).
    omega : numpy.ndarray
        Angular speed [rad/s], shape (len(t), len(x)).
    torque : numpy.ndarray
        Torque transmitted down through x [N m], shape (len(t), len(x)).
    topic : str
        The topic read.
    stride : int
        Every stride-th profile was kept (`MAX_PROFILES`).
    """

    t: np.ndarray
    x: np.ndarray
    omega: np.ndarray
    torque: np.ndarray
    topic: str
    stride: int = 1


@dataclass(frozen=True, eq=False)
class RunSignals:
    """A run read from a bag: uniformly sampled float64 arrays in SI units.

    Attributes
    ----------
    path : pathlib.Path
        The bag.
    t : numpy.ndarray
        Sample times, simulated time [s].
    signals : dict of str to numpy.ndarray
        'omega' [rad/s], 'T' [N m], 'W' [N], 'v' [m/s], 'd' [m] always; 'U' [m], 'phi' [rad],
        'theta' [rad], 'theta_dot' [rad/s], 'surface_torque' [N m] when the bag has them; 'W0'
        [N], the set-point in force, from its topic or else the run's nominal W0.
    sample_period : float
        Median time step [s].
    params : Params
        The parameters of the run (see `params_source`).
    params_source : str
        'bag' (its params topic, else its drill_twin_run.yaml), 'caller', or
        'assumed: config/paper.yaml'.
    sources : dict of str to str
        Signal name -> the topic (and field) it was read from; 'params' -> the topic or file
        the parameters came from, when from the bag.
    info : dict
        The bag's drill_twin_run.yaml content (empty when it has none).
    """

    path: Path
    t: np.ndarray
    signals: dict[str, np.ndarray]
    sample_period: float
    params: Params
    params_source: str
    sources: dict[str, str] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def title(self) -> str:
        """The model and alpha of the run, e.g. 'M2 (alpha = 1.00, N1 = 64)' [-]."""
        text = describe(self.params)
        if self.params_source.startswith('assumed'):
            return f'{text}, parameters assumed (config/paper.yaml)'
        return text


def write_run_info(bag: str | Path, params: Params, **info: Any) -> Path:
    """Record in bag directory `bag` the parameters (and e.g. start, run name) that produced it.

    Parameters
    ----------
    bag : str or pathlib.Path
        An existing bag directory.
    params : Params
        The run's parameters.
    **info
        Further plain values to keep (``start='paper'``, ``sample_period=0.01`` [s], ...).

    Returns
    -------
    pathlib.Path
        The file written, ``<bag>/drill_twin_run.yaml``.
    """
    path = Path(bag) / RUN_FILE
    path.write_text(yaml.safe_dump({**info, 'params': params.as_dict()}, sort_keys=False))
    return path


def _read_run_info(bag: Path) -> dict[str, Any]:
    path = (bag if bag.is_dir() else bag.parent) / RUN_FILE
    if not path.is_file():
        return {}
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(path, f'is not readable YAML ({str(exc).splitlines()[0]})') from None
    if not isinstance(raw, dict) or not isinstance(raw.get('params'), dict):
        raise BagError(path, 'has no params mapping')
    return raw


def _read_params_topic(reader: Any, path: Path, topic: str) -> Params | None:
    """Read `Params` from the last message on String topic `topic` (None without any)."""
    text = None
    for rec in reader.records([topic]):
        text = deserialize(rec.data, rec.type_name).data
    if text is None:
        return None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagError(path, f'{topic}: not readable YAML ({str(exc).splitlines()[0]})') from None
    if not isinstance(raw, dict):
        raise BagError(path, f'{topic}: not a mapping of parameter keys')
    try:
        return Params.from_dict(raw)
    except ConfigError as exc:
        raise ConfigError(f'{path} {topic}: {exc.key}', exc.value, exc.allowed) from None


def _pick_namespace(path: Path, topics: Mapping[str, Any], namespace: str | None) -> str:
    """Find the namespace of the twin's topics: '<ns>/joint_states' or '<ns>/bit/angular_speed'."""
    if namespace is not None:
        return '/' + namespace.strip('/') if namespace.strip('/') else ''
    found = sorted({name.rsplit(suffix, 1)[0] for name, info in topics.items()
                    for suffix, kind in (('/joint_states', _JOINT_TYPE),
                                         ('/bit/angular_speed', _FLOAT_TYPE))
                    if name.endswith(suffix) and info.type_name == kind})
    if not found:
        raise BagError(path, 'holds no drill_twin bit topics (<ns>/joint_states JointState or '
                             '<ns>/bit/angular_speed Float64); topics: '
                             + (', '.join(sorted(topics)) or 'none'))
    return '/drill' if '/drill' in found else found[0]


def _read_joints(reader: Any, path: Path, topic: str) -> dict[str, _Series]:
    """Signal -> (source, header stamps [ns], values) from a JointState topic."""
    stamps, rows, names = [], [], None
    for rec in reader.records([topic]):
        msg = deserialize(rec.data, rec.type_name)
        if names is None:
            names = list(msg.name)
        elif list(msg.name) != names:
            raise BagError(path, f'{topic}: joint names change from {names} to {list(msg.name)}')
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        rows.append(tuple(msg.position) + tuple(msg.velocity) + tuple(msg.effort))
    n = len(names or [])
    if not rows or len({len(r) for r in rows}) != 1 or len(rows[0]) != 3 * n:
        return {}
    ns, table = np.asarray(stamps, dtype=np.int64), np.asarray(rows, dtype=np.float64)
    parts = {'position': 0, 'velocity': 1, 'effort': 2}
    return {signal: (f'{topic} {joint} {field}', ns,
                     table[:, parts[field] * n + names.index(joint)])
            for (joint, field), signal in JOINTS.items() if joint in names}


def _read_scalars(reader: Any, topics: dict[str, str]) -> dict[str, _Series]:
    """Signal -> (source, log times [ns], values) from Float64 topics (topic -> signal)."""
    got: dict[str, tuple[list, list]] = {topic: ([], []) for topic in topics}
    for rec in reader.records(list(topics)):
        got[rec.topic][0].append(rec.log_time_ns)
        got[rec.topic][1].append(deserialize(rec.data, rec.type_name).data)
    return {topics[topic]: (f'{topic} (log time)', np.asarray(ns, dtype=np.int64),
                            np.asarray(values, dtype=np.float64))
            for topic, (ns, values) in got.items() if ns}


def _time_base(path: Path, source: str, stamps: np.ndarray) -> tuple[np.ndarray, float]:
    if stamps.size < 8:
        raise BagError(path, f'{source}: {stamps.size} samples; at least 8 are needed')
    steps = np.diff(stamps)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise BagError(path, f'{source}: time does not increase at sample {i + 1} '
                             f'(t = {stamps[i] * 1e-9:.9g} s twice or backwards)')
    step = float(np.median(steps))
    dev = np.abs(steps - step)
    if dev.max() > _UNIFORM_RTOL * step:
        i = int(np.argmax(dev))
        raise BagError(path, f'{source}: not uniformly sampled: step {steps[i] * 1e-9:.9g} s at '
                             f't = {stamps[i] * 1e-9:.9g} s against the usual {step * 1e-9:.9g} '
                             's (dropped messages?)')
    return stamps * 1e-9, step * 1e-9


def _align(base_ns: np.ndarray, step_ns: float, ns: np.ndarray, values: np.ndarray
           ) -> np.ndarray | None:
    """Put `values` on the base stamps (NaN where a tick has no value), or None if they do not fit.

    Log times within half a step of the stamps match directly. Otherwise the log times are receive
    times: one message per tick, lagging (or, on a stale /clock, leading) the stamps by up to
    `_MAX_LAG` steps, and possibly starting late or ending early (a recorder that joined mid-run).
    """
    i = np.searchsorted(ns, base_ns)
    lo, hi = np.clip(i - 1, 0, ns.size - 1), np.clip(i, 0, ns.size - 1)
    near = np.where(np.abs(ns[lo] - base_ns) <= np.abs(ns[hi] - base_ns), lo, hi)
    if np.all(np.abs(ns[near] - base_ns) <= 0.5 * step_ns):
        return values[near]
    if ns.size == base_ns.size:   # e.g. receive times on another clock: one message per tick
        return values.copy()
    n = ns.size
    if n == 0 or n > base_ns.size:
        return None
    guess = int(round((ns[0] - base_ns[0]) / step_ns))
    starts = range(max(0, guess - _MAX_LAG), min(base_ns.size - n, guess + _MAX_LAG) + 1)
    fits = [(float(np.median(np.abs(ns - base_ns[s:s + n]))), s) for s in starts]
    if not fits or min(fits)[0] > _MAX_LAG * step_ns:
        return None
    start = min(fits)[1]
    out = np.full(base_ns.size, np.nan)
    out[start:start + n] = values
    return out


def load_run(path: str | Path, params: Params | None = None,
             namespace: str | None = None) -> RunSignals:
    """Read a drill_twin bag (live or batch) into uniformly sampled SI arrays.

    The time base is the header stamp (simulated time) of ``<ns>/joint_states``, else the log
    time of ``<ns>/bit/angular_speed``; it must be uniform. A signal the JointState lacks (the
    depth of cut always) comes from its Float64 topic by log time: the nearest stamp within half
    a step, or else one message per sample when the counts agree.

    Parameters
    ----------
    path : str or pathlib.Path
        Bag directory, its metadata.yaml, or an .mcap file.
    params : Params, optional
        The run's parameters; by default the bag's ``<ns>/params`` topic (its last message), else
        its drill_twin_run.yaml, else config/paper.yaml.
    namespace : str, optional
        Namespace of the twin's topics; found from the topic names by default ('/drill' when
        there are several).

    Returns
    -------
    RunSignals
        The arrays, the sampling period [s] and the parameters.

    Raises
    ------
    BagError
        The path is not a readable bag, lacks a needed topic, or is not uniformly sampled.
    ConfigError
        The bag's recorded parameters (params topic or drill_twin_run.yaml) are invalid.
    """
    bag = Path(path)
    ns, found, from_topic = _read_run_topics(bag, params, namespace)
    joint = f'{ns}/joint_states'
    if 'omega' not in found:
        raise BagError(bag, f'has no bit speed: neither {joint} (joint "bit") nor '
                            f'{ns}/bit/angular_speed')
    source, t, dt, signals, sources = _sampled(bag, found)
    missing = [name for name in REQUIRED if name not in signals]
    if missing:
        raise BagError(bag, f'lacks {", ".join(missing)} on the time base of {source} (needed: '
                            f'{joint} with joints bit and bit_axial, {ns}/bit/depth_of_cut)')
    info = _read_run_info(bag)
    chosen, how = _run_params(bag, params, from_topic, f'{ns}/params', info, sources)
    if 'W0' not in signals:   # a bag from before the set-point was recorded: the nominal one
        signals['W0'], sources['W0'] = np.full(t.size, chosen.W0), 'params W0 (nominal)'
    return RunSignals(path=bag, t=t, signals=signals, sample_period=dt, params=chosen,
                      params_source=how, sources=sources, info=info)


def _read_run_topics(bag: Path, params: Params | None, namespace: str | None
                     ) -> tuple[str, dict[str, _Series], Params | None]:
    """Read the signals' series and (unless `params`) the params topic: (ns, series, params)."""
    with BagReader(bag) as reader:
        topics = reader.topics
        ns = _pick_namespace(bag, topics, namespace)
        joint = f'{ns}/joint_states'
        found = {}
        if joint in topics and topics[joint].type_name == _JOINT_TYPE:
            found = _read_joints(reader, bag, joint)
        scalars = {f'{ns}/{topic}': signal for topic, signal in SCALAR_TOPICS.items()
                   if signal not in found and f'{ns}/{topic}' in topics
                   and topics[f'{ns}/{topic}'].type_name == _FLOAT_TYPE}
        found.update(_read_scalars(reader, scalars) if scalars else {})
        params_topic = f'{ns}/params'
        from_topic = None
        if (params is None and params_topic in topics
                and topics[params_topic].type_name == _STRING_TYPE):
            from_topic = _read_params_topic(reader, bag, params_topic)
    return ns, found, from_topic


def _sampled(bag: Path, found: dict[str, _Series]) -> tuple:
    """Put every series on the bit speed's time base: (its source, t, dt, signals, sources).

    Keeps the ticks every signal covers (a recorder that joined mid-run misses some at the ends).
    """
    source, base_ns, omega = found['omega']
    t, dt = _time_base(bag, source, base_ns)
    signals, sources = {}, {}
    for name, (src, ns_, values) in found.items():
        aligned = _align(base_ns, dt * 1e9, ns_, values)
        if aligned is not None:
            signals[name], sources[name] = aligned, src
    covered = np.logical_and.reduce([np.isfinite(x) for x in signals.values()])
    if covered.any() and not covered.all():
        first, last = np.flatnonzero(covered)[[0, -1]]
        if covered[first:last + 1].all():
            t = t[first:last + 1]
            signals = {name: x[first:last + 1] for name, x in signals.items()}
    return source, t, dt, signals, sources


def _run_params(bag: Path, params: Params | None, from_topic: Params | None, params_topic: str,
                info: dict, sources: dict[str, str]) -> tuple[Params, str]:
    """Choose the run's parameters (see `load_run`): (params, params_source); notes the source."""
    if params is not None:
        return params, 'caller'
    if from_topic is not None:
        sources['params'] = params_topic
        return from_topic, 'bag'
    if info:
        try:
            chosen = Params.from_dict(info['params'])
        except ConfigError as exc:
            raise ConfigError(f'{bag / RUN_FILE}: {exc.key}', exc.value, exc.allowed) from None
        sources['params'] = str((bag if bag.is_dir() else bag.parent) / RUN_FILE)
        return chosen, 'bag'
    return load_params(), 'assumed: config/paper.yaml'


def load_profiles(path: str | Path, namespace: str | None = None,
                  max_profiles: int = MAX_PROFILES) -> Profiles | None:
    """Read the state along the string from a bag's ``<ns>/profile`` topic; None without one.

    Profiles on another grid than the first (a reset with a new grid) and repeated or
    backward stamps (a reset) are left out; beyond `max_profiles` every k-th is kept.

    Raises
    ------
    BagError
        The path is not a readable bag.
    """
    bag = Path(path)
    with BagReader(bag) as reader:
        topics = reader.topics
        ns = _pick_namespace(bag, topics, namespace)
        topic = f'{ns}/profile'
        if topic not in topics or topics[topic].type_name != _JOINT_TYPE:
            return None
        count = topics[topic].message_count
        stride = max(1, -(-count // max(1, max_profiles)))
        t, om, tq, x = [], [], [], None
        for i, rec in enumerate(reader.records([topic])):
            if i % stride:
                continue
            msg = deserialize(rec.data, rec.type_name)
            pos = np.asarray(msg.position, dtype=np.float64)
            if x is None:
                x = pos
            if pos.shape != x.shape or not np.array_equal(pos, x) or \
                    len(msg.velocity) != x.size or len(msg.effort) != x.size:
                continue
            when = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if t and when <= t[-1]:
                continue
            t.append(when)
            om.append(np.asarray(msg.velocity, dtype=np.float64))
            tq.append(np.asarray(msg.effort, dtype=np.float64))
    if not t:
        return None
    return Profiles(t=np.asarray(t), x=x, omega=np.vstack(om), torque=np.vstack(tq),
                    topic=topic, stride=stride)
