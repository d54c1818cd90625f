"""Strings and numbers of the rosbag2/MCAP format, kept in one place.

Sources: rosbag2 ``jazzy`` (``rosbag2_storage_mcap``, ``rosbag2_storage`` metadata version 9)
and the MCAP ``ros2`` profile of the well-known registry.
"""

__all__ = [
    'PROFILE', 'SCHEMA_ENCODING', 'MESSAGE_ENCODING', 'STORAGE_ID', 'METADATA_VERSION',
    'ROS_DISTRO', 'METADATA_FILE', 'MCAP_SUFFIX', 'QOS_KEY', 'TYPE_HASH_KEY',
    'ROSBAG2_METADATA_NAME', 'ROSBAG2_METADATA_KEY', 'COMPRESSIONS', 'DEFAULT_COMPRESSION',
    'DEFAULT_CHUNK_SIZE', 'DEFAULT_FLUSH_PERIOD', 'INFINITE_DURATION', 'DEFAULT_QOS',
    'DEFAULT_QOS_YAML', 'CLOCK_TOPIC', 'EXCLUDED_TOPICS', 'MCAP_MAGIC',
]

PROFILE = 'ros2'                      # MCAP header profile (rosbags rejects any other)
SCHEMA_ENCODING = 'ros2msg'           # schema records: .msg text with its dependencies
MESSAGE_ENCODING = 'cdr'              # channel message encoding = rosbag2 serialization_format
STORAGE_ID = 'mcap'                   # metadata.yaml storage_identifier
METADATA_VERSION = 9                  # rosbag2 jazzy metadata.yaml version
ROS_DISTRO = 'jazzy'
METADATA_FILE = 'metadata.yaml'
MCAP_SUFFIX = '.mcap'
QOS_KEY = 'offered_qos_profiles'      # channel metadata: YAML string (required by the ros2 profile)
TYPE_HASH_KEY = 'topic_type_hash'     # channel metadata: RIHS01_... (optional)
ROSBAG2_METADATA_NAME = 'rosbag2'     # MCAP metadata record rosbag2 writes on close
ROSBAG2_METADATA_KEY = 'serialized_metadata'
MCAP_MAGIC = b'\x89MCAP0\r\n'

COMPRESSIONS = ('zstd', 'lz4', 'none')  # per-chunk compression inside the MCAP
DEFAULT_COMPRESSION = 'zstd'
DEFAULT_CHUNK_SIZE = 128 * 1024       # [bytes] uncompressed; small chunks bound what a crash loses
DEFAULT_FLUSH_PERIOD = 1.0            # [s] of wall time between forced chunk flushes

CLOCK_TOPIC = '/clock'
EXCLUDED_TOPICS = frozenset({'/clock', '/rosout', '/parameter_events'})  # never recorded by default

# rmw's infinite duration as rosbag2 writes it: {sec: INT64_MAX // 1e9, nsec: INT64_MAX % 1e9}.
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}

# The QoS the twin's outputs offer: RELIABLE, KEEP_LAST 10, VOLATILE (ros2-mcap.md section 6.3).
DEFAULT_QOS = {
    'history': 'keep_last',
    'depth': 10,
    'reliability': 'reliable',
    'durability': 'volatile',
    'deadline': dict(INFINITE_DURATION),
    'lifespan': dict(INFINITE_DURATION),
    'liveliness': 'automatic',
    'liveliness_lease_duration': dict(INFINITE_DURATION),
    'avoid_ros_namespace_conventions': False,
}

DEFAULT_QOS_YAML = """\
- history: keep_last
  depth: 10
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""
