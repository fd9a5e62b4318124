"""Bad input to the DEM engine: every case gets a named error (or the right answer), no hang.

Each call runs under the deadline harness of tests/deadline.py, so a hang fails the test
instead of stalling CI. A refusal must be of the stated type and its message must name the
parameter; a refused argument raises InputError, of type InputTypeError (a TypeError) for a
wrong type.
The jitted kernels are compiled once per session (the ``compiled`` fixture), so the
deadlines measure the calls, not numba.
"""

import math
import subprocess
import sys

import numba
import numpy as np
import pytest
from deadline import DEADLINE_S, names, run_with_deadline
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dem import cli, verify
from dem.checks import InputError, InputTypeError
from dem.contact import ContactLaw
from dem.simulation import DEMError, Simulation, Writer, stability_estimate
from dem.state import State, disks, wall_of_disks

QUICK = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="session", autouse=True)
def compiled():
    """Compile the kernels the cases use (serial, and the default chunk count)."""
    for chunks in {1, numba.get_num_threads()}:
        Simulation(disks([[0.0, 0.0], [0.0, 1.0]]), chunks=chunks).run(2)


def assert_refused(call, error_type, parameter):
    """Refused with ``error_type``, naming ``parameter``; a TypeError or ValueError must be
    an InputTypeError or an InputError that is not one."""
    kind, value = run_with_deadline(call)
    assert kind != "hang", f"hangs (more than {DEADLINE_S} s)"
    assert kind == "raised", f"accepted, returned {value!r}"
    assert isinstance(value, error_type), f"{type(value).__name__}: {value}"
    if error_type in (TypeError, ValueError):
        assert isinstance(value, InputError), f"{type(value).__name__}: {value}"
        assert isinstance(value, InputTypeError) == (error_type is TypeError), (
            f"{type(value).__name__}: {value}"
        )
    assert names(str(value), parameter), f"message does not name {parameter!r}: {value}"


def _two_disks(**kwargs):
    return Simulation(disks([[0.0, 0.0], [0.0, 1.5]]), chunks=1, **kwargs)


def _resting(dt):
    """One grain in the hollow between two floor disks (the verify scene), at step dt."""
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    grain = disks([[0.5, math.sqrt(0.75) + 0.02]])
    return Simulation(State.concatenate(grain, floor), dt=dt, chunks=1, allow_unstable_dt=True)


def _run_resting(dt):
    simulation = _resting(dt)
    simulation.run(round(2.0 / dt))
    return simulation


# (case id, call, expected error, word the message must contain): the reproducers of
# issue 10 and the wrong-type cases of the public entry points.
CASES = [
    # silent wrong physics
    ("resting grain dt=0.05 (override)", lambda: _run_resting(0.05), DEMError, "dt"),
    ("resting grain dt=0.3 (override)", lambda: _run_resting(0.3), DEMError, "dt"),
    ("dt above the stability estimate", lambda: _resting_refused(0.05), ValueError, "dt"),
    ("collision at 3e4", lambda: verify.collision(3e4), DEMError, "one step"),
    ("collision at 1e6", lambda: verify.collision(1e6), DEMError, "one step"),
    # parameters
    ("run(inf)", lambda: _two_disks().run(float("inf")), TypeError, "steps"),
    ("run(2.5)", lambda: _two_disks().run(2.5), TypeError, "steps"),
    ("run('3')", lambda: _two_disks().run("3"), TypeError, "steps"),
    ("run(-1)", lambda: _two_disks().run(-1), ValueError, "steps"),
    (
        "removal_height=nan",
        lambda: _two_disks(removal_height=math.nan),
        ValueError,
        "removal_height",
    ),
    ("removal_height='0'", lambda: _two_disks(removal_height="0"), TypeError, "removal_height"),
    ("gravity=(nan, 0)", lambda: _two_disks(gravity=(math.nan, 0.0)), ValueError, "gravity"),
    ("gravity=(0,)", lambda: _two_disks(gravity=(0.0,)), ValueError, "gravity"),
    ("gravity=None", lambda: _two_disks(gravity=None), TypeError, "gravity"),
    ("gravity=(1j, 0)", lambda: _two_disks(gravity=(1j, 0.0)), TypeError, "gravity"),
    ("dt='1e-4'", lambda: _two_disks(dt="1e-4"), TypeError, "dt"),
    ("dt=None", lambda: _two_disks(dt=None), TypeError, "dt"),
    ("dt=nan", lambda: _two_disks(dt=math.nan), ValueError, "dt"),
    ("skin=-1", lambda: _two_disks(skin=-1.0), ValueError, "skin"),
    ("skin=[0.1]", lambda: _two_disks(skin=[0.1]), TypeError, "skin"),
    (
        "overlap_limit=nan",
        lambda: _two_disks(overlap_limit=math.nan),
        ValueError,
        "overlap_limit",
    ),
    (
        "overlap_limit='0.1'",
        lambda: _two_disks(overlap_limit="0.1"),
        TypeError,
        "overlap_limit",
    ),
    ("chunks=0", lambda: Simulation(disks([[0, 0]]), chunks=0), ValueError, "chunks"),
    ("chunks=2.0", lambda: Simulation(disks([[0, 0]]), chunks=2.0), TypeError, "chunks"),
    (
        "adaptive_threads=1",
        lambda: Simulation(disks([[0, 0]]), adaptive_threads=1),
        TypeError,
        "adaptive_threads must be True or False",
    ),
    ("law='paper'", lambda: _two_disks(law="paper"), TypeError, "law"),
    ("state=list", lambda: Simulation([[0.0, 0.0]]), TypeError, "state"),
    ("empty state", lambda: Simulation(disks(np.zeros((0, 2)))), ValueError, "state"),
    (
        "allow_unstable_dt='yes'",
        lambda: _two_disks(allow_unstable_dt="yes"),
        TypeError,
        "allow_unstable_dt",
    ),
    ("add_grains(list)", lambda: _two_disks().add_grains([[0.0, 3.0]]), TypeError, "grains"),
    ("Writer(every=0)", lambda: Writer(0, print), ValueError, "every"),
    ("Writer(every=1.5)", lambda: Writer(1.5, print), TypeError, "every"),
    ("Writer(function=None)", lambda: Writer(1, None), TypeError, "function"),
    ("run(writers=print)", lambda: _two_disks().run(1, writers=print), TypeError, "writers"),
    ("Writer(due=1)", lambda: Writer(1, print, due=1), TypeError, "due"),
    (
        "two scanning writers",
        lambda: _two_disks().run(1, writers=(Writer(1, print, due=print),) * 2),
        ValueError,
        "at most one writer",
    ),
    # the state
    ("disks 3 columns", lambda: disks([[0.0, 0.0, 0.0]]), ValueError, "positions"),
    ("disks str", lambda: disks("origin"), TypeError, "positions"),
    ("disks None", lambda: disks(None), TypeError, "positions"),
    ("disks complex", lambda: disks([[1j, 0.0]]), TypeError, "positions"),
    ("disks nan", lambda: disks([[math.nan, 0.0]]), ValueError, "positions"),
    ("disks diameter=0", lambda: disks([[0.0, 0.0]], diameter=0.0), ValueError, "diameter"),
    ("disks diameter='1'", lambda: disks([[0.0, 0.0]], diameter="1"), TypeError, "diameter"),
    (
        "disks diameter=[1, 1]",
        lambda: disks([[0.0, 0.0]], diameter=[1.0, 1.0]),
        TypeError,
        "diameter",
    ),
    (
        "disks velocities shape",
        lambda: disks([[0.0, 0.0], [2.0, 0.0]], velocities=[1.0, 0.0]),
        ValueError,
        "velocities",
    ),
    ("disks spins shape", lambda: disks([[0.0, 0.0]], spins=[1.0, 2.0]), ValueError, "spins"),
    ("disks fixed='no'", lambda: disks([[0.0, 0.0]], fixed="no"), TypeError, "fixed"),
    (
        "State mismatched",
        lambda: State(
            np.zeros((3, 2)), np.zeros((2, 2)), np.zeros(3), np.ones(3), np.zeros(3, bool)
        ),
        ValueError,
        "velocities",
    ),
    (
        "State diameters str",
        lambda: State(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1), "1", np.zeros(1, bool)),
        TypeError,
        "diameters",
    ),
    (
        "State fixed float",
        lambda: State(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1), np.ones(1), np.array([0.5])),
        TypeError,
        "fixed",
    ),
    (
        "State ids repeated",
        lambda: State(
            np.zeros((2, 2)),
            np.zeros((2, 2)),
            np.zeros(2),
            np.ones(2),
            np.zeros(2, bool),
            ids=[1, 1],
        ),
        ValueError,
        "ids",
    ),
    ("State.concatenate(list)", lambda: State.concatenate([[0.0, 0.0]]), TypeError, "states"),
    (
        "wall spacing=0",
        lambda: wall_of_disks((0, 0), (5, 0), spacing=0.0),
        ValueError,
        "spacing",
    ),
    (
        "wall spacing=nan",
        lambda: wall_of_disks((0, 0), (5, 0), spacing=math.nan),
        ValueError,
        "spacing",
    ),
    ("wall start (0,)", lambda: wall_of_disks((0,), (5, 0)), ValueError, "start"),
    ("wall end str", lambda: wall_of_disks((0, 0), "far"), TypeError, "end"),
    ("wall end inf", lambda: wall_of_disks((0, 0), (math.inf, 0)), ValueError, "end"),
    (
        "wall diameter=-1",
        lambda: wall_of_disks((0, 0), (5, 0), diameter=-1.0),
        ValueError,
        "diameter",
    ),
    # the law and the estimate
    ("ContactLaw k_n='1e4'", lambda: ContactLaw(k_n="1e4"), TypeError, "k_n"),
    ("ContactLaw mu=None", lambda: ContactLaw(mu=None), TypeError, "mu"),
    ("ContactLaw gamma_n=1j", lambda: ContactLaw(gamma_n=1j), TypeError, "gamma_n"),
    ("ContactLaw k_n=0", lambda: ContactLaw(k_n=0.0), ValueError, "k_n"),
    (
        "ContactLaw clip='no'",
        lambda: ContactLaw(clip_attractive="no"),
        TypeError,
        "clip_attractive",
    ),
    (
        "stability diameter=0",
        lambda: stability_estimate(ContactLaw(), diameter=0.0),
        ValueError,
        "diameter",
    ),
    (
        "stability overlap=0",
        lambda: stability_estimate(ContactLaw(), overlap_fraction=0.0),
        ValueError,
        "overlap_fraction",
    ),
    ("stability law=None", lambda: stability_estimate(None), TypeError, "law"),
    # verification scenes
    (
        "collision_ode rtol=nan",
        lambda: verify.collision_ode(1.0, rtol=math.nan),
        ValueError,
        "rtol",
    ),
    ("collision_ode speed=-1", lambda: verify.collision_ode(-1.0), ValueError, "speed"),
    ("collision_ode speed='1'", lambda: verify.collision_ode("1"), TypeError, "speed"),
    (
        "collision_ode spins=(1,)",
        lambda: verify.collision_ode(1.0, spins=(1.0,)),
        ValueError,
        "spins",
    ),
    ("collision speed=None", lambda: verify.collision(None), TypeError, "speed"),
    (
        "collision tangential=nan",
        lambda: verify.collision(1.0, tangential_speed=math.nan),
        ValueError,
        "tangential_speed",
    ),
    ("collision dt=0", lambda: verify.collision(1.0, dt=0.0), ValueError, "dt"),
    ("collision law=str", lambda: verify.collision(1.0, "paper"), TypeError, "law"),
    ("elastic_energy dts=(0,)", lambda: verify.elastic_energy((0.0,)), ValueError, "dts"),
    ("elastic_energy count=0", lambda: verify.elastic_energy(count=0), ValueError, "count"),
    (
        "resting_grain settle_time=nan",
        lambda: verify.resting_grain(math.nan),
        ValueError,
        "settle_time",
    ),
    ("column count=-2", lambda: verify.column(-2), ValueError, "count"),
    ("column count=2.5", lambda: verify.column(2.5), TypeError, "count"),
    (
        "incline angle=nan",
        lambda: verify.trapped_on_incline(math.nan),
        ValueError,
        "angle_degrees",
    ),
    (
        "rolling duration=0",
        lambda: verify.rolling_on_incline(33.0, 0.0),
        ValueError,
        "duration",
    ),
    (
        "is_stable dt=-1",
        lambda: verify.is_stable(disks([[0, 0]]), ContactLaw(), -1.0),
        ValueError,
        "dt",
    ),
    (
        "largest_stable_dt low>high",
        lambda: verify.largest_stable_dt(ContactLaw(), 1e-2, 1e-3),
        ValueError,
        "low",
    ),
    (
        "stability_map factors=(0,)",
        lambda: verify.stability_map((0.0,)),
        ValueError,
        "stiffness_factors",
    ),
]


def _resting_refused(dt):
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    return Simulation(State.concatenate(disks([[0.5, 0.9]]), floor), dt=dt)


@pytest.mark.parametrize(("call", "error", "parameter"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])  # fmt: skip
def test_bad_input_gets_a_named_error(call, error, parameter):
    assert_refused(call, error, parameter)


# -- property-based: any non-finite, non-positive or wrongly typed number ------------------
not_a_number = st.one_of(
    st.none(), st.text(max_size=3), st.complex_numbers(allow_nan=False).filter(lambda z: z.imag),
    st.lists(st.floats(0.1, 1.0), min_size=1, max_size=2), st.booleans(),
)  # fmt: skip
not_positive = st.one_of(
    st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf), st.just(-math.inf)
)


@QUICK
@given(value=not_a_number)
def test_wrong_types_name_the_parameter(value):
    for name, call in (
        ("dt", lambda: _two_disks(dt=value)),
        ("skin", lambda: _two_disks(skin=value)),
        ("diameter", lambda: disks([[0.0, 0.0]], diameter=value)),
        ("k_n", lambda: ContactLaw(k_n=value)),
        ("speed", lambda: verify.collision_ode(value)),
        ("steps", lambda: _two_disks().run(value)),
    ):
        assert_refused(call, TypeError, name)
    if value is not None:  # spacing=None is the default, one diameter
        assert_refused(lambda: wall_of_disks((0, 0), (4, 0), spacing=value), TypeError, "spacing")


@QUICK
@given(value=not_positive)
def test_non_positive_values_name_the_parameter(value):
    for name, call in (
        ("dt", lambda: _two_disks(dt=value)),
        ("skin", lambda: _two_disks(skin=value)),
        ("diameter", lambda: disks([[0.0, 0.0]], diameter=value)),
        ("spacing", lambda: wall_of_disks((0, 0), (4, 0), spacing=value)),
        ("diameter", lambda: stability_estimate(ContactLaw(), diameter=value)),
        ("speed", lambda: verify.collision_ode(value)),
        ("rtol", lambda: verify.collision_ode(1.0, rtol=value)),
    ):
        assert_refused(call, ValueError, name)


@QUICK
@given(value=st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf)))
def test_non_finite_gravity_and_removal_height_are_refused(value):
    assert_refused(lambda: _two_disks(gravity=(value, -1.0)), ValueError, "gravity")
    assert_refused(lambda: _two_disks(gravity=(0.0, value)), ValueError, "gravity")
    assert_refused(lambda: _two_disks(removal_height=value), ValueError, "removal_height")


@QUICK
@given(shape=st.sampled_from([(1,), (3,), (2, 2), (0,)]))
def test_gravity_of_the_wrong_shape_is_refused(shape):
    assert_refused(lambda: _two_disks(gravity=np.zeros(shape)), ValueError, "gravity")


# -- the command line (in-process, with the kernels compiled once; one real subprocess) --
BAD_ARGUMENTS = [
    ["--speed", "1", "--tangential", "nan"],
    ["--speed", "nan"],
    ["--speed", "-1"],
    ["--speed", "fast"],
    ["--speed", "1", "--tangential", "inf"],
    ["--speed", "1", "--unknown"],
    [],
]


@pytest.mark.parametrize("arguments", BAD_ARGUMENTS)
def test_cli_bad_arguments_exit_2_with_one_line(arguments, capsys):
    assert cli.main(["verify", "collision", *arguments]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dem: "), lines
    assert "--" in lines[0] or "required" in lines[0]  # names the argument


def test_cli_collision_too_fast_for_the_step_is_bad_input_in_one_line(capsys):
    # the speeds are the scene's only inputs: bad input naming them (exit 2; was 1)
    assert cli.main(["verify", "collision", "--speed", "1e6"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "in one step" in lines[0] and "--speed 1e+06" in lines[0], lines


def test_cli_entry_point_prints_no_traceback():
    completed = subprocess.run(
        [sys.executable, "-m", "dem.cli", "verify", "collision", "--speed", "1",
         "--tangential", "nan"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert completed.returncode == 2
    assert completed.stderr.strip().splitlines() == [
        "dem: verify collision: argument --tangential: expected a finite number, got 'nan'"
    ]
