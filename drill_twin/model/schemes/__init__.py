"""The torsion schemes behind one interface (`base.TorsionScheme`), and their registry.

A new scheme is a module here with a `TorsionScheme` subclass, plus one line in `SCHEMES`; the
``torsion_scheme`` parameter then accepts its name, and the simulator, the drive loop, the modes,
the benchmarks and the nodes use it through the interface.
"""
from __future__ import annotations

from drill_twin.errors import ConfigError
from drill_twin.model.params import Params
from drill_twin.model.schemes.base import (STARTS, TOP_DAMPER, TOP_INERTIA, TOP_SPEED,
                                           TorsionScheme)
from drill_twin.model.schemes.characteristics import Characteristics
from drill_twin.model.schemes.elements import Elements
from drill_twin.model.schemes.well_characteristics import WellCharacteristics
from drill_twin.model.schemes.well_elements import WellElements

__all__ = ['SCHEMES', 'TorsionScheme', 'scheme_class', 'STARTS', 'TOP_SPEED', 'TOP_INERTIA',
           'TOP_DAMPER']

#: torsion_scheme name -> scheme class
SCHEMES: dict[str, type[TorsionScheme]] = {
    WellCharacteristics.name: WellCharacteristics,   # (first, as among the schema's choices)
    Characteristics.name: Characteristics,
    Elements.name: Elements,
}


def scheme_class(params: Params) -> type[TorsionScheme]:
    """Return the scheme class for `params`: its ``torsion_scheme`` if that steps the model.

    Else the scheme that steps the model (M1: elements). A `well:` selects 'well', or with
    ``torsion_scheme: elements`` the well's lumped elements (`well_elements`, the cross-check).
    """
    if params.well is not None:
        if params.torsion_scheme == Elements.name:
            return WellElements
        return SCHEMES[WellCharacteristics.name]
    scheme = SCHEMES.get(params.torsion_scheme)
    if scheme is None:
        raise ConfigError('torsion_scheme', params.torsion_scheme, ' | '.join(SCHEMES))
    if params.model not in scheme.models:
        fallback = [s for s in SCHEMES.values() if params.model in s.models]
        if not fallback:
            raise ConfigError('model', params.model, 'a model some torsion scheme steps')
        return fallback[0]
    return scheme
