"""Photometric calibration: response recovery and HDR merging against synthetic truth and
Debevec's own Memorial Church HDR; the ColorChecker matrix fit."""

import numpy as np
import pytest

from arlight.core.image_io import read_image
from arlight.dnfi.server.calibration import (
    colour_checker_reference,
    fit_colour_matrix,
    load_stack,
    merge_hdr,
    read_exposure_list,
    recover_response,
)
from conftest import require_shared


def synthetic_stack(rng):
    radiance = np.exp(rng.uniform(-4, 3, (48, 64, 3))).astype(np.float32)
    radiance[:8, :8] = 300.0  # a lamp: clipped in all but the shortest exposures
    times = np.array([1 / 64, 1 / 16, 1 / 4, 1.0, 4.0], np.float32)
    images = [np.round(255 * np.clip(radiance * t / 4, 0, 1) ** (1 / 2.2)).astype(np.uint8) for t in times]
    return radiance, times, images


def test_merged_stack_recovers_relative_radiance(rng):
    radiance, times, images = synthetic_stack(rng)
    response = recover_response(images, times)
    hdr = merge_hdr(images, times, response)
    ratio = np.log(hdr / radiance)
    ratio -= np.median(ratio)  # radiance is known up to one scale
    assert np.median(np.abs(ratio)) < 0.05
    assert np.abs(ratio[:8, :8]).max() < 0.3  # the clipped lamp comes from the short exposures


def test_memorial_church_matches_debevecs_hdr():
    folder = require_shared("hdr-stacks/memorial")
    entries = read_exposure_list(folder / "memorial.hdr_image_list.txt")
    assert len(entries) == 16 and entries[0][1] == pytest.approx(32.0)
    images, times = load_stack(entries)
    hdr = merge_hdr(images, times, recover_response(images, times))
    reference = read_image(folder / "memorial.hdr")[..., :3].mean(2)
    # Debevec's HDR was merged with his own curve and weights: in the darkest quarter (sensor
    # noise in the longest exposures) the two differ; elsewhere their log radiance agrees
    brighter = reference > np.percentile(reference, 25)
    ours, theirs = np.log(hdr.mean(2)[brighter] + 1e-9), np.log(reference[brighter] + 1e-9)
    assert np.corrcoef(ours, theirs)[0, 1] > 0.96
    span = np.percentile(hdr.mean(2), 99.9) / np.percentile(hdr.mean(2), 0.1)
    assert span > 1e3  # a real high dynamic range, as the church's windows and shadows have


def test_colour_matrix_on_the_real_frobisher_colorchecker(tmp_path):
    """``arlight dnfi calibrate`` on a real bracket with a ColorChecker: the fitted matrix brings
    the patches closer to their reference values than white balance alone, and its file reads back."""
    from typer.testing import CliRunner

    from arlight.cli.main import app
    from arlight.dnfi.server.calibration import (
        Calibration,
        checker_centres,
        exif_exposure_time,
        patch_colours,
        stack_entries,
    )

    folder = require_shared("hdr-stacks/frobisher_001")
    entries = stack_entries(folder)
    assert [t for _, t in entries] == [0.125, 1.0, 8.0]
    assert [exif_exposure_time(p) for p, _ in entries] == [0.125, 1.0, 8.0]
    # the classic 24-patch half of the ColorChecker Passport, located by eye in this 640x426 image
    result = CliRunner().invoke(app, ["dnfi", "calibrate", str(folder), "--first", "407.5,215", "--last", "438,232",
                                      "--out", str(tmp_path / "cal.json"), "--hdr", str(tmp_path / "merged.exr")])
    assert result.exit_code == 0, result.output
    calibration = Calibration.read(tmp_path / "cal.json")
    measured = patch_colours(read_image(tmp_path / "merged.exr"), checker_centres((407.5, 215), (438, 232)))
    reference = colour_checker_reference()
    white = np.linalg.norm(reference[18])
    error = np.linalg.norm(measured @ calibration.colour_matrix.T - reference, axis=1) / white
    diagonal = (reference * measured).sum(0) / (measured * measured).sum(0)  # white balance only
    error_diagonal = np.linalg.norm(measured * diagonal - reference, axis=1) / white
    # measured 0.055 (the patches are 5 pixels wide and located by eye); 0.062 for white balance alone
    assert np.median(error) < 0.08 and np.median(error) <= np.median(error_diagonal)
    np.testing.assert_allclose(np.median(error), calibration.error, rtol=1e-3)
    assert calibration.response.shape == (256, 3)


def test_colour_matrix_is_recovered_from_checker_patches(rng):
    reference = colour_checker_reference()
    assert reference.shape == (24, 3)
    np.testing.assert_allclose(reference[18], reference[18].mean(), rtol=0.05)  # the white patch is neutral
    camera = np.array([[0.9, 0.15, -0.05], [0.05, 1.1, -0.1], [0.0, -0.2, 1.3]])
    measured = reference @ np.linalg.inv(camera).T
    np.testing.assert_allclose(fit_colour_matrix(measured, reference), camera, atol=1e-6)
    noisy = measured * (1 + 0.01 * rng.standard_normal(measured.shape))
    assert np.abs(fit_colour_matrix(noisy, reference) - camera).max() < 0.1
