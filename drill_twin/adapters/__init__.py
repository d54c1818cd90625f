"""Thin non-ROS adapters over the twin's declared tables: an OPC UA server and an FMU export.

Both enumerate the same table (`table`): the signals of `drill_twin.model.signals.SIGNALS` as
outputs, the keys of the parameter schema (`drill_twin.model.params.SPECS`) as parameters and
the surface commands (`INPUTS`) as inputs. A signal added to `SIGNALS` appears in both.
"""
