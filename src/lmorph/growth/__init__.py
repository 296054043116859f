"""Growing mass-spring networks from L-system words.

>>> from lmorph.growth import ArmSection, GrowthSection, grow, load_growth_file

The ``[arm]`` and ``[growth]`` tables are pydantic models (:class:`ArmSection`,
:class:`GrowthSection`); the instructions of ``[growth.symbols]`` are one registry
(:mod:`lmorph.growth.instructions`: each op its schema and its action); :func:`grow` interprets a
word into a :class:`lmorph.network.Network`, :func:`grow_traced` records every instruction.
The file format is documented in ``docs/growth.md``.
"""

from lmorph.growth.config import (
    ArmSection,
    BoxRegion,
    Constraints,
    DiscRegion,
    GrowthSection,
    InputSpec,
    SpringRanges,
    parse_section,
)
from lmorph.growth.files import (
    GrowsNetwork,
    GrowthFile,
    grow_file,
    grow_network,
    load_growth_file,
    make_growth_file,
    parse_growth_tables,
)
from lmorph.growth.interpreter import check_compatible, grow
from lmorph.growth.trace import GrowthEvent, GrowthTrace, grow_traced

__all__ = [
    "ArmSection",
    "BoxRegion",
    "Constraints",
    "DiscRegion",
    "GrowsNetwork",
    "GrowthEvent",
    "GrowthFile",
    "GrowthSection",
    "GrowthTrace",
    "InputSpec",
    "SpringRanges",
    "check_compatible",
    "grow",
    "grow_file",
    "grow_network",
    "grow_traced",
    "load_growth_file",
    "make_growth_file",
    "parse_growth_tables",
    "parse_section",
]
