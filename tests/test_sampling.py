import numpy as np
import pytest
from scipy import stats

import reference_brdf
from arlight.core import sampling


def chi_square_p(counts, probabilities):
    """Pearson's test of observed counts against cell probabilities (cells expecting < 5 pooled out)."""
    counts, expected = counts.ravel(), probabilities.ravel() * counts.sum() / probabilities.sum()
    keep = expected > 5
    assert counts[~keep].sum() <= 0.01 * counts.sum()
    return stats.chisquare(counts[keep], expected[keep] * counts[keep].sum() / expected[keep].sum()).pvalue


def test_hammersley_and_halton_known_values():
    np.testing.assert_allclose(sampling.hammersley(4), [[0, 0], [0.25, 0.5], [0.5, 0.25], [0.75, 0.75]])
    np.testing.assert_allclose(sampling.halton(4), [[0, 0], [0.5, 1 / 3], [0.25, 2 / 3], [0.75, 1 / 9]])
    np.testing.assert_allclose(sampling.radical_inverse_base2(np.array([1, 2, 3, 6])), [0.5, 0.25, 0.75, 0.375])


def histogram_against_pdf(directions, pdf, bins=12):
    """Counts in (cos theta, phi) cells against the pdf integrated over each cell (midpoint rule, refined)."""
    cos_edges = np.linspace(0, 1, bins + 1)
    phi_edges = np.linspace(-np.pi, np.pi, bins + 1)
    counts, _, _ = np.histogram2d(directions[:, 2], np.arctan2(directions[:, 1], directions[:, 0]),
                                  bins=[cos_edges, phi_edges])
    fine = 8
    c = (np.arange(bins * fine) + 0.5) / (bins * fine)
    p = -np.pi + (np.arange(bins * fine) + 0.5) / (bins * fine) * 2 * np.pi
    cc, pp = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(1 - cc**2)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), cc], -1).reshape(-1, 3)
    cell = (1 / (bins * fine)) * (2 * np.pi / (bins * fine))  # d(cos theta) d(phi) = solid angle
    expected = (pdf(d) * cell).reshape(bins, fine, bins, fine).sum((1, 3))
    return counts, expected


@pytest.mark.parametrize("exponent", [None, 1.0, 20.0])
def test_hemisphere_warps_follow_their_pdfs(rng, exponent):
    u = rng.uniform(size=(200_000, 2))
    if exponent is None:
        directions, pdf = sampling.sample_cosine_hemisphere(u), reference_brdf.pdf_cosine_hemisphere
    else:
        directions = reference_brdf.sample_blinn_phong_lobe(u, exponent)
        pdf = lambda d: reference_brdf.pdf_blinn_phong_lobe(d, exponent)  # noqa: E731
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1, atol=1e-12)
    counts, expected = histogram_against_pdf(directions, pdf)
    np.testing.assert_allclose(expected.sum(), 1, atol=2e-3)  # the pdf integrates to one
    assert chi_square_p(counts, expected) > 1e-3


def test_orthonormal_basis_is_right_handed(rng):
    normals = sampling.sample_uniform_sphere(rng.uniform(size=(1000, 2)))
    normals[0] = [0, 0, -1]
    tangent, bitangent = sampling.orthonormal_basis(normals)
    frame = np.stack([tangent, bitangent, normals], axis=2)
    np.testing.assert_allclose(np.einsum("nij,nik->njk", frame, frame), np.broadcast_to(np.eye(3), (1000, 3, 3)),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(frame), 1, atol=1e-12)
    np.testing.assert_allclose(sampling.to_world(np.array([[0, 0, 1.0]] * 1000), normals), normals, atol=1e-12)


def test_image_distribution_histogram_matches_weights(rng):
    weights = rng.uniform(0, 1, (6, 9)) ** 3
    weights[2, :] = 0  # an empty row
    weights[4, 3] = 0
    distribution = sampling.ImageDistribution(weights)
    points = distribution.sample(rng.uniform(size=(300_000, 2)))
    assert points[:, 0].min() >= 0 and points[:, 0].max() < 9 and points[:, 1].max() < 6
    counts, _, _ = np.histogram2d(points[:, 1], points[:, 0], bins=[6, 9], range=[[0, 6], [0, 9]])
    assert counts[2].sum() == 0 and counts[4, 3] == 0
    assert chi_square_p(counts.ravel(), weights.ravel()) > 1e-3
    np.testing.assert_allclose(distribution.pdf(points[:10]), (weights / weights.sum())[
        points[:10, 1].astype(int), points[:10, 0].astype(int)])
    with pytest.raises(ValueError):
        sampling.ImageDistribution(np.zeros((2, 2)))


@pytest.mark.parametrize("samples", [16, 12])
def test_stratified_uniforms_fill_their_strata_and_keep_the_mean_with_less_variance(samples):
    """16 samples a point: one in each cell of a 4 x 4 grid; 12: one in each row and each column
    of a 12 x 12 grid. Over 20000 points, the per-point mean of cos(theta) under cosine-weighted
    directions (exactly 2/3) is unbiased and at least twice as steady as from independent points."""
    rng = np.random.default_rng(3)
    count = 20000
    u = sampling.stratified_uniforms(count, samples, rng).reshape(count, samples, 2)
    assert ((u >= 0) & (u < 1)).all()
    if samples == 16:
        cells = np.floor(u * 4).astype(int) @ [4, 1]
        assert all(len(np.unique(c)) == 16 for c in cells[:100])
    else:
        for axis in (0, 1):
            assert (np.sort(np.floor(u[:, :, axis] * samples).astype(int), axis=1) == np.arange(samples)).all()
    stratified = sampling.sample_cosine_hemisphere(u.reshape(-1, 2))[:, 2].reshape(count, samples).mean(axis=1)
    plain = sampling.sample_cosine_hemisphere(rng.random((count * samples, 2)))[:, 2].reshape(count, samples).mean(axis=1)
    assert stratified.mean() == pytest.approx(2.0 / 3.0, abs=4 * stratified.std() / np.sqrt(count))
    assert stratified.std() < 0.5 * plain.std()
