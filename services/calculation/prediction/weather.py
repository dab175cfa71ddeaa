"""Weather Model (WM): a constant wind vector, an optional power-law vertical profile, seeded gusts."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shared.errors import InputError

__all__ = ["WeatherModel"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class WeatherModel:
    """Wind in the local ENU frame (m/s: the velocity of the air, not the direction it comes from).

    Parameters
    ----------
    wind_enu_m_s
        Mean wind at ``reference_height_m`` (east, north, up).
    shear_exponent
        Power-law profile ``w(h) = w_ref * (max(h, 1 m) / h_ref) ** alpha`` on the horizontal wind;
        ``0`` (default) gives a height-independent wind. 1/7 is the open-terrain textbook value.
    reference_height_m
        Height above take-off where ``wind_enu_m_s`` holds (m).
    gust_sigma_m_s, gust_time_constant_s, gust_seed
        Gusts: a first-order Gauss-Markov process per axis (standard deviation, correlation time),
        drawn from ``numpy.random.default_rng(gust_seed)`` so a prediction is reproducible.
    air_density_kg_m3
        For the power model.
    """

    wind_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shear_exponent: float = 0.0
    reference_height_m: float = 10.0
    gust_sigma_m_s: float = 0.0
    gust_time_constant_s: float = 2.0
    gust_seed: int = 0
    air_density_kg_m3: float = 1.225

    def __post_init__(self) -> None:
        if len(self.wind_enu_m_s) != 3 or not all(math.isfinite(w) for w in self.wind_enu_m_s):
            raise InputError(f"weather wind_enu_m_s must be three finite numbers, got {self.wind_enu_m_s!r}")
        for name in ("reference_height_m", "gust_time_constant_s", "air_density_kg_m3"):
            if not getattr(self, name) > 0:
                raise InputError(f"weather {name} must be positive, got {getattr(self, name)!r}")
        if not 0 <= self.shear_exponent < 1:
            raise InputError(f"weather shear_exponent must be in [0, 1), got {self.shear_exponent!r}")
        if not self.gust_sigma_m_s >= 0:
            raise InputError(f"weather gust_sigma_m_s must be >= 0, got {self.gust_sigma_m_s!r}")

    def mean_wind(self, height_m: FloatArray) -> FloatArray:
        """Mean wind at heights above take-off, shape ``(N,)`` -> ``(N, 3)`` (m/s)."""
        h = np.asarray(height_m, dtype=float)
        w = np.broadcast_to(np.asarray(self.wind_enu_m_s, dtype=float), (*h.shape, 3)).copy()
        if self.shear_exponent > 0:
            scale = (np.maximum(h, 1.0) / self.reference_height_m) ** self.shear_exponent
            w[..., :2] *= scale[..., None]
        return w

    def wind(self, t_s: FloatArray, height_m: FloatArray) -> FloatArray:
        """Wind with gusts at sample times ``t_s`` (uniformly spaced, shape ``(N,)``) -> ``(N, 3)``."""
        w = self.mean_wind(height_m)
        t = np.asarray(t_s, dtype=float)
        if self.gust_sigma_m_s > 0 and t.size > 1:
            dt = float(t[1] - t[0])
            phi = math.exp(-dt / self.gust_time_constant_s)
            rng = np.random.default_rng(self.gust_seed)
            noise = rng.standard_normal((t.size, 3)) * self.gust_sigma_m_s * math.sqrt(1 - phi * phi)
            noise[0] = rng.standard_normal(3) * self.gust_sigma_m_s  # stationary start
            from scipy.signal import lfilter  # only gusty weather pays for importing scipy.signal

            w = w + lfilter([1.0], [1.0, -phi], noise, axis=0)
        return w

    def worst_mean_wind_m_s(self, heights_m: FloatArray) -> FloatArray:
        """Mean wind at each of ``heights_m`` (the candidates a leg meets), shape ``(K, 3)``."""
        return self.mean_wind(np.asarray(heights_m, dtype=float))
