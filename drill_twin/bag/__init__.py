"""rosbag2-compatible MCAP bags: one writer, one reader, bag info and crash recovery.

The writer and reader move bytes with integer nanosecond stamps; :mod:`drill_twin.bag.ros` adapts
rclpy message objects (imported lazily, so reading a summary needs no rclpy).
"""
from .reader import BagInfo, BagReader, BagRecord, TopicInfo, bag_info
from .recover import recover
from .ros import MessageWriter, deserialize, message_class, type_name_of
from .writer import BagWriter, TopicHandle

__all__ = ['BagWriter', 'TopicHandle', 'MessageWriter', 'BagReader', 'BagRecord', 'TopicInfo',
           'BagInfo', 'bag_info', 'recover', 'deserialize', 'message_class', 'type_name_of']
