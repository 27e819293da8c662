"""The tests' independent NumPy reference of :mod:`arlight.core.shading_model`: the same BRDFs in
a local shading frame (z = surface normal), vectorised over ``N`` direction pairs, float64.

Every BRDF offers ``eval(wi, wo)`` -> ``(N, 3)`` BRDF value f (1/sr, RGB, without the cosine),
``sample(u, wo)`` -> ``(wi (N, 3), pdf (N,))`` and ``pdf(wi, wo)`` -> ``(N,)`` in solid angle.
Directions are unit vectors pointing away from the surface; ``u`` is ``(N, 2)`` uniform in [0, 1).
A Monte Carlo estimate of the directional albedo is ``mean(f(wi, wo) cos(theta_i) / pdf(wi))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import sampling
from arlight.core.colour import luminance
from arlight.core.materials import ObjectMaterial


def pdf_cosine_hemisphere(directions: np.ndarray) -> np.ndarray:
    """Solid-angle pdf of ``sampling.sample_cosine_hemisphere``: ``(N,)``, 0 below the horizon."""
    return np.clip(np.asarray(directions, np.float64)[:, 2], 0.0, None) / np.pi


def sample_blinn_phong_lobe(u: np.ndarray, exponent: float) -> np.ndarray:
    """Directions (half vectors) distributed as the normalised lobe (n + 1) / (2 pi) cos^n(theta)."""
    u = np.asarray(u, np.float64)
    cos_theta = (1.0 - u[:, 0]) ** (1.0 / (exponent + 1.0))
    phi = 2.0 * np.pi * u[:, 1]
    sin_theta = np.sqrt(np.clip(1.0 - cos_theta * cos_theta, 0.0, None))
    return np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta], axis=1)


def pdf_blinn_phong_lobe(directions: np.ndarray, exponent: float) -> np.ndarray:
    """Solid-angle pdf of :func:`sample_blinn_phong_lobe`: ``(N,)``, 0 below the horizon."""
    cos_theta = np.clip(np.asarray(directions, np.float64)[:, 2], 0.0, None)
    return (exponent + 1.0) / (2.0 * np.pi) * cos_theta**exponent


def _rgb(value) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, np.float64), (3,)).copy()


def _half_vectors(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    h = wi + wo
    return h / np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-12)


def _reflect(wo: np.ndarray, h: np.ndarray) -> np.ndarray:
    return 2.0 * np.sum(wo * h, axis=1, keepdims=True) * h - wo


def _upper(wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """Both directions above the surface: ``(N,)`` bool."""
    return (wi[:, 2] > 0) & (wo[:, 2] > 0)


def normalised_blinn_phong_distribution(h: np.ndarray, exponent: float) -> np.ndarray:
    """Hoffman et al. 2010's normalised Blinn-Phong term (n + 8) / (8 pi) cos^n(theta_h): ``(N,)``."""
    return (exponent + 8.0) / (8.0 * np.pi) * np.clip(h[:, 2], 0.0, None) ** exponent


def _lobe_sample(u: np.ndarray, wo: np.ndarray, exponent: float) -> tuple[np.ndarray, np.ndarray]:
    h = sample_blinn_phong_lobe(u, exponent)
    return _reflect(wo, h), h


def _lobe_pdf(wi: np.ndarray, wo: np.ndarray, exponent: float) -> np.ndarray:
    h = _half_vectors(wi, wo)
    cos_oh = np.maximum(np.abs(np.sum(wo * h, axis=1)), 1e-12)
    return np.where(wi[:, 2] > 0, pdf_blinn_phong_lobe(h, exponent) / (4.0 * cos_oh), 0.0)


@dataclass(frozen=True)
class Lambert:
    """Ideal diffuse reflector, f = albedo / pi. albedo: RGB in [0, 1]."""

    albedo: tuple[float, float, float] | float = 0.5

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        return np.where(_upper(wi, wo)[:, None], _rgb(self.albedo) / np.pi, 0.0)

    def sample(self, u: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wi = sampling.sample_cosine_hemisphere(u)
        return wi, pdf_cosine_hemisphere(wi)

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        return pdf_cosine_hemisphere(wi)


@dataclass(frozen=True)
class BlinnPhong:
    """Diffuse plus normalised Blinn-Phong specular (Hoffman et al. 2010), thesis eq. 2.17:

    f = diffuse / pi + specular (n + 8) / (8 pi) cos^n(theta_h). diffuse, specular: RGB, with
    diffuse + specular <= 1 for energy conservation; exponent n >= 0 (higher is shinier).
    Sampling picks the diffuse or the specular lobe in proportion to their luminance.
    """

    specular: tuple[float, float, float] | float = 0.04
    exponent: float = 64.0
    diffuse: tuple[float, float, float] | float = 0.0

    @property
    def _diffuse_probability(self) -> float:
        kd, ks = float(luminance(_rgb(self.diffuse))), float(luminance(_rgb(self.specular)))
        return kd / (kd + ks) if kd + ks > 0 else 1.0

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        d = normalised_blinn_phong_distribution(_half_vectors(wi, wo), self.exponent)
        value = _rgb(self.diffuse) / np.pi + _rgb(self.specular) * d[:, None]
        return np.where(_upper(wi, wo)[:, None], value, 0.0)

    def sample(self, u: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = np.asarray(u, np.float64).copy()
        p = self._diffuse_probability
        diffuse = u[:, 0] < p
        u[:, 0] = np.where(diffuse, u[:, 0] / max(p, 1e-12), (u[:, 0] - p) / max(1.0 - p, 1e-12))
        specular_wi, _ = _lobe_sample(u, wo, self.exponent)
        wi = np.where(diffuse[:, None], sampling.sample_cosine_hemisphere(u), specular_wi)
        return wi, self.pdf(wi, wo)

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        p = self._diffuse_probability
        return p * pdf_cosine_hemisphere(wi) + (1.0 - p) * _lobe_pdf(wi, wo, self.exponent)


def rescaled_schlick_fresnel(cos_theta: np.ndarray, eta: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Fresnel reflectance of a conductor with complex index eta + i k, Lazanyi and Szirmay-Kalos 2005:

    F = ((eta - 1)^2 + 4 eta (1 - cos)^5 + k^2) / ((eta + 1)^2 + k^2), exact at normal and
    grazing incidence. cos_theta: ``(N,)``; eta, k: ``(3,)``. Returns ``(N, 3)``.
    """
    c = np.clip(np.asarray(cos_theta, np.float64), 0.0, 1.0)[:, None]
    eta, k = _rgb(eta), _rgb(k)
    return ((eta - 1.0) ** 2 + 4.0 * eta * (1.0 - c) ** 5 + k**2) / ((eta + 1.0) ** 2 + k**2)


@dataclass(frozen=True)
class Metal:
    """Rough metal: normalised Blinn-Phong distribution times the rescaled Schlick Fresnel term.

    eta, k: real and imaginary refractive index per RGB channel (gold is about
    (0.17, 0.42, 1.37) and (3.2, 2.4, 1.8)); exponent: Blinn-Phong exponent.
    """

    eta: tuple[float, float, float] = (0.17, 0.42, 1.37)
    k: tuple[float, float, float] = (3.2, 2.4, 1.8)
    exponent: float = 128.0

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        h = _half_vectors(wi, wo)
        fresnel = rescaled_schlick_fresnel(np.sum(wi * h, axis=1), self.eta, self.k)
        value = fresnel * normalised_blinn_phong_distribution(h, self.exponent)[:, None]
        return np.where(_upper(wi, wo)[:, None], value, 0.0)

    def sample(self, u: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wi, _ = _lobe_sample(u, wo, self.exponent)
        return wi, self.pdf(wi, wo)

    def pdf(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        return _lobe_pdf(wi, wo, self.exponent)



def reference_brdf(material: ObjectMaterial):
    """The NumPy BRDF of ``material`` (glass: its VAL highlights' lobe, weight 1, no diffuse)."""
    if material.kind == "lambert":
        return Lambert(material.albedo)
    if material.kind == "phong":
        return BlinnPhong(specular=material.specular, exponent=material.exponent, diffuse=material.albedo)
    if material.kind == "metal":
        return Metal(material.eta, material.k, material.exponent)
    return BlinnPhong(specular=1.0, exponent=material.exponent, diffuse=0.0)
