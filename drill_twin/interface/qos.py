"""The QoS profiles of the twin's topics, each declared once (ros2-mcap.md section 6.3)."""
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

__all__ = ['OUTPUT_QOS', 'COMMAND_QOS', 'MONITOR_QOS', 'CLOCK_QOS', 'PARAMS_QOS',
           'DIAGNOSTICS_QOS', 'ESTIMATOR_INPUT_QOS']


def _keep_last(depth: int, reliable: bool = True, latched: bool = False) -> QoSProfile:
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(QoSReliabilityPolicy.RELIABLE if reliable
                                   else QoSReliabilityPolicy.BEST_EFFORT),
                      durability=(QoSDurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else QoSDurabilityPolicy.VOLATILE))


#: outputs: serve reliable and best-effort subscribers.
OUTPUT_QOS = _keep_last(10)
#: the surface commands into the simulator.
COMMAND_QOS = _keep_last(10)
#: in-process observers that must not lose samples when their executor falls behind for a while
#: (the launcher, the benchmark, tests): a deep reader queue, compatible with OUTPUT_QOS.
MONITOR_QOS = _keep_last(1000)
CLOCK_QOS = _keep_last(1, reliable=False)
#: static configuration, latched: a late subscriber asking for TRANSIENT_LOCAL gets the last one.
PARAMS_QOS = _keep_last(1, latched=True)
#: /diagnostics as diagnostic_updater publishes it: reliable, volatile, depth 1.
DIAGNOSTICS_QOS = _keep_last(1)
#: the estimator node's reading of the measurement: a deep reader queue, so no sample is lost
#: while it catches up (compatible with OUTPUT_QOS).
ESTIMATOR_INPUT_QOS = _keep_last(1000)
