"""The twin's public ROS 2 interface: topic names, QoS, message builders.

Nodes, batch bags and reports import it; it knows the model's signal table and nothing of nodes
or storage. ``from drill_twin.interface import topics, messages, qos``.
"""
