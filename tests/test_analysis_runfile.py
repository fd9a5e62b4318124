"""Run-file readers on small synthetic files in the silo layout; PDFs and stage averages."""

import math

import h5py
import numpy as np
import pytest
from scipy import stats

from dem.analysis import displacement_pdf, stage_average_velocity
from dem.runfile import read_local_velocity, read_tracks, read_velocity_stages


def _write_run(path, *, scale=1.0, format_name="silo-superstat run"):
    """Three grains over five frames; grain 7 misses frame 2 (a gap in its track)."""
    frames = [[3, 5, 7], [3, 5, 7], [3, 5], [5, 3, 7], [3, 7]]
    time = np.array([0.0, 0.5, 0.9, 1.2, 1.4])
    ids = np.concatenate(frames)
    offset = np.concatenate([[0], np.cumsum([len(f) for f in frames])])
    frame_of_row = np.repeat(np.arange(5), [len(f) for f in frames])
    # x = id, z = 10 - frame: each track's position is predictable.
    position = np.column_stack([ids, 10.0 - frame_of_row]).astype(float)
    x, z = np.linspace(0, 4, 5), np.linspace(0, 2, 3)
    with h5py.File(path, "w") as handle:
        handle.attrs.update(
            {
                "format": format_name,
                "format_version": 1,
                "library_version": "test",
                "seed": 1,
                "status": "complete",
                "scene": "",
                "outlet_width": 3.8,
            }
        )
        tracking = handle.create_group("tracking")
        tracking["time"], tracking["offset"], tracking["id"] = time, offset, ids
        tracking["position"] = position
        tracking.attrs["window"] = [0.0, 15.0, 0.0, 15.0]
        tracking.attrs["resolution"] = 0.01
        field = handle.create_group("velocity_field")
        field["x"], field["z"] = x, z
        field["stage_drop"] = np.array([0.0, 2.0])
        field["stage_time"] = np.array([0.0, 1.4]) * scale
        density = np.full((2, 3, 5), scale)
        density[:, 0, 0] = 0.0  # an empty cell
        momentum = np.zeros((2, 3, 5, 2))
        momentum[1, ..., 1] = -density[1]  # v_z = -1 at the last stage
        field["density"], field["momentum"] = density, momentum
        field.attrs["kernel_width"] = 1.0


def test_read_tracks_keeps_a_missed_frame_as_a_gap(tmp_path):
    _write_run(tmp_path / "a.h5")
    tracks = read_tracks(tmp_path / "a.h5")
    # grain 3: frames 0-4; grain 5: 0-3; grain 7: 0, 1, 3, 4 (one track, spanning 5 frames).
    assert sorted(tracks.lengths.tolist()) == [4, 4, 5]
    assert sorted(tracks.spans.tolist()) == [4, 5, 5]
    for k in range(tracks.count):
        track = tracks.track(k)
        assert np.all(track[:, 0] == track[0, 0])
        frames = tracks.frame[tracks.offsets[k] : tracks.offsets[k + 1]]
        np.testing.assert_array_equal(track[:, 1], 10.0 - frames)
    assert np.all(tracks.run == 0)


def test_read_tracks_of_several_runs(tmp_path):
    paths = [tmp_path / "a.h5", tmp_path / "b.h5"]
    for path in paths:
        _write_run(path)
    tracks = read_tracks(paths)
    assert tracks.count == 6 and sorted(set(tracks.run.tolist())) == [0, 1]
    assert len(set(tracks.frame[tracks.offsets[:-1]][tracks.run == 1]) & set(range(5))) == 0


def test_velocity_stages_average_momentum_over_density(tmp_path):
    paths = [tmp_path / "a.h5", tmp_path / "b.h5"]
    _write_run(paths[0], scale=1.0)
    _write_run(paths[1], scale=3.0)
    stages = read_velocity_stages(paths)
    assert stages.density.shape == (2, 2, 3, 5) and stages.kernel_width == 1.0
    velocity = stage_average_velocity(stages.density, stages.momentum, min_density=0.5)
    # Both runs have v_z = -1 in the last stage; the empty cell is NaN on purpose.
    np.testing.assert_allclose(velocity[1, 1:, :, 1], -1.0)
    assert np.isnan(velocity[:, 0, 0]).all()
    # Mass weighting: run a (density 1, momentum 0) and run b (density 3, momentum -3) give
    # -3/(1 + 3) = -0.75 for the mean of momentum over the mean of density (the mean of
    # their velocities would be -0.5).
    density = np.stack([np.ones((1, 1, 1)), 3 * np.ones((1, 1, 1))])
    momentum = np.stack([np.zeros((1, 1, 1, 2)), np.full((1, 1, 1, 2), -3.0)])
    np.testing.assert_allclose(stage_average_velocity(density, momentum, min_density=0.1), -0.75)


def test_local_velocity_from_a_run_file(tmp_path):
    _write_run(tmp_path / "a.h5")
    field = read_local_velocity(tmp_path / "a.h5", min_density=0.5)
    # Linear in time between the stages (0 at t = 0, -1 at t = 1.4).
    np.testing.assert_allclose(field([[2.0, 1.0]], [0.7]), [[0.0, -0.5]])


def test_other_formats_are_refused(tmp_path):
    # one opener for every reader: the same messages whichever reads the file
    _write_run(tmp_path / "c.h5", format_name="something else")
    for read in (read_tracks, read_velocity_stages):
        with pytest.raises(ValueError, match="is not a silo run file"):
            read(tmp_path / "c.h5")
    for version in (0, 2):
        _write_run(tmp_path / "v.h5")
        with h5py.File(tmp_path / "v.h5", "a") as f:
            f.attrs["format_version"] = version
        with pytest.raises(ValueError, match=f"format_version {version}; this library reads 1"):
            read_tracks(tmp_path / "v.h5")


def test_displacement_pdf_against_both_references():
    rng = np.random.default_rng(40)
    values = 0.003 * rng.standard_normal(50_000)
    pdf = displacement_pdf(values)
    assert pdf.std == pytest.approx(0.003, rel=0.02)
    u = pdf.binned.centres
    np.testing.assert_allclose(pdf.equation_3_1, (2 / math.pi) / (1 + u**2) ** 2, rtol=1e-12)
    np.testing.assert_allclose(pdf.gaussian, stats.norm.pdf(u), rtol=1e-14)
    # A Gaussian sample matches the Gaussian within its Poisson errors (bins with >= 50 counts)
    # and not Eq. 3.1.
    full = pdf.binned.counts >= 50
    pull = (pdf.binned.density - pdf.gaussian) / pdf.binned.error
    assert np.all(np.abs(pull[full]) < 4)
    assert np.mean(((pdf.binned.density - pdf.equation_3_1) / pdf.binned.error)[full] ** 2) > 25
