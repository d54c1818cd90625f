"""The QoS profiles of the twin's topics, each declared once (ros2-mcap.md section 6.3)."""
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

__all__ = ['OUTPUT_QOS', 'COMMAND_QOS', 'MONITOR_QOS', 'CLOCK_QOS', 'PARAMS_QOS',
           'DIAGNOSTICS_QOS']

#: outputs: serve reliable and best-effort subscribers.
OUTPUT_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                        reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                         reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.VOLATILE)
#: in-process observers that must not lose samples when their executor falls behind for a while
#: (the launcher, the benchmark, tests): a deep reader queue, compatible with OUTPUT_QOS.
MONITOR_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                       reliability=QoSReliabilityPolicy.BEST_EFFORT)
#: static configuration, latched: a late subscriber asking for TRANSIENT_LOCAL gets the last one.
PARAMS_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                        reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
#: /diagnostics as diagnostic_updater publishes it.
DIAGNOSTICS_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                             reliability=QoSReliabilityPolicy.RELIABLE,
                             durability=QoSDurabilityPolicy.VOLATILE)
