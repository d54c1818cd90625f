"""drill_twin: a ROS 2 digital twin of an oil-well drill-string (models M1 and M2)."""

__version__ = '0.1.0'
