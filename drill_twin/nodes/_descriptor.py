"""ROS parameter descriptors derived from the parameter schema (`drill_twin.model.params.Spec`)."""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from drill_twin.model.params import Spec

__all__ = ['descriptor']


def descriptor(spec: Spec, read_only: bool = False) -> ParameterDescriptor:
    """Build the ROS ParameterDescriptor of a `Spec`: its range, and its unit and rule in words."""
    when = 'live' if spec.live else 'read-only' if read_only else 'applies at the next reset'
    text = f'{spec.description} [{spec.unit}]; {when}' if spec.unit else \
        f'{spec.description}; {when}'
    d = ParameterDescriptor(description=text, read_only=read_only)
    if spec.kind == 'float':
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
        if spec.low_open or spec.high_open:
            d.additional_constraints = spec.allowed()
    elif spec.kind == 'int':
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    elif spec.choices:
        d.additional_constraints = spec.allowed()
    return d
