"""Dryden turbulence: the generated series has the Dryden spectra and variances."""

import itertools

import numpy as np
import pytest
from scipy.signal import welch

from quadsim.wind import DrydenTurbulence, dryden_psd

DT = 0.02
TURB = DrydenTurbulence(
    sigma_ned=(1.0, 1.5, 0.5), length_ned=(30.0, 20.0, 10.0), mean_speed=5.0, seed=3
)


@pytest.fixture(scope="module")
def series():
    return TURB.generator(DT).sample(2**17)


def test_psd_integrates_to_the_variance():
    omega = np.linspace(0.0, 2e4, 4_000_001)
    for form in ("longitudinal", "lateral"):
        phi = dryden_psd(omega, 2.0, 30.0, 5.0, form)
        assert np.trapezoid(phi, omega) == pytest.approx(4.0, rel=2e-3)


def test_variances_are_the_intensities(series):
    np.testing.assert_allclose(series.std(axis=0), TURB.sigma_ned, rtol=0.05)


def test_spectra_follow_the_dryden_psd(series):
    f, s_hz = welch(series, fs=1.0 / DT, nperseg=4096, axis=0)
    phi_hz = 2.0 * np.pi * TURB.psd(2.0 * np.pi * f)  # per Hz, one-sided
    # Bands from the scale frequencies V/L (~0.03-0.08 Hz) to 1/10 of Nyquist (aliasing < 3%).
    edges = np.geomspace(0.02, 2.5, 9)
    for lo, hi in itertools.pairwise(edges):
        band = (f >= lo) & (f < hi)
        ratio = s_hz[band].mean(axis=0) / phi_hz[band].mean(axis=0)
        np.testing.assert_allclose(ratio, 1.0, atol=0.15, err_msg=f"band {lo:.3f}-{hi:.3f} Hz")
    # The two forms differ: the lateral one has a flatter top and a later roll-off, which a
    # first-order model in its place would miss by far more than the tolerance above.
    wrong = 2.0 * np.pi * dryden_psd(2.0 * np.pi * f, 1.5, 20.0, 5.0, "longitudinal")
    band = (f >= 0.1) & (f < 0.3)
    assert s_hz[band, 1].mean() / wrong[band].mean() > 1.3


def test_same_seed_same_series_and_reset_repeats():
    gen = TURB.generator(DT)
    first = gen.sample(500)
    np.testing.assert_array_equal(first, TURB.generator(DT).sample(500))
    gen.reset()
    np.testing.assert_array_equal(first, gen.sample(500))
    other = DrydenTurbulence(seed=4).generator(DT).sample(500)
    assert not np.array_equal(first, other)
