"""Scenes: initial states built from fixed-disk walls and mobile grains.

The paper's silo (Section 2; docs/model.md, docs/silo.md): :class:`SiloScene` holds every
number of its protocol, :data:`PRESETS` the named scenes (``dem presets``) and
:func:`load_scene` returns a preset by name or reads a TOML scene file (which may start
with ``extends = "PRESET"`` and state only what it changes).
"""

from .silo import PRESETS, SiloScene, load_scene

__all__ = ["PRESETS", "SiloScene", "load_scene"]
