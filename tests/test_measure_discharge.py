"""The discharge's live measurements against brute force over every pair."""

import numpy as np
import pytest

from dem.measure.discharge import contact_counts


def brute_force_counts(positions, diameters, gap):
    """Contacts and neighbours from the full distance matrix (O(n^2), no cells)."""
    difference = positions[:, None, :] - positions[None, :, :]
    distance = np.sqrt(np.sum(difference**2, axis=-1))
    reach = 0.5 * (diameters[:, None] + diameters[None, :])
    off_diagonal = ~np.eye(len(positions), dtype=bool)
    contacts = np.sum((distance < reach) & off_diagonal, axis=1)
    neighbours = np.sum((distance < reach + gap) & off_diagonal, axis=1)
    return contacts, neighbours


@pytest.mark.parametrize("gap", [0.0, 0.1, 0.5])
def test_contact_counts_match_every_pair_on_unequal_disks(gap):
    rng = np.random.default_rng(5)
    positions = rng.uniform(0.0, 12.0, (400, 2))
    diameters = rng.uniform(0.6, 1.4, 400)
    contacts, neighbours = contact_counts(positions, diameters, gap)
    expected_contacts, expected_neighbours = brute_force_counts(positions, diameters, gap)
    assert contacts.sum() > 0 and (neighbours.sum() > contacts.sum()) == (gap > 0)
    np.testing.assert_array_equal(contacts, expected_contacts)
    np.testing.assert_array_equal(neighbours, expected_neighbours)


def test_touching_disks_are_neighbours_not_contacts_and_far_disks_do_not_matter():
    # a square lattice of unit disks at exactly one diameter: every pair touches with zero
    # overlap (not a contact), diagonals are 0.414 d apart; one disk 1e6 d away
    grid = np.stack(np.meshgrid(np.arange(6.0), np.arange(6.0)), axis=-1).reshape(-1, 2)
    positions = np.vstack([grid, [[1e6, -1e6]]])
    diameters = np.ones(len(positions))
    contacts, neighbours = contact_counts(positions, diameters, 0.1)
    expected_contacts, expected_neighbours = brute_force_counts(positions, diameters, 0.1)
    assert contacts.sum() == 0
    assert neighbours[7] == 4 and neighbours[0] == 2 and neighbours[-1] == 0
    np.testing.assert_array_equal(neighbours, expected_neighbours)
    np.testing.assert_array_equal(contacts, expected_contacts)


def test_no_disk_counts_nothing():
    contacts, neighbours = contact_counts(np.zeros((0, 2)), np.zeros(0), 0.1)
    assert contacts.shape == neighbours.shape == (0,)
