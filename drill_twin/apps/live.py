"""The live twin, the main job: simulator + surface controller as ROS 2 processes, watched here.

`run_live` starts the simulator (paused) and the controller as child processes
(``python -m drill_twin.nodes.sim --ros-args ...``) in a namespace, on the caller's
ROS_DOMAIN_ID with discovery on this host; waits until every node sees the others; resumes the
simulator for `duration` seconds of simulated drilling, reporting progress; stops the children
with SIGINT (then SIGTERM, SIGKILL); and summarises the bit's behaviour from what it received
(`drill_twin.analysis.metrics.summarize_run`). With `estimate` the estimator node runs beside
the simulator (the truth) on ``top_drive/measurement`` alone, and the summary scores its bit
speed against the simulator's (`drill_twin.estimation.score`). The sequence is
`drill_twin.pipeline.session.LiveSession`, which the benchmark and the tests use too.
"""
from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from drill_twin.interface.messages import joint_values, readers_matched
from drill_twin.interface.topics import NAMESPACE
from drill_twin.model.signals import JOINTS
from drill_twin.nodes.launch import ChildNode, Monitor, node_command, ros_env
from drill_twin.nodes.lifeline import sigterm_as_interrupt
from drill_twin.pipeline.session import LiveError, LiveSession

__all__ = ['LiveError', 'ChildNode', 'Monitor', 'LiveProgress', 'LiveSummary', 'run_live',
           'check_drive', 'check_run', 'node_command', 'ros_env', 'DEFAULT_NAMESPACE']

DEFAULT_NAMESPACE = NAMESPACE
_PROGRESS_PERIOD = 1.0        # [s] wall between progress reports
_DISCOVERY_WAIT = 1.0         # [s] wall: how long a run looks for another twin before it starts


# -- results ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LiveProgress:
    """The bit now: simulated time, bit state, regime and wall time.

    Simulated time t [s] of `duration` [s]; omega [rad/s], T [N m], d [m], W [N], v [m/s];
    regime ('cutting' or stick / backward / bounce); wall time since resume [s].
    """

    t: float
    duration: float
    omega: float
    T: float
    d: float
    W: float
    v: float
    regime: str
    wall: float

    def format(self) -> str:
        """One line for a terminal."""
        return (f't = {self.t:7.2f} / {self.duration:g} s  omega = {self.omega:7.3f} rad/s  '
                f'T = {self.T * 1e-3:7.3f} kN m  d = {self.d * 1e3:6.3f} mm  '
                f'W = {self.W * 1e-3:7.2f} kN  {self.regime}')


@dataclass(frozen=True)
class LiveSummary:
    """What a live run did.

    Attributes
    ----------
    metrics : RunMetrics or None
        `summarize` over the received samples (None if it could not be computed; see `note`).
    samples, lost : int
        Samples received, and missing from the uniform grid (filled by interpolation).
    sim_time, wall_time : float
        Simulated time received [s]; wall time stepping, from resume to the last sample [s].
    achieved_rtf : float
        sim_time / wall_time [-].
    exit_codes : dict
        Node name -> exit code (0 = clean; None = could not be stopped).
    diagnostics : dict
        The simulator's last /diagnostics values (overruns, jitter, CPU ...), as strings.
    logs : dict
        Node name -> log file path.
    interrupted : bool
        The run was cut short by SIGINT/SIGTERM.
    note : str
        Why metrics are missing, or other remarks.
    recorded : dict
        With a recording: topic (relative name) -> messages the bag holds (read after the stop).
    expected : dict
        The messages the run published on the topics whose every message the bag must hold
        (``joint_states``; with a drive loop ``top_drive/measurement`` and
        ``top_drive/torque_command``, one per control period and the t = 0 measurement).
    estimate : dict
        With the estimator: its bit-speed RMS errors against the truth [% of Omega0]
        (``nowcast``, ``hindcast``, ``surface_speed``, the driller's baseline), ``settle`` [s]
        (scored after it), ``samples`` scored, ``estimates`` received, ``measurements`` received.
    """

    metrics: Any
    samples: int
    lost: int
    sim_time: float
    wall_time: float
    achieved_rtf: float
    exit_codes: dict
    diagnostics: dict
    logs: dict
    interrupted: bool = False
    note: str = ''
    signals: dict = field(default_factory=dict, repr=False)
    recorded: dict = field(default_factory=dict)
    expected: dict = field(default_factory=dict)
    estimate: dict = field(default_factory=dict)

    def missing(self) -> dict[str, tuple[int, int]]:
        """Topic -> (kept, published) of every expected topic the bag holds fewer of."""
        return {t: (self.recorded.get(t, 0), n) for t, n in self.expected.items()
                if self.recorded.get(t, 0) < n}

    def format(self) -> str:
        """Format a human-readable report (no trailing newline)."""
        d = self.diagnostics
        lines = [f'live run: {self.sim_time:.2f} s simulated in {self.wall_time:.2f} s '
                 f'(real-time factor {self.achieved_rtf:.4f}); {self.samples} samples, '
                 f'{self.lost} lost' + (' [interrupted]' if self.interrupted else '')]
        if d:
            lines.append(f'simulator: {d.get("overruns_total", "?")} overruns in '
                         f'{d.get("ticks_total", "?")} ticks, publish jitter p99 '
                         f'{_scaled(d.get("jitter_p99_total"), 1e3, 3)} ms, CPU '
                         f'{_scaled(d.get("cpu_percent"), 1.0, 1)} %')
        if d and d.get('drive_loop', 'off') != 'off':
            lines.append(f'drive loop ({d["drive_loop"]}): {d.get("control_periods", "?")} '
                         f'control periods, {d.get("missed_periods_total", "?")} missed, '
                         f'latency p50 {_scaled(d.get("control_latency_p50"), 1e3, 3)} / p99 '
                         f'{_scaled(d.get("control_latency_p99"), 1e3, 3)} ms')
        lines.append('nodes stopped: ' + ', '.join(f'{k} exit {v}' for k, v in
                                                   self.exit_codes.items()))
        if self.recorded:
            lines.append('bag holds: ' + ', '.join(
                f'{t} {self.recorded.get(t, 0)}' + (f' of {n}' if self.recorded.get(t, 0) < n
                                                    else '')
                for t, n in self.expected.items()) + f' ({sum(self.recorded.values())} '
                f'messages on {len(self.recorded)} topics)')
        e = self.estimate
        if e:
            lines.append(f'estimator: bit-speed RMS error {e["nowcast"]:.2f} % of Omega0 '
                         f'(nowcast), {e["hindcast"]:.2f} % (hindcast), against '
                         f'{e["surface_speed"]:.2f} % for the surface speed, over '
                         f'{e["samples"]} samples after t = {e["settle"]:.3f} s; '
                         f'{e["estimates"]} estimates for {e["measurements"]} measurements')
        if self.metrics is not None:
            lines += ['', self.metrics.format()]
        if self.note:
            lines.append(self.note)
        return '\n'.join(lines)


def _scaled(text: Optional[str], factor: float, digits: int) -> str:
    """Format a diagnostics value (a string) times `factor`, or '?' if it is not a number."""
    try:
        return f'{factor * float(text):.{digits}f}'
    except (TypeError, ValueError):
        return '?'


# -- the main job -------------------------------------------------------------------------------
def check_run(duration: float, real_time_factor: float, publish_rate: float) -> None:
    """Refuse a duration [s], real-time factor [-] or publish rate [Hz] the sim would refuse."""
    from drill_twin.errors import ConfigError
    from drill_twin.interface.sim_params import SIM_NODE_SPECS
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError('duration', duration, 'a finite time > 0 s')
    SIM_NODE_SPECS['duration'][1].check('duration', duration)
    SIM_NODE_SPECS['real_time_factor'][1].check('real_time_factor', real_time_factor)
    SIM_NODE_SPECS['publish_rate'][1].check('publish_rate', publish_rate)


def run_live(duration: float = 60.0, config: Optional[str | Path] = None,
             schedule: Optional[str | Path] = None, model: Optional[str] = None,
             real_time_factor: float = 1.0, publish_rate: float = 100.0,
             record: Optional[str | Path] = None, namespace: str = DEFAULT_NAMESPACE,
             sim_params: Optional[Mapping[str, Any]] = None,
             extra_nodes: Sequence[tuple[str, str, Mapping[str, Any]]] = (),
             view: Optional[tuple[str, int]] = None,
             drive: Optional[str | Path] = None, lockstep: bool = True,
             estimate: bool = False,
             progress: Optional[Callable[[LiveProgress], None]] = None,
             log_dir: Optional[str | Path] = None, domain_id: Optional[int] = None,
             discovery: str = 'LOCALHOST', startup_timeout: float = 30.0) -> LiveSummary:
    """Run the live twin for `duration` seconds of simulated time and summarise the bit.

    Parameters
    ----------
    duration : float
        Simulated time to drill [s] (> 0).
    config : path, optional
        Parameter file of the simulator (default config/paper.yaml).
    schedule : path, optional
        Controller schedule YAML (default: constant Omega0 of the config).
    model : {'M1', 'M2'}, optional
        Overrides the config's model.
    real_time_factor : float
        1 real time, 5 five times faster, 0 as fast as possible [-].
    publish_rate : float
        State topics per simulated second [Hz].
    record : path, optional
        Also start the recorder (``drill_twin.nodes.recorder``) writing this bag directory.
    namespace : str
        Namespace of all nodes (topics are ``<namespace>/joint_states`` ...).
    sim_params : mapping, optional
        More simulator parameters (``{'alpha': 0.8}``).
    view : (str, int), optional
        Also serve the run to Foxglove on this address and port (``drill_twin.nodes.view``).
    drive : path, optional
        Close the loop at the surface: the top drive becomes an inertia with a motor, and the
        drive-controller node (``drill_twin.nodes.drive_controller``) runs the law of this YAML
        (a `drive_law_from_dict` mapping) on the surface measurements instead of the set-point
        controller; ``schedule`` is then refused (the law's own ``setpoint`` holds it).
    lockstep : bool
        With `drive`: the simulator waits for each period's command (deterministic at any
        real-time factor); False free-runs on the newest command.
    estimate : bool
        Also run the estimator node (``drill_twin.nodes.estimator``) on the surface measurement,
        with the simulator's parameters and ``measurement_*`` keys, and score it (`LiveSummary`).
    extra_nodes : sequence of (name, module, params)
        More nodes to start in the namespace before the run (each must be up in time).
    progress : callable, optional
        Called about once per wall second with a `LiveProgress`.
    log_dir : path, optional
        Where node logs go (default: a new temporary directory).
    domain_id : int, optional
        DDS domain (default: ROS_DOMAIN_ID of this process, else 0).
    discovery : str
        ROS_AUTOMATIC_DISCOVERY_RANGE for every node (LOCALHOST keeps DDS on this host).
    startup_timeout : float
        Longest wait for the nodes to come up and see each other [s].

    Returns
    -------
    LiveSummary
        Metrics of the bit, run figures, exit codes, log paths.

    Raises
    ------
    ConfigError
        A bad config, schedule, model or duration (before anything starts).
    LiveError
        A node exited early, or the graph did not come up within `startup_timeout`.
    """
    from drill_twin.control import load_schedule
    from drill_twin.errors import ConfigError
    from drill_twin.interface.sim_params import MEASUREMENT_SPECS, SIM_NODE_SPECS, state_stride
    from drill_twin.model.params import SPECS, load_params
    check_run(duration, real_time_factor, publish_rate)
    overrides = dict(sim_params or {})
    if model is not None:
        overrides['model'] = model
    params = load_params(config, {k: v for k, v in overrides.items() if k in SPECS})
    for key, value in overrides.items():
        if key in SIM_NODE_SPECS:
            SIM_NODE_SPECS[key][1].check(key, value)
        if key in MEASUREMENT_SPECS:
            MEASUREMENT_SPECS[key][1].check(key, value)
    if schedule is not None:
        load_schedule(schedule).check_limits(params)   # validate before starting anything
    if drive is not None:
        if params.well is not None and params.well.drive is not None:
            raise ConfigError('drive', str(drive), "nothing with a well that has its own drive "
                              "(well.drive in the parameter file runs the top drive's PI): "
                              'remove one of the two')
        if schedule is not None:
            raise ConfigError('schedule', str(schedule), "nothing with a drive law (its "
                              "'setpoint' takes the schedule mapping)")
        model_keys = sorted(k for k in overrides if k in SPECS and k != 'top_drive')
        if model_keys:   # the drive controller reads the parameter file only
            raise ConfigError('sim_params', model_keys, 'none of the model keys with a drive '
                              'law: put them in the parameter file (config), which both the '
                              'simulator and the drive controller read')
        drive_law, params = check_drive(drive, params, overrides.get(
            'control_period', SIM_NODE_SPECS['control_period'][0]))
        period = drive_law.period
    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0'))
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='drill_twin_live_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    sim_cfg = dict(overrides, start_paused=True, duration=float(duration),
                   real_time_factor=float(real_time_factor), publish_rate=float(publish_rate))
    ctl_cfg: dict[str, Any] = {'use_sim_time': True}
    if config is not None:
        sim_cfg['config_file'] = ctl_cfg['config_file'] = str(Path(config).resolve())
    if schedule is not None:
        ctl_cfg['schedule_file'] = str(Path(schedule).resolve())
    specs = [('sim', 'drill_twin.nodes.sim', sim_cfg),
             ('controller', 'drill_twin.nodes.controller', ctl_cfg)]
    if drive is not None:   # the drive law in its own node; states every `stride` periods
        sim_cfg.update(top_drive='inertia', lockstep=bool(lockstep), control_period=period)
        drive_cfg = {'drive_file': str(Path(drive).resolve()), 'control_period': period}
        if config is not None:
            drive_cfg['config_file'] = sim_cfg['config_file']
        specs[1] = ('drive_controller', 'drill_twin.nodes.drive_controller', drive_cfg)
        publish_rate = 1.0 / (period * state_stride(publish_rate, period))
    delay = 0.0
    if estimate:   # the string and the sensors of the simulator (the truth)
        est_cfg: dict[str, Any] = {k: v for k, v in overrides.items()
                                   if k in MEASUREMENT_SPECS or (k in SPECS and k != 'top_drive')}
        if 'config_file' in sim_cfg:
            est_cfg['config_file'] = sim_cfg['config_file']
        specs.append(('estimator', 'drill_twin.nodes.estimator', est_cfg))
        delay = float(overrides.get('measurement_delay', 0.0))
    if record is not None:   # the sim steps only as fast as the recorder writes (flow control)
        sim_cfg['ack_topic'] = 'recorder/ack'
        specs.append(('recorder', 'drill_twin.nodes.recorder',
                      {'output': str(Path(record).resolve()), 'use_sim_time': True}))
    if view is not None:   # the Foxglove live view on (address, port) (drill_twin.nodes.view)
        specs.append(('view', 'drill_twin.nodes.view', {'use_sim_time': True,
                      'view_address': str(view[0]), 'view_port': int(view[1])}))
    specs += list(extra_nodes)
    with sigterm_as_interrupt():
        summary = _run(duration, params, specs, namespace, progress, log_dir, domain_id,
                       discovery, startup_timeout, real_time_factor, publish_rate, delay)
    if record is not None:
        summary = _with_recording(summary, Path(record), drive is not None)
    return summary


def _with_recording(summary: LiveSummary, bag: Path, drive: bool) -> LiveSummary:
    """Add what the bag holds per topic, and what it must hold, to `summary`."""
    import dataclasses

    from drill_twin.bag import bag_info
    from drill_twin.errors import DrillTwinError
    from drill_twin.interface import topics
    try:
        info = bag_info(bag)
    except DrillTwinError as exc:
        return dataclasses.replace(summary, note=f'{summary.note} the bag cannot be read: {exc}'
                                   .strip())
    prefix = NAMESPACE.rstrip('/') + '/'
    recorded = {t.name[len(prefix):] if t.name.startswith(prefix) else t.name: t.message_count
                for t in info.topics}
    expected = {topics.JOINT_STATES: summary.samples}
    periods = summary.diagnostics.get('control_periods')
    if drive and periods is not None and not summary.interrupted:
        try:
            k = int(periods)
        except ValueError:
            k = None
        if k is not None:
            expected[topics.DRIVE_MEASUREMENT] = k + 1     # t_0 ... t_k
            expected[topics.TORQUE_COMMAND] = k            # one per period stepped
    return dataclasses.replace(summary, recorded=recorded, expected=expected)


def check_drive(drive: str | Path, params, control_period: Optional[float] = None):
    """Build the law a drive YAML gives the drive controller, for `params`: (law, params).

    Checks everything before anything starts (ConfigError names the key); the params returned
    have the inertia drive. `control_period` [s] holds where the YAML has no ``period``
    (default: the simulator's).
    """
    from drill_twin.errors import ConfigError
    from drill_twin.interface.sim_params import SIM_NODE_SPECS
    from drill_twin.model.params import read_yaml
    from drill_twin.nodes.drive_controller import build_law
    raw = read_yaml(drive, 'drive')
    if not isinstance(raw, dict):
        raise ConfigError('drive', str(drive), 'a YAML mapping (law: ..., tuning: ...)')
    params = params.replace(top_drive='inertia')
    if control_period is None:
        control_period = SIM_NODE_SPECS['control_period'][0]
    return build_law(raw, params, float(control_period)), params


def _run(duration, params, specs, namespace, progress, log_dir, domain_id, discovery,
         startup_timeout, rtf, rate, delay=0.0) -> LiveSummary:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from drill_twin.interface import qos, topics

    ns = namespace.rstrip('/')
    joint, depth, cmd = f'{ns}/joint_states', f'{ns}/bit/depth_of_cut', f'{ns}/top_drive/command'
    setpoint = f'{ns}/bit/weight_setpoint'
    watched = {
        joint: (JointState, qos.MONITOR_QOS, _joint_row),
        depth: (Float64, qos.MONITOR_QOS, lambda m: m.data),
        setpoint: (Float64, qos.MONITOR_QOS, lambda m: m.data),
        cmd: (TwistStamped, qos.COMMAND_QOS, lambda m: m.twist.angular.z),
        '/diagnostics': (DiagnosticArray, 10, _diag_values),
    }
    recording = any(name == 'recorder' for name, _, _ in specs)
    closed_loop = any(name == 'drive_controller' for name, _, _ in specs)
    estimating = any(name == 'estimator' for name, _, _ in specs)
    bit, measurement = f'{ns}/{topics.ESTIMATE_BIT}', f'{ns}/{topics.DRIVE_MEASUREMENT}'
    if estimating:   # its estimates and the surface samples it reads, counted and scored
        watched[bit] = (JointState, qos.MONITOR_QOS, _estimate_row)
        watched[measurement] = (JointState, qos.MONITOR_QOS, _measurement_row)
    # the recorder subscribes to every topic; joint_states and depth_of_cut have us too
    subscribers = {f'{ns}/{t}': (2 if f'{ns}/{t}' in (joint, depth, setpoint) else 1)
                   for t in topics.TOPICS if recording and not t.startswith('/')}
    ack = f'{ns}/recorder/ack'
    interrupted = False

    def vacant(monitor) -> None:   # another twin here already: refuse before starting any node
        graph = monitor.node
        if monitor.spin_until(lambda: graph.count_publishers(joint) > 0, _DISCOVERY_WAIT):
            raise LiveError(f'{graph.count_publishers(joint)} publisher(s) on {joint} in '
                            f'ROS_DOMAIN_ID {domain_id} before this run started: another twin '
                            f"runs in namespace {ns}, and the two would read each other's "
                            'messages; stop it, or run this one with another ROS_DOMAIN_ID (or '
                            'namespace)')

    with LiveSession(specs, watched, namespace=namespace, log_dir=log_dir, domain_id=domain_id,
                     discovery=discovery, before_start=vacant) as session:
        monitor = session.monitor
        graph = monitor.node
        rows = monitor.records[joint]

        def commanding() -> bool:   # the set-point controller's commands flow, or a drive law
            if closed_loop:          # listens and can answer (the paused sim sends nothing)
                return (graph.count_publishers(f'{ns}/{topics.TORQUE_COMMAND}') >= 1
                        and graph.count_subscribers(f'{ns}/{topics.DRIVE_MEASUREMENT}') >= 1
                        and graph.count_subscribers(f'{ns}/{topics.TORQUE_COMMAND}') >= 1)
            return (bool(monitor.records[cmd])
                    and graph.count_subscribers(cmd) >= 2)   # the simulator and us

        def alone() -> None:   # refuse to run beside another twin in this namespace
            for topic in (joint, f'{ns}/{topics.TORQUE_COMMAND}' if closed_loop else cmd):
                n = graph.count_publishers(topic)
                if n > 1:
                    raise LiveError(
                        f'{n} publishers on {topic} in ROS_DOMAIN_ID {domain_id}: another twin '
                        f'(or controller) runs in namespace {ns}, and the two would read each '
                        "other's messages; stop it, or run this one with another "
                        'ROS_DOMAIN_ID (or namespace)')

        def recorder_on_all() -> bool:   # the recorder subscribes to every topic published
            if not recording:
                return True
            for name, _ in graph.get_topic_names_and_types():
                if (name.startswith(ns + '/') and name != ack
                        and graph.count_publishers(name) >= 1
                        and not any(info.node_name == 'recorder'
                                    for info in graph.get_subscriptions_info_by_topic(name))):
                    return False
            return True

        ours = str(session.child('sim').pid)

        def own_sim_heard() -> bool:   # our sim's /diagnostics came; no other sim's here
            pids = {d.get('pid') for _, d in monitor.records['/diagnostics']
                    if d and d.get('node') == f'{ns}/sim'}
            others = sorted(pids - {ours})
            if others:
                raise LiveError(f'another simulator (pid {others[0]}) runs as {ns}/sim in '
                                f'ROS_DOMAIN_ID {domain_id}: the two twins would read each '
                                "other's messages; stop it, or run this one with another "
                                'ROS_DOMAIN_ID (or namespace)')
            return ours in pids

        def sim_matched() -> bool:   # our sim's own writers matched their readers (DDS's
            # match at the writer, which decides whether the first samples arrive; the graph's
            # count may come first) and, open loop, it filed the controller's command
            values = next((d for _, d in reversed(monitor.records['/diagnostics'])
                           if d and d.get('node') == f'{ns}/sim' and d.get('pid') == ours), {})
            readers = {t[len(ns) + 1:]: 1 + int(recording) for t in (joint, depth)}  # us, it
            # the measurement's readers: the drive controller (a first measurement it missed is
            # published again 0.2 s later, and the bag then holds it twice), the recorder, and
            # the estimator and us
            readers[topics.DRIVE_MEASUREMENT] = (int(closed_loop) + int(recording)
                                                 + 2 * int(estimating))
            return readers_matched(values, readers) and (
                closed_loop or values.get('speed_command_last', 'none') != 'none')

        def ready() -> bool:   # topics matched, commands flowing, every subscriber there
            alone()
            return (own_sim_heard() and monitor.matched(joint) and monitor.matched(depth)
                    and sim_matched() and commanding() and estimator_listens()
                    and all(monitor.node.count_subscribers(topic) >= n
                            for topic, n in subscribers.items()) and recorder_on_all())

        def estimator_listens() -> bool:   # the estimator reads the measurement; we see it
            return not estimating or (monitor.matched(bit) and graph.count_subscribers(
                measurement) >= 2 + int(closed_loop) + int(recording))

        def done() -> bool:   # the last tick, up to half a period early (a drive loop's too)
            return bool(rows) and rows[-1][1][0] >= duration - 0.5 / rate

        next_report = [time.monotonic()]

        def report() -> None:
            if progress is None or not rows or time.monotonic() < next_report[0]:
                return
            next_report[0] += _PROGRESS_PERIOD
            depths, weights = monitor.records[depth], monitor.records[setpoint]
            progress(_progress(rows[-1][1], depths[-1][1] if depths else math.nan,
                               weights[-1][1] if weights else params.W0, duration, params,
                               time.monotonic() - session.t_resume))

        try:
            session.wait_ready(ready, startup_timeout)
            monitor.spin_for(0.3)   # the simulator's own match with the controller settles too
            session.resume()
            limit = (duration / rtf * 1.5 + 30.0) if rtf > 0 else 30.0 + 10.0 * duration
            session.wait(done, limit, report, f'simulated time {duration:g} s')
            monitor.spin_for(0.3)   # the last tick's other topics are still on their way
            if estimating:   # the estimator's answer to the last sample it takes
                last = monitor.records[measurement]
                monitor.spin_until(lambda: monitor.records[bit] and last and monitor.records[
                    bit][-1][1][0] >= last[-1][1][0] - 0.02, 10.0)
            # the sim's /diagnostics of the finished run (it sends one at once on finishing)
            diags = monitor.records['/diagnostics']
            monitor.spin_until(lambda: any(d and d.get('pid') == ours and float(
                d.get('sim_time', 0.0)) >= duration - 0.5 / rate for _, d in diags[-3:]), 2.5)
        except KeyboardInterrupt:
            interrupted = True
        exit_codes = session.stop()
        summary = _summary(monitor, joint, depth, setpoint, params, rate, session.t_resume,
                           exit_codes, interrupted, session.logs, ours)
        if estimating:
            import dataclasses
            summary = dataclasses.replace(summary, estimate=_score_estimate(
                monitor.records[bit], monitor.records[measurement], summary.signals, params,
                delay))
        return summary


_JOINT_ROW = ('t',) + tuple(JOINTS.values())   # the columns of a received joint_states row


def _joint_row(msg) -> tuple:
    values = joint_values(msg)
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    return (t,) + tuple(values.get(name, math.nan) for name in _JOINT_ROW[1:])


def _estimate_row(msg) -> tuple:
    """(t, nowcast, hindcast bit speed) of an estimate/bit message (`topics.ESTIMATE_JOINTS`)."""
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    return (t, float(msg.velocity[0]), float(msg.velocity[1]))


def _measurement_row(msg) -> tuple:
    """(t, top-drive speed) of a top_drive/measurement message."""
    from drill_twin.interface.messages import drive_measurement_values
    got = drive_measurement_values(msg)
    return (got[0], got[1]['theta_dot']) if got is not None else (math.nan, math.nan)


def _score_estimate(estimates, measurements, signals, params, delay: float) -> dict:
    """Score the estimate: bit-speed RMS errors [% of Omega0] against the truth (`LiveSummary`).

    The nowcast describes its stamp t, the hindcast t - lag (lag = T + delay, T the travel time
    down the string: to within one wave step); scored after the lag (the estimate is invalid
    before 2 T anyway) with `estimation.score.score`, as the benchmark scores it.
    """
    from drill_twin.estimation.estimator import travel_time
    from drill_twin.estimation.score import score
    out = {'estimates': len(estimates), 'measurements': len(measurements)}
    if not estimates or not signals or len(signals.get('t', ())) < 2:
        return dict(out, nowcast=math.nan, hindcast=math.nan, surface_speed=math.nan,
                    samples=0, settle=math.nan)
    lag = travel_time(params) + delay
    e = np.array([r for _, r in estimates], dtype=float)
    m = np.array([r for _, r in measurements], dtype=float).reshape(-1, 2)
    kw = dict(omega_nominal=params.Omega0, omega_stick=params.omega_stick, settle=lag,
              window=params.severity_window)
    truth = (signals['t'], signals['omega'])
    now = score(e[:, 0], e[:, 0], e[:, 1], *truth, **kw)
    hind = score(e[:, 0], e[:, 0] - lag, e[:, 2], *truth, **kw)
    # the driller's baseline on the samples the estimator was given a value for
    ok = np.isin(m[:, 0], e[np.isfinite(e[:, 1]), 0])
    surface = score(m[ok, 0], m[ok, 0] - delay, m[ok, 1], *truth, **kw) if ok.any() else None
    return dict(out, nowcast=now.rms_pct, hindcast=hind.rms_pct,
                surface_speed=surface.rms_pct if surface is not None else math.nan,
                samples=now.samples, settle=lag)


def _diag_values(msg) -> Optional[dict]:
    for status in msg.status:
        if status.name.endswith('sim: stepping'):
            return {kv.key: kv.value for kv in status.values}
    return None


def _progress(row, d, W0, duration, params, wall) -> LiveProgress:
    from drill_twin.analysis.regimes import regime_flags
    x = dict(zip(_JOINT_ROW, row))
    flags = regime_flags(x['omega'], x['W'], W0, omega_stick=params.omega_stick,
                         bounce_W=params.bounce_W)
    names = [name for name, on in zip(('stick', 'backward', 'bounce'), flags) if on]
    return LiveProgress(t=x['t'], duration=duration, omega=x['omega'], T=x['T'], d=d, W=x['W'],
                        v=x['v'], regime=' '.join(names) or 'cutting', wall=wall)


def _summary(monitor, joint, depth, setpoint, params, rate, t_resume, exit_codes, interrupted,
             logs, sim_pid: str = '') -> LiveSummary:
    from drill_twin.analysis.errors import AnalysisError
    from drill_twin.analysis.metrics import summarize_run
    rows = np.array([r for _, r in monitor.records[joint]], dtype=float).reshape(
        -1, len(_JOINT_ROW))
    walls = np.array([w for w, _ in monitor.records[joint]])
    depths = np.array([d for _, d in monitor.records[depth]], dtype=float)
    weights = np.array([w for _, w in
                        monitor.records[setpoint]])
    diags = [d for _, d in monitor.records['/diagnostics']
             if d and d.get('pid', sim_pid) == sim_pid]   # our simulator's
    n = len(rows)
    note, metrics, lost, signals = '', None, 0, {}
    if len(depths) != n:  # depth_of_cut has no stamp: it is joined by order (see README)
        note = f'depth_of_cut: {len(depths)} samples for {n} joint_states; joined by order. '
        m = min(n, len(depths))
        rows, walls, depths = rows[:m], walls[:m], depths[:m]
        n = m
    sim_time = float(rows[-1, 0] - rows[0, 0] + 1.0 / rate) if n else 0.0
    wall_time = float(walls[-1] - t_resume) if n and math.isfinite(t_resume) else math.nan
    if n >= 2:
        t = rows[:, 0]
        grid = t[0] + np.arange(int(math.floor((t[-1] - t[0]) * rate + 1e-3)) + 1) / rate
        # grid times no sample arrived for (a drive loop's last state, at the duration, may lie
        # between two grid times: it is not on the grid, and the samples are put on it)
        k = (t - t[0]) * rate
        on_grid = np.unique(np.round(k[np.abs(k - np.round(k)) < 1e-3]))
        lost = len(grid) - len(on_grid)
        regrid = len(grid) != n or len(on_grid) != n   # an off-grid sample: put it on
        signals = {k: np.interp(grid, t, rows[:, i]) if regrid else rows[:, i]
                   for i, k in enumerate(_JOINT_ROW)}
        signals['t'] = grid if regrid else t
        signals['d'] = np.interp(grid, t, depths) if regrid else depths
        if len(weights) >= n:   # the set-point in force, joined by order like the depth of cut
            signals['W0'] = np.interp(grid, t, weights[:n]) if regrid else weights[:n]
        try:
            metrics = summarize_run(signals['t'], signals, params)
        except AnalysisError as exc:
            note += f'no metrics: {exc}'
    else:
        note += 'no metrics: fewer than 2 samples received'
    return LiveSummary(metrics=metrics, samples=n, lost=lost, sim_time=sim_time,
                       wall_time=wall_time,
                       achieved_rtf=sim_time / wall_time if wall_time and wall_time > 0
                       else math.nan,
                       exit_codes=exit_codes, diagnostics=diags[-1] if diags else {}, logs=logs,
                       interrupted=interrupted, note=note.strip(), signals=signals)
