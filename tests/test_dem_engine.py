"""The DEM engine against independent references: ODE collisions, conservation, statics."""

import itertools
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import integrate

from dem import verify
from dem.contact import (
    ContactLaw,
    normal_force_eq_2_1,
    slip_velocity_eq_2_3,
    tangential_force_eq_2_2,
)
from dem.scenes.silo import open_outlet, settled_silo
from dem.simulation import DEMError, Simulation, stability_estimate
from dem.state import State, disks, wall_of_disks


@pytest.mark.parametrize("speed", [0.1, 1.0, 3.0])
@pytest.mark.parametrize("clip", [True, False])
def test_head_on_collision_against_the_ode(speed, clip):
    law = ContactLaw(clip_attractive=clip)
    ours, ode = verify.collision(speed, law), verify.collision_ode(speed, law)
    assert ours.max_overlap == pytest.approx(ode.max_overlap, rel=1e-3)
    if clip:
        assert ours.restitution == pytest.approx(ode.restitution, rel=1e-3)
        assert ours.contact_duration == pytest.approx(ode.contact_duration, rel=1e-3)
        assert 0.005 < ours.restitution < 0.06  # "a few percent"
    else:
        # the paper's damping glues the pair: neither separates within the window
        assert ode.contact_duration is None and ours.contact_duration is None
        assert ours.restitution == 0.0


def test_second_order_in_dt_when_contacts_start_on_a_step():
    ode = verify.collision_ode(1.0)
    errors = [
        abs(verify.collision(1.0, dt=dt).restitution / ode.restitution - 1)
        for dt in (2.5e-4, 1.25e-4)
    ]
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)


@pytest.mark.parametrize(
    ("tangential", "spins"), [(0.5, (2.0, -1.0)), (3.0, (0.0, 0.0)), (0.05, (0.0, 0.0))]
)
def test_oblique_collision_with_spin_against_the_ode(tangential, spins):
    ours = verify.collision(1.0, tangential_speed=tangential, spins=spins)
    ode = verify.collision_ode(1.0, tangential_speed=tangential, spins=spins)
    assert ours.restitution == pytest.approx(ode.restitution, rel=1e-3)
    assert ours.tangential_impulse == pytest.approx(ode.tangential_impulse, rel=1e-3)
    for mine, theirs in zip(ours.final_spins, ode.final_spins, strict=True):
        assert mine == pytest.approx(theirs, rel=1e-3, abs=1e-9)


def test_friction_opposes_slip_and_damping_resists_approach():
    tangential, spins = 0.5, (2.0, -1.0)
    result = verify.collision(1.0, tangential_speed=tangential, spins=spins)
    slip_before = tangential + 0.5 * (spins[0] + spins[1])  # Eq. 2.3, unit disks
    # the impulse on disk 0 along s = +y is against the slip, and both spins drop
    assert slip_before > 0 and result.tangential_impulse < 0
    assert result.final_spins[0] < spins[0] and result.final_spins[1] < spins[1]
    slip_after = (tangential + 2 * result.tangential_impulse) + 0.5 * sum(result.final_spins)
    assert abs(slip_after) < abs(slip_before)
    # damping while approaching (v_n < 0) adds repulsion; while separating it removes it
    assert normal_force_eq_2_1(1e-3, -1.0, 1e4, 100.0, True) > 1e4 * 1e-3**1.5
    assert normal_force_eq_2_1(1e-3, +1.0, 1e4, 100.0, False) < 0
    assert normal_force_eq_2_1(1e-3, +1.0, 1e4, 100.0, True) == 0.0
    assert tangential_force_eq_2_2(10.0, 1.0, 0.5, 300.0) == -5.0  # Coulomb cap
    assert tangential_force_eq_2_2(10.0, -1e-3, 0.5, 300.0) == pytest.approx(0.3)  # viscous
    assert slip_velocity_eq_2_3(0.2, 1.0, 1.0, 1.0, 1.0) == pytest.approx(1.2)


def test_elastic_energy_is_conserved_to_second_order():
    rows = verify.elastic_energy()
    assert rows[0].max_relative_energy_error < 1e-5
    orders = [
        math.log(b.max_relative_energy_error / a.max_relative_energy_error) / math.log(b.dt / a.dt)
        for a, b in itertools.pairwise(rows)
    ]
    assert all(1.8 < order < 2.3 for order in orders)


def test_resting_grain_and_column_carry_their_weight():
    resting = verify.resting_grain()
    assert resting["floor_force"] == pytest.approx([0.0, -1.0], abs=1e-9)
    stack = verify.column(count=10)
    assert stack["floor_force"][1] == pytest.approx(-10.0, rel=1e-9)
    assert stack["wall_force"] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_disk_on_a_rough_incline():
    trapped = verify.trapped_on_incline(15.0)
    assert trapped["incline_force"] == pytest.approx(trapped["expected"], abs=1e-9)
    rolling = verify.rolling_on_incline(33.0, duration=10.0)
    # the row's recorded reaction is the exact momentum balance of the disk ...
    assert rolling["mean_normal_force"] == pytest.approx(rolling["momentum_balance"], rel=1e-6)
    # ... and on average close to m g cos(theta); the disk moves downhill and spins
    assert rolling["mean_normal_force"] == pytest.approx(rolling["weight_normal"], rel=0.1)
    assert rolling["mean_speed"] > 0 and rolling["mean_rolling_speed"] > 0


def test_stability_estimate_names_the_tangential_damping_as_the_stiff_term():
    estimate = stability_estimate(ContactLaw())
    # 2/(24 gamma_s/m): a triangular packing's uniform spin, four times a lone pair's rate
    assert estimate.limit == estimate.tangential_damping == pytest.approx(2 / 7200)
    assert estimate.normal_damping == pytest.approx(2 / 600)
    # a frictionless law has no tangential limit
    assert stability_estimate(ContactLaw(mu=0.0)).tangential_damping == math.inf


def test_the_estimate_bounds_a_dense_piles_damping_rates():
    # the reference: the largest eigenvalues of M^-1 C from the engine's own force Jacobian
    # in settled piles, against the infinite triangular packing's closed forms
    # (6 gamma_n/m, 24 gamma_s/m), which a finite pile approaches from below
    law = ContactLaw()
    pile = verify.dense_pile(law)
    normal, tangential = verify.damping_rates(pile, law)
    estimate = stability_estimate(law)
    assert 0.9 < normal * estimate.normal_damping / 2 <= 1.0
    assert 0.85 < tangential * estimate.tangential_damping / 2 <= 1.0
    assert tangential > 3.0 * law.gamma_s * 6.0  # far above a lone pair's 6 gamma_s/m
    # disordered grains of 0.8-1.2 d: the estimate at the smallest diameter still holds
    mixed = verify.dense_pile(law, polydispersity=0.2)
    smallest = float(np.min(mixed.diameters[~mixed.fixed]))
    estimate = stability_estimate(law, smallest)
    normal, tangential = verify.damping_rates(mixed, law)
    assert normal * estimate.normal_damping / 2 <= 1.0
    assert tangential * estimate.tangential_damping / 2 <= 1.0


def test_a_dense_pile_is_settled_once_and_handed_out_as_copies():
    law = ContactLaw()
    first = verify.dense_pile(law)
    first.positions[:] = 0.0  # a caller's change reaches no later caller
    second = verify.dense_pile(law)
    settled = verify._settled_pile.__wrapped__(law, 0.0, 3)  # settled anew, uncached
    np.testing.assert_array_equal(second.positions, settled.positions)
    np.testing.assert_array_equal(second.velocities, settled.velocities)


def test_measured_stability_is_at_or_just_above_the_estimate():
    # the dense pile heats (10x in 0.5 tau) beyond 3.5e-4 at the paper's law: the estimate
    # must not let through a step that heats it, nor refuse far below the onset
    row = verify.stability_map((1.0,))[0]
    assert row.estimate <= row.measured < 1.5 * row.estimate


def test_too_large_a_step_stops_with_a_clear_error():
    state = disks([[0.0, 0.0], [1.0 + 1e-9, 0.0]], velocities=[[20.0, 0.0], [-20.0, 0.0]])
    simulation = Simulation(state, ContactLaw(), dt=2e-3, gravity=(0.0, 0.0), overlap_limit=0.1,
                            allow_unstable_dt=True)  # fmt: skip
    with pytest.raises(DEMError, match=r"grains [01] and [01] overlap by .* largest stable dt"):
        simulation.run(100)
    assert simulation.steps > 0  # what it had is kept


def test_a_step_above_the_stability_estimate_is_refused_unless_allowed():
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    state = State.concatenate(disks([[0.5, math.sqrt(0.75)]], diameter=0.5), floor)
    limit = stability_estimate(ContactLaw(), 0.5, 0.1).limit  # the smallest disk binds
    assert limit == pytest.approx(2 / (300 * 24 / 0.25))
    Simulation(state.copy(), dt=0.99 * limit)
    with pytest.raises(ValueError, match=r"dt = .* exceeds the stability estimate .* tangential"):
        Simulation(state.copy(), dt=1.01 * limit)
    allowed = Simulation(state.copy(), dt=1.01 * limit, allow_unstable_dt=True)
    assert allowed.allow_unstable_dt is True  # recorded


def test_a_step_longer_than_a_contact_can_resolve_stops_the_run():
    # free flight at 1000 d/tau: 0.125 d per paper step, beyond 0.1 of the diameter; at
    # 700 d/tau (0.0875 d per step) the same flight runs, exactly as x = v t
    fast = Simulation(disks([[0.0, 0.0]], velocities=[[1000.0, 0.0]]), gravity=(0.0, 0.0))
    with pytest.raises(DEMError, match=r"grain 0 would move by 0.125 in one step"):
        fast.run(1)
    assert fast.steps == 0
    flight = Simulation(disks([[0.0, 0.0]], velocities=[[700.0, 0.0]]), gravity=(0.0, 0.0))
    flight.run(100)
    assert flight.state.positions[0, 0] == pytest.approx(700.0 * 100 * flight.dt, rel=1e-12)
    # the reproducer of the flung grain: dt = 0.05 on a floor, past the estimate on purpose
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    grain = disks([[0.5, math.sqrt(0.75) + 0.02]])
    flung = Simulation(State.concatenate(grain, floor), dt=0.05, allow_unstable_dt=True)
    with pytest.raises(DEMError):
        flung.run(40)


def test_the_slowest_collision_compared_agrees_and_a_slower_one_is_refused(capsys):
    # issue 18: --speed 1e-300 gave "max() arg is an empty sequence" (no contact in floats)
    from dem.cli import main

    ours, ode = verify.collision(verify.MIN_SPEED), verify.collision_ode(verify.MIN_SPEED)
    assert ours.max_overlap == pytest.approx(ode.max_overlap, rel=1e-3)
    for speed in (1e-300, 0.5 * verify.MIN_SPEED):
        for scene in (verify.collision, verify.collision_ode):
            with pytest.raises(ValueError, match="speed must be finite and >= 1e-06"):
                scene(speed)
    assert main(["verify", "collision", "--speed", "1e-300"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dem: collision: speed must be") and err.count("\n") == 1


def test_collision_too_fast_for_the_step_is_an_error_not_a_restitution(capsys):
    from dem.cli import main

    for speed in (3e4, 1e6):
        with pytest.raises(DEMError, match="in one step"):
            verify.collision(speed)
    # on the command line it is the arguments' fault: bad input naming them (was exit 1)
    for options in (["--speed", "200"], ["--speed", "1", "--tangential", "1e9"]):
        assert main(["verify", "collision", *options]) == 2
        err = capsys.readouterr().err
        assert (
            err.count("\n") == 1
            and " take the two disks beyond the engine's trustworthy range at the paper's dt ("
            in err
            and err.startswith("dem: verify collision: --speed")
        )


@pytest.mark.parametrize("chunks", [1, 2])
def test_disks_far_apart_fall_freely_without_a_huge_grid(chunks):
    # a bounding box of 1e12 cells: hashed cells hold it in a table sized to n
    simulation = Simulation(disks([[0.0, 0.0], [1e6, 1e6]]), chunks=chunks)
    simulation.run(800)
    t = simulation.state.time
    order = np.argsort(simulation.state.ids)
    expected = np.array([[0.0, -0.5 * t * t], [1e6, 1e6 - 0.5 * t * t]])  # constant g
    np.testing.assert_allclose(simulation.state.positions[order], expected, rtol=0, atol=1e-9)


def _brute_force_pairs(positions, diameters, fixed, skin):
    pairs = set()
    for i, j in itertools.combinations(range(len(positions)), 2):
        reach = 0.5 * (diameters[i] + diameters[j]) + skin
        if not (fixed[i] and fixed[j]) and np.sum((positions[i] - positions[j]) ** 2) < reach**2:
            pairs.add((min(i, j), max(i, j)))
    return pairs


@pytest.mark.parametrize("spread", [0.0, 1e3, 1e7])
def test_hashed_cells_find_every_pair_once(spread):
    from dem.neighbours import build_half_list, cell_grid, cell_size_for

    rng = np.random.default_rng(7)
    # three clumps, far apart for a spread > 0 (the cells then share hash buckets)
    centres = np.array([[0.0, 0.0], [spread, 0.0], [0.3 * spread, spread]])
    positions = np.concatenate([c + rng.uniform(0, 6, size=(40, 2)) for c in centres])
    diameters = rng.uniform(0.5, 1.0, len(positions))
    fixed = rng.random(len(positions)) < 0.2
    cell = cell_size_for(diameters, 0.15)
    grid = cell_grid(positions, cell)
    hashed = grid.columns * grid.rows > grid.tile_columns * grid.tile_rows
    assert hashed == (spread > 0)
    start, partners = build_half_list(positions, diameters, fixed, 0.15, cell)
    listed = [(min(i, j), max(i, j)) for i in range(len(positions))
              for j in partners[start[i] : start[i + 1]]]  # fmt: skip
    assert len(listed) == len(set(listed))  # once
    assert set(listed) == _brute_force_pairs(positions, diameters, fixed, 0.15)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="k_n must be finite"):
        ContactLaw(k_n=-1.0)
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        Simulation(disks([[0.0, 0.0]]), dt=0.0)
    with pytest.raises(ValueError, match="diameter must be finite and > 0"):
        disks([[0.0, 0.0]], diameter=0.0)
    with pytest.raises(ValueError, match="fixed disks must have zero velocity"):
        State([[0.0, 0.0]], [[1.0, 0.0]], [0.0], [1.0], [True])


def _small_silo(chunks, seed=4):
    rng = np.random.default_rng(seed)
    positions = np.column_stack([rng.uniform(1, 9, 60), rng.uniform(1, 30, 60)])
    positions = positions[np.argsort(positions[:, 1])]
    keep = [0]
    for k in range(1, len(positions)):  # drop overlapping starts
        if np.min(np.linalg.norm(positions[keep] - positions[k], axis=1)) > 1.05:
            keep.append(k)
    grains = disks(positions[keep], velocities=rng.normal(scale=0.3, size=(len(keep), 2)))
    walls = State.concatenate(
        wall_of_disks((-0.5, -0.5), (10.5, -0.5)),
        wall_of_disks((-0.5, 0.5), (-0.5, 35.0)),
        wall_of_disks((10.5, 0.5), (10.5, 35.0)),
    )
    return Simulation(State.concatenate(grains, walls), chunks=chunks)


def _trajectory(chunks):
    simulation = _small_silo(chunks)
    simulation.run(4000)
    order = np.argsort(simulation.state.ids)
    return simulation.state.positions[order], simulation.rebuilds


def test_same_configuration_same_trajectory():
    first, rebuilds = _trajectory(2)
    second, _ = _trajectory(2)
    np.testing.assert_array_equal(first, second)
    assert rebuilds > 1  # the neighbour list was rebuilt (and re-sorted) on the way


@pytest.mark.parametrize("frictional", [True, False])
def test_a_chunked_run_is_the_serial_run_bit_for_bit(numba_threads, frictional):
    # each disk's force gets its terms in the serial loop's order, whatever the chunks
    law = ContactLaw() if frictional else ContactLaw(mu=0.0)

    def run(chunks, threads):
        numba_threads(threads)
        simulation = Simulation(_small_silo(1).state, law, chunks=chunks, adaptive_threads=False)
        simulation.run(3000)
        order = np.argsort(simulation.state.ids)
        return simulation, {name: getattr(simulation.state, name)[order]
                            for name in ("positions", "velocities", "spins", "forces",
                                         "torques")}  # fmt: skip

    serial, reference = run(1, 1)
    assert serial.rebuilds > 2  # the list was rebuilt (and re-sorted) on the way
    for chunks in (2, 3, 7, 64):  # 64: a few disks a chunk, most pairs cross a boundary
        chunked, state = run(chunks, 2)
        assert chunked.steps == serial.steps and chunked.rebuilds == serial.rebuilds
        for name, values in reference.items():
            np.testing.assert_array_equal(state[name], values, err_msg=f"{chunks}: {name}")


def _clumps():
    """Four colliding clumps about 1000 d apart: a hashed cell grid (far more cells than
    disks), where the two upper clumps straddle the tile's edge and the sort by bucket puts
    some partners before their row (j < i)."""
    rng = np.random.default_rng(11)
    lattice = np.array([[x, y] for x in range(6) for y in range(5)], dtype=float) * 1.05
    positions = np.concatenate([lattice + corner for corner in
                                ([0, 0], [1000, 0], [0, 1010], [1010, 1010])])  # fmt: skip
    return disks(positions, velocities=rng.normal(scale=1.0, size=positions.shape))


def test_a_chunked_run_is_the_serial_run_on_a_hashed_grid_too(numba_threads):
    def run(chunks, threads):
        numba_threads(threads)
        simulation = Simulation(_clumps(), chunks=chunks, adaptive_threads=False)
        after_range = [simulation._incoming[0][c + 1] - simulation._incoming[1][c]
                       for c in range(chunks)] if chunks > 1 else [0]  # fmt: skip
        simulation.run(2000)
        order = np.argsort(simulation.state.ids)
        return simulation.state.positions[order], simulation.state.spins[order], after_range

    positions, spins, _ = run(1, 1)
    for chunks in (3, 200):  # 200: more chunks than disks, most of them empty
        chunked, chunked_spins, after_range = run(chunks, 2)
        assert sum(after_range) > 0  # pairs of later chunks' rows reach into earlier chunks
        np.testing.assert_array_equal(chunked, positions)
        np.testing.assert_array_equal(chunked_spins, spins)


def test_trajectory_does_not_depend_on_the_thread_count():
    code = (
        "import numba, numpy as np, sys; sys.path.insert(0, 'tests');"
        "from test_dem_engine import _trajectory;"
        "numba.set_num_threads(int(sys.argv[1]));"
        "p, _ = _trajectory(2); print(p.tobytes().hex()[:4000], float(p.sum()))"
    )
    outputs = [
        subprocess.run(
            [sys.executable, "-c", code, str(threads)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for threads in (1, 2)
    ]
    assert outputs[0] == outputs[1]


def test_outlet_removes_grains_without_rebuilding_every_step():
    closed = settled_silo(300, width=20.0, settle_time=1.0)
    opened = open_outlet(closed, 20.0, 6.0, chunks=1)
    before = int(np.sum(~opened.state.fixed))
    opened.run(int(4.0 / opened.dt))
    after = int(np.sum(~opened.state.fixed))
    assert after < before  # grains left through the outlet and were removed
    assert opened.rebuilds < opened.steps / 10


def test_added_grains_join_the_contacts():
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    simulation = Simulation(State.concatenate(disks([[0.5, 0.9]]), floor), chunks=1)
    simulation.run(int(4.0 / simulation.dt))
    simulation.add_grains(disks([[0.5, 2.2]]))  # lands on the first grain
    simulation.run(int(8.0 / simulation.dt))
    s = simulation.state
    assert s.forces[s.fixed].sum(axis=0) == pytest.approx([0.0, -2.0], abs=1e-8)
    assert sorted(s.ids[~s.fixed]) == [0, floor.n + 1]


def test_frictionless_law_compiles_without_the_tangential_work():
    from dem import integrator

    simulation = _small_silo(1)
    s = simulation.state
    arguments = (s.positions, s.velocities + 0.1, s.spins + 1.0, s.diameters, simulation._start,
                 simulation._partners, simulation._law)  # fmt: skip
    for frictional in (True, False):
        compute_forces = integrator.kernels(frictional, True)[0]
        forces, torques = np.zeros((s.n, 2)), np.full(s.n, np.nan)  # NaN: never written
        compute_forces(*arguments, forces, torques, 0.1)
        # the frictional kernel writes every torque; the frictionless one has no torque code
        assert np.all(np.isfinite(torques)) == frictional
        assert np.all(np.isnan(torques)) == (not frictional)


def test_cli_collision_json():
    completed = subprocess.run(
        [sys.executable, "-m", "dem.cli", "verify", "collision", "--speed", "1", "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    result = json.loads(completed.stdout)
    assert set(result) >= {"restitution", "contact_duration", "max_overlap"}
    assert result["contact_law"]["clip_attractive"] is True
    ode = verify.collision_ode(1.0)
    assert result["restitution"] == pytest.approx(ode.restitution, rel=1e-3)
    assert result["reference"]["restitution"] == ode.restitution  # the reference beside it
    assert result["relative_difference"]["restitution"] == pytest.approx(
        abs(result["restitution"] - ode.restitution) / ode.restitution, rel=1e-12
    )
    glued = subprocess.run(
        [sys.executable, "-m", "dem.cli", "verify", "collision", "--speed", "1", "--no-clip",
         "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    result = json.loads(glued.stdout)
    assert result["restitution"] == 0 and result["contact_duration"] is None


def test_each_chunk_sets_exactly_its_own_disks_to_the_serial_forces():
    """A chunk writes the forces and torques of its own range only (elsewhere the NaN stays),
    and there the serial loop's bits; pairs that cross a boundary are computed by both
    chunks. Reference: the serial force loop over all pairs."""
    from dem import integrator

    simulation = open_outlet(settled_silo(300, width=20.0, settle_time=1.0), 20.0, 6.0,
                             chunks=3)  # fmt: skip
    simulation.run(200)
    s = simulation.state
    start, partners, bounds = simulation._start, simulation._partners, simulation._bounds
    offsets, split, rows, index, cut = simulation._incoming
    law, limit = simulation._law, simulation.overlap_limit
    serial_forces, serial_torques = np.zeros((s.n, 2)), np.zeros(s.n)
    integrator._compute_forces(s.positions, s.velocities, s.spins, s.diameters, start,
                               partners, law, serial_forces, serial_torques, limit, True,
                               True)  # fmt: skip
    row_of = np.repeat(np.arange(s.n), np.diff(start))
    for c in range(3):
        low, high = bounds[c], bounds[c + 1]
        entries = slice(offsets[c], offsets[c + 1])
        # the incoming entries: every pair of another chunk's rows with a partner here
        outside = (row_of < low) | (row_of >= high)
        inside = (partners >= low) & (partners < high)
        np.testing.assert_array_equal(index[entries], np.flatnonzero(outside & inside))
        np.testing.assert_array_equal(rows[entries], row_of[index[entries]])
        assert np.all(rows[offsets[c] : split[c]] < low)
        assert np.all(rows[split[c] : offsets[c + 1]] >= high)
        assert np.all((partners[start[low] : start[cut[c]]] >= low)
                      & (partners[start[low] : start[cut[c]]] < high))  # fmt: skip
        forces, torques = np.full((s.n, 2), np.nan), np.full(s.n, np.nan)
        problem = integrator._chunk_forces(low, high, offsets[c], split[c], offsets[c + 1],
                                           cut[c], rows, index, s.positions, s.velocities,
                                           s.spins, s.diameters, start, partners, law, forces,
                                           torques, limit, True, True)  # fmt: skip
        assert problem[0] == -1
        assert np.any(serial_forces[low:high] != 0)  # the chunk has contacts
        assert offsets[c + 1] > offsets[c] or c == 0  # and pairs that cross into it
        np.testing.assert_array_equal(forces[low:high], serial_forces[low:high])
        np.testing.assert_array_equal(torques[low:high], serial_torques[low:high])
        assert np.all(np.isnan(np.delete(forces, np.s_[low:high], axis=0)))
        assert np.all(np.isnan(np.delete(torques, np.s_[low:high])))


def test_a_chunked_run_names_the_serial_runs_first_failure(numba_threads):
    """An overlap beyond the limit, a drift too long and a non-finite position stop a
    chunked run where and as they stop the serial one."""
    numba_threads(2)

    def failure(chunks, positions, velocities, lost=(), **settings):
        row = disks(positions, velocities=velocities)
        simulation = Simulation(row, chunks=chunks, adaptive_threads=False, **settings)
        simulation.state.velocities[list(lost), 0] = np.nan  # disks() refuses them
        with pytest.raises(DEMError) as error:
            simulation.run(2000)
        return str(error.value)

    x = np.arange(40.0) * 1.2
    positions = np.column_stack([x, np.zeros_like(x)])
    # two head-on pairs too deep in the same step: the first in the list's order is named
    velocities = np.zeros_like(positions)
    velocities[[10, 30], 0], velocities[[11, 31], 0] = 200.0, -200.0
    for case in ({}, {"allow_unstable_dt": True, "dt": 0.02}):
        messages = {chunks: failure(chunks, positions, velocities, **case) for chunks in (1, 4)}
        assert messages[1] == messages[4]
    fast = np.zeros_like(positions)
    fast[[5, 25], 1] = 1e4  # too long a drift for one step
    assert failure(1, positions, fast) == failure(4, positions, fast)
    assert "would move" in failure(4, positions, fast)
    still = np.zeros_like(positions)
    assert failure(1, positions, still, (7, 33)) == failure(4, positions, still, (7, 33))
    assert "non-finite position" in failure(4, positions, still, (7, 33))


def test_cell_grid_of_the_kept_disks_and_a_nan_refused():
    from dem.neighbours import cell_grid

    rng = np.random.default_rng(3)
    positions = rng.uniform(-5, 40, size=(200, 2))
    keep = rng.random(200) < 0.7
    low, high = positions[keep].min(axis=0), positions[keep].max(axis=0)
    grid = cell_grid(positions, 1.15, keep)
    assert (grid.x_low, grid.y_low) == (low[0], low[1])
    assert (grid.columns, grid.rows) == tuple(int(v) + 1 for v in (high - low) / 1.15)
    positions[5] = np.nan
    with pytest.raises(ValueError, match="no neighbour search resolves"):
        cell_grid(positions, 1.15)


@pytest.mark.parametrize(
    ("preset", "busy", "expected"),
    [(None, True, "passive"), (None, False, "default"), ("active", True, "active")],
)
def test_the_openmp_wait_follows_the_load_unless_the_user_chose(preset, busy, expected):
    # the load average and the running count are faked before the import: no idle core
    # (busy) or all idle
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if preset:
        env["OMP_WAIT_POLICY"] = preset
    load, running = ((os.cpu_count() or 1) + 0.5, (os.cpu_count() or 1) + 2) if busy else (0.0, 1)
    code = (f"import builtins, io, os; os.getloadavg = lambda: ({load}, {load}, {load}); "
            "real = builtins.open; builtins.open = lambda name, *a, **k: (io.StringIO("
            f"'{load} {load} {load} {running}/300 1234') if name == '/proc/loadavg' "
            "else real(name, *a, **k)); import dem.checks; "
            "print(os.environ.get('OMP_WAIT_POLICY', 'default'))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout  # fmt: skip
    assert out.strip() == expected


@pytest.mark.parametrize(
    ("average", "running", "expected"),
    [(3.0, 3, "passive"), (3.0, 1, "default"), (0.2, 3, "default"), (1.5, 2, "default")],
)
def test_a_load_that_has_ended_does_not_put_openmp_to_sleep(monkeypatch, average, running,
                                                            expected):  # fmt: skip
    # 2 cores: a minute's average of 3 with 3 tasks running now (this one and two others)
    # leaves no core idle; the same average with only this task running is a load that ended
    from superstat import _openmp

    monkeypatch.setenv("OMP_WAIT_POLICY", "")  # recorded, so that teardown restores it
    monkeypatch.delenv("OMP_WAIT_POLICY")
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(os, "getloadavg", lambda: (average, average, average))
    monkeypatch.setattr(_openmp, "_running_now", lambda: running)
    _openmp.choose_wait_policy()
    assert os.environ.get("OMP_WAIT_POLICY", "default") == expected


def test_the_running_count_is_the_fourth_fields_first_number(monkeypatch):
    import builtins
    import io

    from superstat._openmp import _running_now

    real = builtins.open
    fake = {"/proc/loadavg": "2.50 1.75 0.90 4/300 1234\n"}
    monkeypatch.setattr(builtins, "open", lambda name, *a, **k: (
        io.StringIO(fake[name]) if name in fake else real(name, *a, **k)))  # fmt: skip
    assert _running_now() == 4
    fake["/proc/loadavg"] = "garbled"
    assert _running_now() is None
    monkeypatch.setattr(builtins, "open", real)
    if not os.path.exists("/proc/loadavg"):
        assert _running_now() is None


def test_no_load_average_leaves_openmp_as_it_is(monkeypatch):
    from superstat import _openmp

    def unobtainable():
        raise OSError("Load average unobtainable")

    monkeypatch.setenv("OMP_WAIT_POLICY", "")
    monkeypatch.delenv("OMP_WAIT_POLICY")
    monkeypatch.setattr(os, "getloadavg", unobtainable)
    _openmp.choose_wait_policy()
    assert "OMP_WAIT_POLICY" not in os.environ


def _unequal_collision_ode(diameters, velocities, spins, fixed_partner, duration, law):
    """Two disks of any diameters (or one against a fixed disk) from first principles: the
    contact points' velocities v + omega x r, torques r x F, m = d^2, I = m d^2 / 8; the
    contact law of Eqs. 2.1-2.3 written out here again. DOP853 to 1e-11."""
    diameters = np.asarray(diameters, dtype=float)
    mass = diameters**2
    inertia = mass * diameters**2 / 8
    reach = diameters.sum() / 2

    def rhs(_t, y):
        position, velocity, spin = y[:4].reshape(2, 2), y[4:8].reshape(2, 2), y[8:]
        gap = position[0] - position[1]
        distance = math.hypot(*gap)
        if distance >= reach:
            return np.concatenate([velocity.ravel(), np.zeros(6)])
        normal = gap / distance
        tangent = np.array([normal[1], -normal[0]])
        arms = (-0.5 * diameters[0] * normal, 0.5 * diameters[1] * normal)
        point_velocity = [velocity[k] + spin[k] * np.array([-arms[k][1], arms[k][0]])
                          for k in range(2)]  # fmt: skip
        slip = float((point_velocity[0] - point_velocity[1]) @ tangent)
        separating = float((velocity[0] - velocity[1]) @ normal)
        f_n = max(law.k_n * (reach - distance) ** 1.5 - law.gamma_n * separating, 0.0)
        f_t = -math.copysign(min(law.mu * f_n, law.gamma_s * abs(slip)), slip)
        force = f_n * normal + f_t * tangent
        torque = [arms[0][0] * force[1] - arms[0][1] * force[0],  # r x F on disk 0
                  arms[1][1] * force[0] - arms[1][0] * force[1]]  # r x (-F) on disk 1  # fmt: skip
        accelerations = [force / mass[0], -force / mass[1]]
        angular = [torque[0] / inertia[0], torque[1] / inertia[1]]
        if fixed_partner:
            accelerations[1], angular[1] = np.zeros(2), 0.0
        return np.concatenate([velocity.ravel(), *accelerations, angular])

    start = np.concatenate([[0.0, 0.0, reach, 0.0], np.ravel(velocities), spins])
    solution = integrate.solve_ivp(rhs, (0.0, duration), start, method="DOP853", rtol=1e-11,
                                   atol=1e-14, max_step=1e-3)  # fmt: skip
    return solution.y[4:, -1]


@pytest.mark.parametrize(
    ("diameters", "velocities", "spins", "fixed_partner"),
    [
        ((0.6, 1.4), ((1.0, 0.0), (-0.5, 0.0)), (0.0, 0.0), False),
        ((0.6, 1.4), ((1.0, 0.4), (-0.5, -0.3)), (3.0, -1.0), False),
        ((0.6, 1.0), ((1.0, 0.3), (0.0, 0.0)), (2.0, 0.0), True),
    ],
    ids=["head-on", "oblique-spinning", "on-a-fixed-disk"],
)
def test_unequal_disks_collide_as_an_independent_ode_says(diameters, velocities, spins,
                                                          fixed_partner):  # fmt: skip
    law, duration = ContactLaw(), 0.6
    reference = _unequal_collision_ode(diameters, velocities, spins, fixed_partner, duration, law)
    errors = []
    for dt in (6.25e-5, 1.5625e-5):
        reach = sum(diameters) / 2
        state = State([[0.0, 0.0], [reach - 1e-12, 0.0]], velocities, list(spins),
                      list(diameters), [False, fixed_partner])  # fmt: skip
        simulation = Simulation(state, law, dt=dt, gravity=(0.0, 0.0), skin=0.5, chunks=1)
        simulation.run(round(duration / dt))
        s = simulation.state
        order = np.argsort(s.ids)
        engine = np.concatenate([s.velocities[order].ravel(), s.spins[order]])
        errors.append(float(np.max(np.abs(engine - reference))))
    assert errors[0] < 1e-5
    assert errors[0] / errors[1] > 10  # second order: 16 for a step four times shorter


@pytest.mark.slow  # every verification scene: about a minute on one core
def test_every_row_of_the_verification_table_meets_its_criterion():
    rows = verify.verification_table()
    assert len(rows) >= 30
    failed = [(r["scene"], r["engine"], r["reference"], r["criterion"]) for r in rows
              if not r["passed"]]  # fmt: skip
    assert not failed, failed
