"""The flat-bottomed silo of the paper (section 2): geometry, scene files and presets.

A :class:`SiloScene` holds every number of the protocol (see ``docs/model.md`` for the paper's
and ``docs/silo.md`` for the choices made here), one frozen dataclass per TOML section: the
silo, the fill through a V-shaped hopper that breaks the order of the starting lattice, the
contact law, the integration, the discharge and the measurements. Each field carries its
allowed range in its metadata (:func:`_number`), the one table the checks, the TOML reader
and the documentation use. Scenes are read from TOML (``tomllib``) with every field
validated, or taken from the presets ``paper-3.8d``, ``paper-11d``, ``quick-3.8d``,
``quick-11d``.

Geometry (lengths in d, x horizontal from the left wall's inner face, z = y vertical from the
floor's top): the walls and the floor are touching fixed unit disks, centres half a diameter
outside the interior ``[0, silo_width] x [0, wall_height]``. The hopper is two straight rows
of fixed disks falling at ``hopper_angle`` (degrees from the horizontal) from the full silo
width down to a mouth of clear width ``hopper_mouth``, just above the walls.
"""

import contextvars
import hashlib
import inspect
import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from numbers import Integral, Real
from pathlib import Path

import numpy as np

from ..checks import InputError, InputTypeError
from ..contact import ContactLaw
from ..simulation import OVERLAP_LIMIT, Simulation, require_stable_dt
from ..state import State, disks, wall_of_disks

# True while a run file's scene is read back (SiloScene.from_toml(recorded=True)).
_RECORDED = contextvars.ContextVar("recorded_scene", default=False)

_SAFE_NAME = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,99}")


def _number(
    default, low: float, high: float, *, low_inclusive: bool = True, high_inclusive: bool = True
):
    """A numeric scene field with its allowed range ``[low, high]`` (``(`` or ``)`` where an
    end is excluded)."""
    return field(default=default, metadata={"range": (low, high, low_inclusive, high_inclusive)})


@dataclass(frozen=True)
class _Section:
    """A TOML section of a scene: every field is checked against its type and range."""

    def __post_init__(self):
        section = SECTION_NAMES[type(self)]
        for f in fields(self):
            value = _checked(section, f, getattr(self, f.name))
            object.__setattr__(self, f.name, value)


def _checked(section: str, f, value):
    where = f"scene: [{section}] {f.name}"
    if f.type is str:
        if not isinstance(value, str):
            raise InputTypeError(f"{where} must be a string, got {value!r}")
        return value
    if f.type is bool:
        if not isinstance(value, bool | np.bool_):
            raise InputTypeError(f"{where} must be true or false, got {value!r}")
        return bool(value)
    integer = f.type is int
    if isinstance(value, bool | np.bool_) or not isinstance(value, Integral if integer else Real):
        kind = "an integer" if integer else "a number"
        raise InputTypeError(f"{where} must be {kind}, got {value!r}")
    value = int(value) if integer else float(value)  # TOML's 30 and 30.0 are one scene
    low, high, low_inclusive, high_inclusive = f.metadata["range"]
    inside = (value >= low if low_inclusive else value > low) and (
        value <= high if high_inclusive else value < high
    )
    if not (math.isfinite(value) and inside):
        raise InputError(
            f"scene: [{section}] {f.name} = {value!r} outside the allowed range "
            f"{'[' if low_inclusive and math.isfinite(low) else '('}{low:g}, {high:g}"
            f"{']' if high_inclusive and math.isfinite(high) else ')'}"
        )
    return value


@dataclass(frozen=True)
class Silo(_Section):
    """``grains`` mobile disks in a silo ``silo_width`` wide (d); the outlet's clear width
    ``outlet_width`` (d) is the gap between the surfaces of its two edge disks.

    The paper's disks are of one size (``polydispersity = 0``, the default). With
    ``polydispersity = p`` > 0 the grains' diameters are drawn uniformly from ``[1 - p, 1 + p]``
    d (mean 1 d, the length unit), masses proportional to area; walls, floor and hopper
    stay unit disks. A study of packing order (docs/fidelity.md), not the paper's model."""

    grains: int = _number(5000, 10, 1_000_000)
    silo_width: float = _number(50.0, 5.0, 1000.0)
    outlet_width: float = _number(11.0, 0.0, math.inf, low_inclusive=False)
    polydispersity: float = _number(0.0, 0.0, 0.5, high_inclusive=False)


@dataclass(frozen=True)
class Fill(_Section):
    """The fill (not given in the paper; chosen here, see ``docs/silo.md``): a V hopper of
    ``hopper_angle`` degrees with a mouth of clear width ``hopper_mouth`` (d); the grains start
    on a triangular lattice of ``lattice_spacing`` (d) above it with Gaussian velocities of
    standard deviation ``initial_speed`` (sqrt(g d)). Settled: every grain below the hopper
    mouth and the mean kinetic energy per grain below ``settle_energy`` (m g d);
    ``max_fill_time`` (tau) bounds fill and settling."""

    hopper_mouth: float = _number(30.0, 2.0, math.inf)
    hopper_angle: float = _number(45.0, 10.0, 80.0)
    lattice_spacing: float = _number(1.2, 1.0, 3.0, low_inclusive=False)
    initial_speed: float = _number(0.1, 0.0, 10.0)
    settle_energy: float = _number(1e-4, 0.0, 1.0, low_inclusive=False)
    max_fill_time: float = _number(600.0, 0.0, 1e5, low_inclusive=False)


@dataclass(frozen=True)
class Contact(_Section):
    """The paper's contact law, Eqs. 2.1-2.3 (units of m, d, g): Hertz stiffness ``k_n``,
    normal and tangential damping ``gamma_n``, ``gamma_s``, Coulomb friction ``mu``;
    ``clip_attractive`` cuts the normal force at zero (no cohesion)."""

    k_n: float = _number(1e4, 0.0, math.inf, low_inclusive=False)
    gamma_n: float = _number(100.0, 0.0, math.inf)
    gamma_s: float = _number(300.0, 0.0, math.inf)
    mu: float = _number(0.5, 0.0, 10.0)
    clip_attractive: bool = True

    @property
    def law(self) -> ContactLaw:
        return ContactLaw(self.k_n, self.gamma_n, self.gamma_s, self.mu, self.clip_attractive)


@dataclass(frozen=True)
class Integration(_Section):
    """Velocity Verlet with time step ``dt`` (tau; the paper's 1.25e-4), the Verlet list's
    ``skin`` (d) and ``overlap_limit``, the overlap (fraction of a diameter) that stops a run.
    ``chunks``: the pair-balanced ranges a step is cut into, at most one thread each (1: the
    serial kernel); the trajectory depends neither on it nor on anything about the machine
    (a chunked step is the serial one bit for bit, :mod:`dem.integrator`)."""

    dt: float = _number(1.25e-4, 0.0, 1.0, low_inclusive=False)
    skin: float = _number(0.15, 0.0, 5.0, low_inclusive=False)
    overlap_limit: float = _number(OVERLAP_LIMIT, 0.0, 0.5, low_inclusive=False)
    chunks: int = _number(1, 1, 1024)


@dataclass(frozen=True)
class Discharge(_Section):
    """Ends when the top of the pile near the axis has dropped ``target_drop`` (d; the top:
    the mean height of the ``top_grains`` highest grain centres within ``top_band``/2 of the
    axis). A clog: no exit for ``clog_time`` (tau) while the kinetic energy per grain is below
    ``clog_energy`` (m g d); with ``unclog`` the arch is perturbed (at most ``max_unclogs``
    times), otherwise the run ends ``clogged``. ``max_duration`` (tau) bounds the discharge;
    the state is checkpointed every ``checkpoint_interval`` tau of simulated time (the fill's
    checkpoints too)."""

    target_drop: float = _number(2.0, 0.0, 100.0, low_inclusive=False)
    top_band: float = _number(5.0, 1.0, math.inf)
    top_grains: int = _number(5, 1, 1000)
    clog_time: float = _number(5.0, 0.0, 1e4, low_inclusive=False)
    clog_energy: float = _number(1e-3, 0.0, 10.0, low_inclusive=False)
    unclog: bool = False
    max_unclogs: int = _number(20, 0, 10_000)
    max_duration: float = _number(400.0, 0.0, 1e5, low_inclusive=False)
    checkpoint_interval: float = _number(5.0, 0.0, 1e5, low_inclusive=False)


@dataclass(frozen=True)
class Measure(_Section):
    """The velocity field at ``stages`` stages of the drop, on a grid of ``grid_spacing`` (d)
    with a Gaussian kernel of ``kernel_width`` (d); the tracking window of ``window_size`` x
    ``window_size`` (d) on the axis, centred at ``window_height`` of the fill height, sampled
    each time its grains have fallen ``resolution`` (d) on average; neighbours within a
    surface gap of ``neighbour_gap`` (d); observables every ``observe_interval`` tau; a
    snapshot of every disk (position, velocity, spin, diameter, fixed flag, id, contacts) every
    ``snapshot_interval`` tau of the discharge, at the first observation at or after each
    multiple (so at least ``observe_interval``; ~17 bytes a disk a snapshot: the default keeps
    a paper-scale run file under 50 MB for discharges up to ~135 tau, ``docs/silo.md``)."""

    stages: int = _number(8, 1, 1000)
    kernel_width: float = _number(0.75, 0.05, 10.0)
    grid_spacing: float = _number(1.0, 0.1, 10.0)
    window_size: float = _number(15.0, 1.0, math.inf)
    window_height: float = _number(0.75, 0.0, 1.0, low_inclusive=False)
    resolution: float = _number(0.01, 1e-4, 1.0)
    neighbour_gap: float = _number(0.1, 0.0, 1.0)
    observe_interval: float = _number(0.05, 0.0, 100.0, low_inclusive=False)
    snapshot_interval: float = _number(0.25, 0.0, 1e5, low_inclusive=False)


#: the TOML section of each part of a scene
SECTIONS: dict[str, type[_Section]] = {
    "silo": Silo, "fill": Fill, "contact": Contact, "integration": Integration,
    "discharge": Discharge, "measure": Measure,
}  # fmt: skip
SECTION_NAMES = {cls: name for name, cls in SECTIONS.items()}
#: fields that say how a run is computed, not what: no result depends on them (a chunked
#: step is the serial one bit for bit), so they are no part of a scene's identity
#: (:meth:`SiloScene.key`) or of a packing's (:data:`PACKING_FIELDS`)
RUN_SETTINGS = (("integration", "chunks"),)
#: the fields a settled packing depends on: scenes that agree on these share one (the
#: checkpoint interval is there because every checkpoint re-sorts the neighbour list)
PACKING_FIELDS = tuple(
    field for field in (
        ("silo", "grains"), ("silo", "silo_width"), ("silo", "polydispersity"),
        *(("fill", f.name) for f in fields(Fill)),
        *(("contact", f.name) for f in fields(Contact)),
        *(("integration", f.name) for f in fields(Integration)),
        ("discharge", "checkpoint_interval"),
    ) if field not in RUN_SETTINGS
)  # fmt: skip


@dataclass(frozen=True)
class SiloScene:
    """Every parameter of the silo protocol, one part per TOML section; the defaults are the
    paper's 11 d run. ``name`` and ``description`` form the ``[scene]`` section.

    Build one from a preset and the fields it changes, by their (unique) names:
    ``PRESETS["quick-11d"].replace(outlet_width=6.0)``.
    """

    name: str = "custom"
    description: str = ""
    silo: Silo = field(default_factory=Silo)
    fill: Fill = field(default_factory=Fill)
    contact: Contact = field(default_factory=Contact)
    integration: Integration = field(default_factory=Integration)
    discharge: Discharge = field(default_factory=Discharge)
    measure: Measure = field(default_factory=Measure)

    def __post_init__(self):
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str):
                raise InputTypeError(f"scene: [scene] {key} must be a string, got "
                                     f"{getattr(self, key)!r}")  # fmt: skip
        if not _SAFE_NAME.fullmatch(self.name):  # the name is a folder of run files
            raise InputError(
                "scene: [scene] name must be one safe path component (letters, digits, '.', "
                f"'_', '+', '-'; not starting with '.'; at most 100), got {self.name!r}"
            )
        for section, cls in SECTIONS.items():
            if not isinstance(getattr(self, section), cls):
                raise InputTypeError(f"scene: {section} must be a {cls.__name__}, got "
                                     f"{getattr(self, section)!r}")  # fmt: skip
        silo, width = self.silo, self.silo.silo_width
        if silo.outlet_width > width - 2.0:
            raise InputError(
                f"scene: outlet_width = {silo.outlet_width:g} must be < silo_width - 2 = "
                f"{width - 2.0:g} (the floor needs an edge disk on each side)"
            )
        for section, key in (("fill", "hopper_mouth"), ("measure", "window_size")):
            value = getattr(getattr(self, section), key)
            if value > width:
                raise InputError(f"scene: {key} = {value:g} must be <= silo_width = {width:g}")
        measure = self.measure
        if measure.snapshot_interval < measure.observe_interval:
            raise InputError(
                f"scene: [measure] snapshot_interval = {measure.snapshot_interval:g} must be >= "
                f"observe_interval = {measure.observe_interval:g} (snapshots are taken at "
                "observations)"
            )
        spread, spacing = silo.polydispersity, self.fill.lattice_spacing
        if spacing < 1.0 + spread:
            raise InputError(
                f"scene: lattice_spacing = {spacing:g} must be >= 1 + polydispersity = "
                f"{1.0 + spread:g} (the largest diameter), or the starting lattice overlaps"
            )
        if not _RECORDED.get():
            require_stable_dt("scene", self.law, self.integration.dt, self.smallest_diameter,
                              self.integration.overlap_limit)  # fmt: skip

    # -- derived -----------------------------------------------------------------------------
    @property
    def law(self) -> ContactLaw:
        return self.contact.law

    @property
    def smallest_diameter(self) -> float:
        return 1.0 - self.silo.polydispersity

    @property
    def axis(self) -> float:
        return 0.5 * self.silo.silo_width

    @property
    def mean_grain_area(self) -> float:
        """pi/4 (1 + p^2/3) d^2: the mean area of diameters uniform in [1 - p, 1 + p]."""
        return (math.pi / 4) * (1.0 + self.silo.polydispersity**2 / 3.0)

    @property
    def expected_fill_height(self) -> float:
        """The fill height at packing fraction 0.85 (sets the wall height, with margin)."""
        return self.silo.grains * self.mean_grain_area / (0.85 * self.silo.silo_width)

    @property
    def wall_height(self) -> float:
        return math.ceil(1.15 * self.expected_fill_height + 5.0)

    def fill_key(self) -> str:
        """A short hash of the fields the settled packing depends on (:data:`PACKING_FIELDS`):
        two scenes with the same key can share a packing."""
        text = "|".join(f"{key}={getattr(getattr(self, s), key)!r}" for s, key in PACKING_FIELDS)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def key(self) -> str:
        """A short hash of the scene's physics and measurements (its TOML sections without
        name, description and :data:`RUN_SETTINGS`): the identity by which run files are
        grouped."""
        return hashlib.sha256(self._sections_toml(identity=True).encode()).hexdigest()[:12]

    def packing_differences(self, other: "SiloScene") -> list[str]:
        """The :data:`PACKING_FIELDS` in which ``other`` differs from this scene."""
        return [
            key
            for section, key in PACKING_FIELDS
            if getattr(getattr(self, section), key) != getattr(getattr(other, section), key)
        ]

    def value(self, name: str):
        """A field by its (unique) name, whatever its section: ``scene.value("dt")``."""
        if name in ("name", "description"):
            return getattr(self, name)
        if name not in _FIELD_SECTION:
            raise InputError(f"scene: no field {name!r}")
        return getattr(getattr(self, _FIELD_SECTION[name]), name)

    def replace(self, **changes) -> "SiloScene":
        """A copy with fields changed by name: ``name``, ``description`` or any field of a
        section (field names are unique across sections)."""
        unknown = sorted(set(changes) - {"name", "description", *_FIELD_SECTION})
        if unknown:
            raise InputError(f"scene: unknown field(s) {', '.join(unknown)}; allowed: "
                             f"name, description, {', '.join(sorted(_FIELD_SECTION))}")  # fmt: skip
        top = {k: changes.pop(k) for k in ("name", "description") if k in changes}
        by_section: dict[str, dict] = {}
        for key, value in changes.items():
            by_section.setdefault(_FIELD_SECTION[key], {})[key] = value
        parts = {s: replace(getattr(self, s), **mine) for s, mine in by_section.items()}
        return replace(self, **top, **parts)

    # -- TOML --------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, text: str, *, source: str = "scene", recorded: bool = False) -> "SiloScene":
        """A scene from TOML text: sections as in :data:`SECTIONS` plus ``[scene]`` (name,
        description). Missing keys take the paper's defaults, or with a top-level
        ``extends = "PRESET"`` (before any section) the preset's: the file then states only
        what it changes. ``[scene]`` is never inherited (name "custom", no description).
        ``recorded``: the scene of a run file, read back without the time-step check (it
        held when the run was made, and a stricter estimate since must not make the run's
        data unreadable; a simulation of it, a resumed run, still checks dt)."""
        try:
            document = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise InputError(f"{source}: not valid TOML: {error}") from None
        base = cls()
        if "extends" in document:
            preset = document.pop("extends")
            if not (isinstance(preset, str) and preset in PRESETS):
                raise InputError(
                    f"{source}: extends = {preset!r} is not a preset; allowed: {', '.join(PRESETS)}"
                )
            base = PRESETS[preset]
        values: dict = {section: getattr(base, section) for section in SECTIONS}
        for section, content in document.items():
            if section != "scene" and section not in SECTIONS:
                raise InputError(
                    f"{source}: unknown section [{section}]; allowed: scene, {', '.join(SECTIONS)}"
                )
            if not isinstance(content, dict):
                raise InputError(f"{source}: [{section}] must be a table of keys")
            allowed = (("name", "description") if section == "scene"
                       else tuple(f.name for f in fields(SECTIONS[section])))  # fmt: skip
            for key in content:
                if key not in allowed:
                    hint = (" (extends goes at the top of the file, before any [section])"
                            if key == "extends" else "")  # fmt: skip
                    raise InputError(
                        f"{source}: unknown key {key!r} in [{section}]; allowed: "
                        f"{', '.join(allowed)}{hint}"
                    )
            if section == "scene":
                values.update(content)
            else:
                values[section] = replace(values[section], **content)
        token = _RECORDED.set(bool(recorded))
        try:
            return cls(**values)
        finally:
            _RECORDED.reset(token)

    def to_toml(self, *, commented: bool = False) -> str:
        """The full scene as TOML (every field, so a run file is self-contained);
        ``commented``: each section's meaning and each field's unit and allowed range as
        TOML comments (``dem presets --toml``), the same scene when read back."""
        head = ["[scene]", f"name = {_toml_value(self.name)}",
                f"description = {_toml_value(self.description)}", ""]  # fmt: skip
        if not commented:
            return "\n".join(head) + "\n" + self._sections_toml()
        base = self.name if self.name in PRESETS else "quick-11d"
        lines = [
            f"# The scene {self.name!r} in full. Units: d (grain diameter), m (grain mass),",
            "# g (gravity), tau = sqrt(d/g); after each key its unit and allowed range. Also:",
            "# outlet_width < silo_width - 2, hopper_mouth and window_size <= silo_width,",
            "# lattice_spacing >= 1 + polydispersity, dt below the contact law's stability",
            "# estimate (at the smallest grain). A scene of your own states only",
            f'# what it changes: a first line extends = "{base}",',
            "# then the sections and keys that differ (docs/silo.md).",
            "",
            "# name: the folder of the run files (runs/NAME/); description: free text",
            *head,
        ]
        for section, cls in SECTIONS.items():
            lines += [f"# {line}".rstrip() for line in _section_text(cls)]
            lines.append(f"[{section}]")
            part = getattr(self, section)
            for f in fields(part):
                line = f"{f.name} = {_toml_value(getattr(part, f.name))}"
                lines.append(f"{line:32s} # {_field_note(f)}")
            lines.append("")
        return "\n".join(lines)

    def _sections_toml(self, identity: bool = False) -> str:
        """The sections as TOML; ``identity``: without :data:`RUN_SETTINGS`."""
        lines = []
        for section in SECTIONS:
            part = getattr(self, section)
            lines.append(f"[{section}]")
            lines.extend(f"{f.name} = {_toml_value(getattr(part, f.name))}" for f in fields(part)
                         if not (identity and (section, f.name) in RUN_SETTINGS))  # fmt: skip
            lines.append("")
        return "\n".join(lines)


_FIELD_SECTION = {f.name: s for s, cls in SECTIONS.items() for f in fields(cls)}
#: each field's unit (counts and pure numbers: what they count, or ""), for the commented
#: TOML of ``dem presets --toml``
FIELD_UNITS = {
    "grains": "grains", "silo_width": "d", "outlet_width": "d",
    "polydispersity": "d, diameters uniform in [1 - p, 1 + p]",
    "hopper_mouth": "d", "hopper_angle": "degrees from the horizontal", "lattice_spacing": "d",
    "initial_speed": "sqrt(g d)", "settle_energy": "m g d per grain", "max_fill_time": "tau",
    "k_n": "m g / d^1.5", "gamma_n": "m sqrt(g/d)", "gamma_s": "m sqrt(g/d)",
    "mu": "Coulomb coefficient", "clip_attractive": "",
    "dt": "tau", "skin": "d", "overlap_limit": "fraction of a diameter", "chunks": "ranges",
    "target_drop": "d", "top_band": "d", "top_grains": "grains", "clog_time": "tau",
    "clog_energy": "m g d per grain", "unclog": "", "max_unclogs": "times",
    "max_duration": "tau", "checkpoint_interval": "tau",
    "stages": "stages", "kernel_width": "d", "grid_spacing": "d", "window_size": "d",
    "window_height": "fraction of the fill height", "resolution": "d", "neighbour_gap": "d",
    "observe_interval": "tau", "snapshot_interval": "tau, the whole state saved this often",
}  # fmt: skip


def _section_text(cls: type) -> list[str]:
    """A section's docstring as plain lines (the markup dropped)."""
    return inspect.cleandoc(cls.__doc__).replace("``", "").splitlines()


def _field_note(f) -> str:
    """``unit, allowed range`` of a field (``true or false`` for a flag)."""
    unit = FIELD_UNITS[f.name]
    if f.type is bool:
        allowed = "true or false"
    else:
        low, high, low_inclusive, high_inclusive = f.metadata["range"]
        text = (lambda v: f"{v:d}") if f.type is int else (lambda v: f"{v:g}")
        upper = "inf)" if math.isinf(high) else f"{text(high)}{']' if high_inclusive else ')'}"
        allowed = f"{'[' if low_inclusive else '('}{text(low)}, {upper}"
    return f"{unit}, {allowed}" if unit else allowed


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):  # a TOML basic string: control characters escaped
        escaped = []
        for char in value:
            if char in '"\\':
                escaped.append("\\" + char)
            elif ord(char) < 0x20 or ord(char) == 0x7F:
                escaped.append(f"\\u{ord(char):04x}")
            else:
                escaped.append(char)
        return '"' + "".join(escaped) + '"'
    return repr(value)


PRESETS: dict[str, SiloScene] = {
    "paper-11d": SiloScene(
        name="paper-11d",
        description="The paper's protocol: 5000 grains, silo 50 d wide, outlet 11 d.",
    ),
    "paper-3.8d": SiloScene(
        name="paper-3.8d",
        description="The paper's protocol: 5000 grains, silo 50 d wide, outlet 3.8 d.",
    ).replace(outlet_width=3.8),
    "quick-11d": SiloScene(
        name="quick-11d",
        description=(
            "Quick scale (about 30 s of one core a run): 1500 grains in a silo 30 d wide "
            "(fill about 45 d), a 20 d hopper mouth, a 12 d window; outlet 11 d. The silo is "
            "narrower than Mankoc's 2.5 D + 30 d, so wall effects are expected: qualitative only."
        ),
    ).replace(grains=1500, silo_width=30.0, hopper_mouth=20.0, window_size=12.0,
              outlet_width=11.0, max_duration=100.0),
    "quick-3.8d": SiloScene(
        name="quick-3.8d",
        description=(
            "Quick scale (about 30 s of one core a run): 1500 grains in a silo 30 d wide "
            "(fill about 45 d), a 20 d hopper mouth, a 12 d window; outlet 3.8 d."
        ),
    ).replace(grains=1500, silo_width=30.0, hopper_mouth=20.0, window_size=12.0,
              outlet_width=3.8, max_duration=100.0),
}  # fmt: skip


def load_scene(name_or_path: str) -> SiloScene:
    """A preset by name, or a TOML scene file by path."""
    if name_or_path in PRESETS:
        return PRESETS[name_or_path]
    path = Path(name_or_path)
    if not path.is_file():
        raise InputError(
            f"scene: {name_or_path!r} is neither a preset ({', '.join(PRESETS)}) nor a file"
        )
    try:
        # utf-8-sig: a byte-order mark (Windows editors write one) is not TOML's, and unseen
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputError(f"scene: {path} is not a UTF-8 TOML text file ({error})") from None
    return SiloScene.from_toml(text, source=str(path))


# -- geometry -------------------------------------------------------------------------------
def silo_walls(width: float = 50.0, height: float = 110.0) -> State:
    """Floor and two side walls of touching fixed unit disks around [0, width] x [0, height].

    Wall centres sit half a diameter outside the interior, so the free width is ``width``.
    """
    left, right = -0.5, width + 0.5
    return State.concatenate(
        wall_of_disks((left, -0.5), (right, -0.5)),
        wall_of_disks((left, 0.5), (left, height)),
        wall_of_disks((right, 0.5), (right, height)),
    )


def hopper_walls(width: float, mouth: float, angle_degrees: float, bottom: float) -> State:
    """The V hopper: two rows of touching fixed unit disks from the walls down to the mouth.

    The lower ends' surfaces are ``mouth`` apart at height ``bottom``; the rows rise at
    ``angle_degrees`` to the full width, so grains above can leave only through the mouth.
    """
    rise = hopper_rise(width, mouth, angle_degrees)
    left_low = (0.5 * (width - mouth) - 0.5, bottom)
    right_low = (0.5 * (width + mouth) + 0.5, bottom)
    return State.concatenate(
        wall_of_disks(left_low, (-0.5, bottom + rise)),
        wall_of_disks(right_low, (width + 0.5, bottom + rise)),
    )


def hopper_rise(width: float, mouth: float, angle_degrees: float) -> float:
    """Height of the hopper rows: from a mouth disk's centre out to the wall axis."""
    return 0.5 * (width - mouth) * math.tan(math.radians(angle_degrees))


def hopper_top(scene: SiloScene) -> float:
    return hopper_bottom(scene) + hopper_rise(
        scene.silo.silo_width, scene.fill.hopper_mouth, scene.fill.hopper_angle
    )


def hopper_bottom(scene: SiloScene) -> float:
    return scene.wall_height + 1.5


def lattice_grains(
    count: int, width: float, rng: np.random.Generator, *, spacing: float = 0.998,
    speed: float = 0.1, bottom: float = 0.6, polydispersity: float = 0.0,
) -> State:  # fmt: skip
    """``count`` grains on a triangular lattice filling the width from ``bottom`` up, with
    Gaussian velocities of standard deviation ``speed``: unit disks, or with
    ``polydispersity`` p > 0 diameters uniform in ``[1 - p, 1 + p]`` (drawn after the
    velocities, so p = 0 leaves the random stream, and the run, as it was)."""
    if not (isinstance(count, int | np.integer) and count >= 1):
        raise InputError(f"lattice_grains: count must be an integer >= 1, got {count!r}")
    if not (math.isfinite(spacing) and spacing >= 0.998):
        raise InputError(f"lattice_grains: spacing must be >= 0.998 d, got {spacing!r}")
    per_row = int((width - 1.0 - 0.5 * spacing) // spacing) + 1
    if not (math.isfinite(width) and per_row >= 2):
        raise InputError(f"lattice_grains: width {width!r} holds fewer than 2 grains a row")
    k = np.arange(count)
    row, column = k // per_row, k % per_row
    x = 0.5 + spacing * column + 0.5 * spacing * (row % 2)
    y = bottom + row * spacing * math.sqrt(3.0) / 2.0
    velocities = rng.normal(scale=speed, size=(count, 2))
    grains = disks(np.column_stack([x, y]), velocities=velocities)
    if polydispersity > 0.0:
        if not (polydispersity < 0.5 and spacing >= 1.0 + polydispersity):
            raise InputError(
                f"lattice_grains: polydispersity must be in [0, 0.5) and <= spacing - 1 = "
                f"{spacing - 1.0:g}, got {polydispersity!r}"
            )
        grains.diameters[:] = rng.uniform(1.0 - polydispersity, 1.0 + polydispersity, count)
    return grains


def filling_silo(scene: SiloScene, rng: np.random.Generator) -> State:
    """Walls, floor and hopper (fixed), and the grains on their lattice above the hopper.

    Above the hopper the side walls go on up to the lattice's top, so that no grain drifts
    out sideways while it falls.
    """
    top = hopper_top(scene)
    grains = lattice_grains(
        scene.silo.grains, scene.silo.silo_width, rng, spacing=scene.fill.lattice_spacing,
        speed=scene.fill.initial_speed, bottom=top + 1.5,
        polydispersity=scene.silo.polydispersity,
    )  # fmt: skip
    lattice_top = float(grains.positions[:, 1].max()) + 2.0
    return State.concatenate(
        grains,
        silo_walls(scene.silo.silo_width, scene.wall_height),
        hopper_walls(
            scene.silo.silo_width,
            scene.fill.hopper_mouth,
            scene.fill.hopper_angle,
            hopper_bottom(scene),
        ),
        wall_of_disks((-0.5, top + 1.0), (-0.5, lattice_top)),
        wall_of_disks(
            (scene.silo.silo_width + 0.5, top + 1.0), (scene.silo.silo_width + 0.5, lattice_top)
        ),
    )


def outlet_floor(state: State, axis: float, outlet_width: float) -> tuple[State, np.ndarray]:
    """The state with the outlet open: floor disks with centres within ``D/2 + 1`` of the
    axis removed and the two edge disks placed with their surfaces exactly ``D`` apart.

    Grains that would overlap a placed edge disk by more than the largest grain-floor overlap
    of the settled packing are removed; their ids are returned (recorded in the run file).
    """
    half_gap = 0.5 * outlet_width
    x, y = state.positions[:, 0], state.positions[:, 1]
    floor = state.fixed & (y < 0.0) & (y > -1.0)
    edges = np.array([[axis - half_gap - 0.5, -0.5], [axis + half_gap + 0.5, -0.5]])
    mobile = ~state.fixed
    grains = state.positions[mobile]
    reach = 0.5 * (state.diameters[mobile] + 1.0)  # centre distance of a grain touching a unit disk
    resting = reach - np.min(
        np.linalg.norm(grains[:, None, :] - state.positions[floor][None, :, :], axis=2), axis=1
    )
    largest_resting = max(float(resting.max()), 0.0)
    to_edges = np.linalg.norm(grains[:, None, :] - edges[None, :, :], axis=2)
    overlapping = np.zeros(state.n, dtype=bool)
    overlapping[mobile] = np.any(reach[:, None] - to_edges > largest_resting, axis=1)
    blocking = floor & (np.abs(x - axis) < half_gap + 1.0)
    kept = select(state, ~(blocking | overlapping))
    edge_disks = disks(edges, fixed=True)
    joined = State.concatenate(kept, edge_disks)
    joined.ids = np.concatenate([kept.ids, int(state.ids.max()) + 1 + np.arange(2)])
    joined.time = state.time
    return joined, state.ids[overlapping]


def select(state: State, keep: np.ndarray) -> State:
    """The disks of ``state`` where ``keep`` is true (ids, forces and time kept)."""
    return State(
        state.positions[keep], state.velocities[keep], state.spins[keep],
        state.diameters[keep], state.fixed[keep], state.ids[keep], state.forces[keep],
        state.torques[keep], state.time,
    )  # fmt: skip


def outlet_gap(state: State, axis: float) -> float:
    """The clear width of the outlet: the gap between the surfaces of its two edge disks."""
    floor = state.fixed & (state.positions[:, 1] < 0.0) & (state.positions[:, 1] > -1.0)
    x = state.positions[floor, 0]
    left, right = x[x < axis].max(), x[x > axis].min()
    return float(right - left - 1.0)


# -- the engine test scene (a settled lattice, no hopper) ---------------------------------------
def settled_silo(
    count: int = 5000, width: float = 50.0, *, settle_time: float = 3.0, seed: int = 0,
    law: ContactLaw | None = None, progress: bool = False,
) -> Simulation:  # fmt: skip
    """A closed silo with ``count`` grains, settled for ``settle_time`` (lattice start).

    The engine's benchmark scene; the paper's protocol (hopper fill) is :mod:`dem.protocol`.
    """
    rng = np.random.default_rng(seed)
    grains = lattice_grains(count, width, rng)
    walls = silo_walls(width, float(grains.positions[:, 1].max()) + 10.0)
    kwargs = {} if law is None else {"law": law}
    simulation = Simulation(State.concatenate(grains, walls), **kwargs)
    simulation.run(int(settle_time / simulation.dt), progress=progress)
    return simulation


def open_outlet(
    simulation: Simulation, width: float, outlet_width: float, *, chunks: int = 1
) -> Simulation:
    """A new simulation of the same state with an outlet of clear width ``outlet_width``
    (:func:`outlet_floor`); grains 5 d below the floor are removed at list rebuilds."""
    opened, _ = outlet_floor(simulation.state, 0.5 * width, outlet_width)
    return Simulation(
        opened, simulation.law, dt=simulation.dt, gravity=simulation.gravity,
        skin=simulation.skin, removal_height=-5.0, chunks=chunks,
    )  # fmt: skip
