"""The flat-bottomed silo of the paper (section 2): geometry, scene files and presets.

A :class:`SiloScene` holds every number of the protocol (PAPER.md section 2): the silo, the
V-shaped hopper that breaks the order of the starting lattice, the contact law, the outlet and
the measurements. Scenes are read from TOML (``tomllib``) with every field validated, or taken
from the presets ``paper-3.8d``, ``paper-11d``, ``quick-3.8d``, ``quick-11d``.

Geometry (lengths in d, x horizontal from the left wall's inner face, z = y vertical from the
floor's top): the walls and the floor are touching fixed unit disks, centres half a diameter
outside the interior ``[0, silo_width] x [0, wall_height]``. The hopper is two straight rows
of fixed disks falling at ``hopper_angle`` (degrees from the horizontal) from the full silo
width down to a mouth of clear width ``hopper_mouth``, just above the walls.
"""

import math
import tomllib
from dataclasses import asdict, dataclass, fields

import numpy as np

from ..checks import InputError
from ..contact import ContactLaw
from ..simulation import Simulation, stability_estimate
from ..state import State, disks, wall_of_disks

# TOML sections and the SiloScene fields each holds (the file is grouped, the class flat).
SECTIONS: dict[str, tuple[str, ...]] = {
    "scene": ("name", "description"),
    "silo": ("grains", "silo_width", "outlet_width"),
    "fill": (
        "hopper_mouth", "hopper_angle", "lattice_spacing", "initial_speed", "settle_energy",
        "max_fill_time",
    ),
    "contact": ("k_n", "gamma_n", "gamma_s", "mu", "clip_attractive"),
    "integration": ("dt", "skin", "overlap_limit"),
    "discharge": (
        "target_drop", "top_band", "top_grains", "clog_time", "clog_energy", "unclog",
        "max_unclogs", "max_duration", "checkpoint_interval",
    ),
    "measure": (
        "stages", "kernel_width", "grid_spacing", "window_size", "window_height",
        "resolution", "neighbour_gap", "observe_interval",
    ),
}  # fmt: skip

# (low, high, low inclusive) of every numeric field; booleans and strings are typed below.
_RANGES: dict[str, tuple[float, float, bool]] = {
    "grains": (10, 1_000_000, True),
    "silo_width": (5.0, 1000.0, True),
    "outlet_width": (0.0, math.inf, False),
    "hopper_mouth": (2.0, math.inf, True),
    "hopper_angle": (10.0, 80.0, True),
    "lattice_spacing": (1.0, 3.0, False),
    "initial_speed": (0.0, 10.0, True),
    "settle_energy": (0.0, 1.0, False),
    "max_fill_time": (0.0, 1e5, False),
    "k_n": (0.0, math.inf, False),
    "gamma_n": (0.0, math.inf, True),
    "gamma_s": (0.0, math.inf, True),
    "mu": (0.0, 10.0, True),
    "dt": (0.0, 1.0, False),
    "skin": (0.0, 5.0, False),
    "overlap_limit": (0.0, 0.5, False),
    "target_drop": (0.0, 100.0, False),
    "top_band": (1.0, math.inf, True),
    "top_grains": (1, 1000, True),
    "clog_time": (0.0, 1e4, False),
    "clog_energy": (0.0, 10.0, False),
    "max_unclogs": (0, 10_000, True),
    "max_duration": (0.0, 1e5, False),
    "checkpoint_interval": (0.0, 1e5, False),
    "stages": (1, 1000, True),
    "kernel_width": (0.05, 10.0, True),
    "grid_spacing": (0.1, 10.0, True),
    "window_size": (1.0, math.inf, True),
    "window_height": (0.0, 1.0, False),
    "resolution": (1e-4, 1.0, True),
    "neighbour_gap": (0.0, 1.0, True),
    "observe_interval": (0.0, 100.0, False),
}
_INTEGERS = {"grains", "top_grains", "max_unclogs", "stages"}
_BOOLEANS = {"clip_attractive", "unclog"}
_STRINGS = {"name", "description"}


@dataclass(frozen=True)
class SiloScene:
    """Every parameter of the silo protocol; the defaults are the paper's 11 d run.

    Silo: ``grains`` mobile unit disks in a silo ``silo_width`` wide; the outlet's clear
    width ``outlet_width`` is the gap between the surfaces of its two edge disks.

    Fill (not given in the paper; chosen here): a V hopper of ``hopper_angle`` degrees with a
    mouth of clear width ``hopper_mouth``; the grains start on a triangular lattice of
    ``lattice_spacing`` above it with Gaussian velocities of standard deviation
    ``initial_speed`` (sqrt(g d)). Settled: every grain below the hopper mouth and the mean
    kinetic energy per grain below ``settle_energy`` (m g d); ``max_fill_time`` (tau) bounds
    fill and settling.

    Contact (Eqs. 2.1-2.3) and integration: the paper's law and dt; ``skin`` of the Verlet
    list; ``overlap_limit`` stops a run whose overlaps pass this fraction of a diameter.

    Discharge: ends when the top of the pile near the axis has dropped ``target_drop`` (the
    top: the mean height of the ``top_grains`` highest grain centres within ``top_band``/2
    of the axis). A clog: no exit for ``clog_time`` (tau) while the kinetic energy per grain
    is below ``clog_energy``; with ``unclog`` the arch is perturbed (at most ``max_unclogs``
    times), otherwise the run ends ``clogged``. ``max_duration`` (tau) bounds the discharge;
    the state is checkpointed every ``checkpoint_interval`` tau of simulated time.

    Measurements: the velocity field at ``stages`` stages of the drop, on a grid of
    ``grid_spacing`` with a Gaussian kernel of ``kernel_width``; the window of
    ``window_size`` x ``window_size`` on the axis, centred at ``window_height`` of the fill
    height, sampled each time its grains have fallen ``resolution`` on average; neighbours
    within a surface gap of ``neighbour_gap``; observables every ``observe_interval`` tau.
    """

    name: str = "custom"
    description: str = ""
    grains: int = 5000
    silo_width: float = 50.0
    outlet_width: float = 11.0
    hopper_mouth: float = 30.0
    hopper_angle: float = 45.0
    lattice_spacing: float = 1.2
    initial_speed: float = 0.1
    settle_energy: float = 1e-4
    max_fill_time: float = 600.0
    k_n: float = 1e4
    gamma_n: float = 100.0
    gamma_s: float = 300.0
    mu: float = 0.5
    clip_attractive: bool = True
    dt: float = 1.25e-4
    skin: float = 0.15
    overlap_limit: float = 0.4
    target_drop: float = 2.0
    top_band: float = 5.0
    top_grains: int = 5
    clog_time: float = 5.0
    clog_energy: float = 1e-3
    unclog: bool = False
    max_unclogs: int = 20
    max_duration: float = 400.0
    checkpoint_interval: float = 5.0
    stages: int = 8
    kernel_width: float = 0.75
    grid_spacing: float = 1.0
    window_size: float = 15.0
    window_height: float = 0.75
    resolution: float = 0.01
    neighbour_gap: float = 0.1
    observe_interval: float = 0.05

    def __post_init__(self):
        for f in fields(self):
            _check_field(f.name, getattr(self, f.name))
            if f.type is float:  # TOML's 30 and 30.0 are one scene (and one packing key)
                object.__setattr__(self, f.name, float(getattr(self, f.name)))
        if self.outlet_width > self.silo_width - 2.0:
            raise InputError(
                f"scene: outlet_width = {self.outlet_width:g} must be < silo_width - 2 = "
                f"{self.silo_width - 2.0:g} (the floor needs an edge disk on each side)"
            )
        if self.hopper_mouth > self.silo_width:
            raise InputError(
                f"scene: hopper_mouth = {self.hopper_mouth:g} must be <= silo_width = "
                f"{self.silo_width:g}"
            )
        if self.window_size > self.silo_width:
            raise InputError(
                f"scene: window_size = {self.window_size:g} must be <= silo_width = "
                f"{self.silo_width:g}"
            )
        estimate = stability_estimate(self.law, 1.0, self.overlap_limit)
        if self.dt > estimate.limit:
            raise InputError(
                f"scene: dt = {self.dt:g} exceeds the stability estimate {estimate.limit:.3g} "
                f"of this contact law (spring {estimate.spring:.3g}, normal damping "
                f"{estimate.normal_damping:.3g}, tangential damping "
                f"{estimate.tangential_damping:.3g})"
            )

    @property
    def law(self) -> ContactLaw:
        return ContactLaw(self.k_n, self.gamma_n, self.gamma_s, self.mu, self.clip_attractive)

    @property
    def axis(self) -> float:
        return 0.5 * self.silo_width

    @property
    def expected_fill_height(self) -> float:
        """The fill height at packing fraction 0.85 (sets the wall height, with margin)."""
        return self.grains * (math.pi / 4) / (0.85 * self.silo_width)

    @property
    def wall_height(self) -> float:
        return math.ceil(1.15 * self.expected_fill_height + 5.0)

    @classmethod
    def from_toml(cls, text: str, *, source: str = "scene") -> "SiloScene":
        """A scene from TOML text: sections as in :data:`SECTIONS`, missing keys default."""
        try:
            document = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise InputError(f"{source}: not valid TOML: {error}") from None
        values = {}
        for section, content in document.items():
            if section not in SECTIONS:
                raise InputError(
                    f"{source}: unknown section [{section}]; allowed: {', '.join(SECTIONS)}"
                )
            if not isinstance(content, dict):
                raise InputError(f"{source}: [{section}] must be a table of keys")
            for key, value in content.items():
                if key not in SECTIONS[section]:
                    raise InputError(
                        f"{source}: unknown key {key!r} in [{section}]; allowed: "
                        f"{', '.join(SECTIONS[section])}"
                    )
                values[key] = value
        return cls(**values)

    def to_toml(self) -> str:
        """The full scene as TOML (every field, so a run file is self-contained)."""
        values = asdict(self)
        lines = []
        for section, names in SECTIONS.items():
            lines.append(f"[{section}]")
            lines.extend(f"{name} = {_toml_value(values[name])}" for name in names)
            lines.append("")
        return "\n".join(lines)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _check_field(name: str, value) -> None:
    if name in _STRINGS:
        if not isinstance(value, str):
            raise InputError(f"scene: {name} must be a string, got {value!r}")
        return
    if name in _BOOLEANS:
        if not isinstance(value, bool):
            raise InputError(f"scene: {name} must be true or false, got {value!r}")
        return
    integer = name in _INTEGERS
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        kind = "an integer" if integer else "a number"
        raise InputError(f"scene: {name} must be {kind}, got {value!r}")
    low, high, inclusive = _RANGES[name]
    inside = (value >= low if inclusive else value > low) and value <= high
    if not (math.isfinite(value) and inside):
        bracket = "[" if inclusive else "("
        raise InputError(
            f"scene: {name} = {value!r} outside the allowed range {bracket}{low:g}, {high:g}]"
        )


PRESETS: dict[str, SiloScene] = {
    "paper-11d": SiloScene(
        name="paper-11d",
        description="The paper's protocol: 5000 grains, silo 50 d wide, outlet 11 d.",
    ),
    "paper-3.8d": SiloScene(
        name="paper-3.8d",
        description="The paper's protocol: 5000 grains, silo 50 d wide, outlet 3.8 d.",
        outlet_width=3.8,
    ),
    "quick-11d": SiloScene(
        name="quick-11d",
        description=(
            "Quick scale (about 30 s of one core a run): 1500 grains in a silo 30 d wide "
            "(fill about 45 d), a 20 d hopper mouth, a 12 d window; outlet 11 d. The silo is "
            "narrower than Mankoc's 2.5 D + 30 d, so wall effects are expected: qualitative only."
        ),
        grains=1500, silo_width=30.0, hopper_mouth=20.0, window_size=12.0, outlet_width=11.0,
        max_duration=100.0,
    ),
    "quick-3.8d": SiloScene(
        name="quick-3.8d",
        description=(
            "Quick scale (about 30 s of one core a run): 1500 grains in a silo 30 d wide "
            "(fill about 45 d), a 20 d hopper mouth, a 12 d window; outlet 3.8 d."
        ),
        grains=1500, silo_width=30.0, hopper_mouth=20.0, window_size=12.0, outlet_width=3.8,
        max_duration=100.0,
    ),
}  # fmt: skip


def load_scene(name_or_path: str) -> SiloScene:
    """A preset by name, or a TOML scene file by path."""
    if name_or_path in PRESETS:
        return PRESETS[name_or_path]
    from pathlib import Path

    path = Path(name_or_path)
    if not path.is_file():
        raise InputError(
            f"scene: {name_or_path!r} is neither a preset ({', '.join(PRESETS)}) nor a file"
        )
    return SiloScene.from_toml(path.read_text(), source=str(path))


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
        scene.silo_width, scene.hopper_mouth, scene.hopper_angle
    )


def hopper_bottom(scene: SiloScene) -> float:
    return scene.wall_height + 1.5


def lattice_grains(
    count: int, width: float, rng: np.random.Generator, *, spacing: float = 0.998,
    speed: float = 0.1, bottom: float = 0.6,
) -> State:  # fmt: skip
    """``count`` unit grains on a triangular lattice filling the width from ``bottom`` up,
    with Gaussian velocities of standard deviation ``speed``."""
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
    return disks(np.column_stack([x, y]), velocities=velocities)


def filling_silo(scene: SiloScene, rng: np.random.Generator) -> State:
    """Walls, floor and hopper (fixed), and the grains on their lattice above the hopper.

    Above the hopper the side walls go on up to the lattice's top, so that no grain drifts
    out sideways while it falls.
    """
    top = hopper_top(scene)
    grains = lattice_grains(
        scene.grains, scene.silo_width, rng, spacing=scene.lattice_spacing,
        speed=scene.initial_speed, bottom=top + 1.5,
    )  # fmt: skip
    lattice_top = float(grains.positions[:, 1].max()) + 2.0
    return State.concatenate(
        grains,
        silo_walls(scene.silo_width, scene.wall_height),
        hopper_walls(
            scene.silo_width, scene.hopper_mouth, scene.hopper_angle, hopper_bottom(scene)
        ),
        wall_of_disks((-0.5, top + 1.0), (-0.5, lattice_top)),
        wall_of_disks((scene.silo_width + 0.5, top + 1.0), (scene.silo_width + 0.5, lattice_top)),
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
    resting = 1.0 - np.min(
        np.linalg.norm(grains[:, None, :] - state.positions[floor][None, :, :], axis=2), axis=1
    )
    largest_resting = max(float(resting.max()), 0.0)
    to_edges = np.linalg.norm(grains[:, None, :] - edges[None, :, :], axis=2)
    overlapping = np.zeros(state.n, dtype=bool)
    overlapping[mobile] = np.any(1.0 - to_edges > largest_resting, axis=1)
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
    simulation: Simulation, width: float, outlet_width: float, *, chunks: int | None = None
) -> Simulation:
    """A new simulation of the same state with an outlet of clear width ``outlet_width``
    (:func:`outlet_floor`); grains 5 d below the floor are removed at list rebuilds."""
    opened, _ = outlet_floor(simulation.state, 0.5 * width, outlet_width)
    return Simulation(
        opened, simulation.law, dt=simulation.dt, gravity=simulation.gravity,
        skin=simulation.skin, removal_height=-5.0, chunks=chunks,
    )  # fmt: skip
