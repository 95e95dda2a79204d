"""The Dryden turbulence: MIL-F-8785C's scales, the exact discretisation against the
model's autocorrelation, and the drawn gusts' statistics."""

import jax
import numpy as np
import pytest

from jaxbez import dynamics
from jaxbez.dynamics import _wind

FOOT = 0.3048


def test_scales_follow_the_low_altitude_formulas():
    # At 1000 ft the model is isotropic: L = h, sigma_u = sigma_v = sigma_w = 0.1 W20.
    top = dynamics.dryden_scales(1000 * FOOT, "moderate")
    np.testing.assert_allclose(top.length, 1000 * FOOT, rtol=1e-12)
    np.testing.assert_allclose(top.sigma, 0.1 * 30 * 1852 / 3600, rtol=1e-12)
    # At 100 ft, by the formulas written out in feet.
    low = dynamics.dryden_scales(100 * FOOT, 10.0)
    factor = 0.177 + 0.000823 * 100
    np.testing.assert_allclose(
        low.length, [100 / factor**1.2 * FOOT] * 2 + [100 * FOOT], rtol=1e-12
    )
    np.testing.assert_allclose(low.sigma, [1.0 / factor**0.4] * 2 + [1.0], rtol=1e-12)
    assert (
        low.sigma[0] > low.sigma[2] and low.length[0] > low.length[2]
    )  # horizontal gusts dominate near the ground
    np.testing.assert_allclose(dynamics.INTENSITIES["severe"], 45 * 0.514444, rtol=1e-5)


@pytest.mark.parametrize("length", [20.0, 150.0])
def test_the_discretised_filter_has_the_models_autocorrelation_at_every_lag(length):
    airspeed, step = 25.0, 0.05
    transition, factor, covariance, output = (
        np.asarray(x) for x in _wind._transverse_filter(length, airspeed, step)
    )
    lags = np.arange(40)
    state = covariance.copy()
    discrete = []
    for _ in lags:  # C A_d^k P C^T
        discrete.append(output @ state @ output)
        state = transition @ state
    expected = dynamics.gust_correlation(lags * step, length, 1.0, airspeed, "lateral")
    np.testing.assert_allclose(discrete, expected, atol=1e-12)
    # The one-step noise keeps the stationary covariance stationary.
    np.testing.assert_allclose(
        transition @ covariance @ transition.T + factor @ factor.T, covariance, atol=1e-14
    )


def test_drawn_gusts_have_the_models_variance_and_correlation():
    scales = dynamics.dryden_scales(50.0, "moderate")
    airspeed, step = 25.0, 0.1
    times, gusts = dynamics.turbulence(
        jax.random.key(7),
        duration=600.0,
        step=step,
        airspeed=airspeed,
        altitude=50.0,
        intensity="moderate",
        shape=(64,),
    )
    assert gusts.shape == (64, times.size, 3) and times[-1] >= 600.0
    gusts = np.asarray(gusts)
    # 64 independent 600 s records: the variance's standard error is a few per cent of
    # it for the shortest scale; 5 standard errors of its estimate over the records.
    variance = (gusts**2).mean(axis=1)  # (64, 3)
    mean, spread = variance.mean(0), variance.std(0) / np.sqrt(64)
    assert np.all(np.abs(mean - scales.sigma**2) < 5 * spread), (mean, scales.sigma**2, spread)
    for k, name in enumerate(("longitudinal", "lateral", "vertical")):
        lag = max(1, round(0.5 * scales.length[k] / airspeed / step))  # half a scale length
        product = (gusts[:, lag:, k] * gusts[:, :-lag, k]).mean(axis=1)
        want = dynamics.gust_correlation(
            lag * step, scales.length[k], scales.sigma[k], airspeed, name
        )
        assert abs(product.mean() - want) < 5 * product.std() / np.sqrt(64), (
            name,
            product.mean(),
            want,
        )
    # Reproducible from the key; another key, other gusts.
    again = dynamics.turbulence(
        jax.random.key(7),
        duration=600.0,
        step=step,
        airspeed=airspeed,
        altitude=50.0,
        intensity="moderate",
        shape=(64,),
    )[1]
    np.testing.assert_array_equal(again, gusts)
    other = dynamics.turbulence(jax.random.key(8), duration=10.0, step=step, airspeed=airspeed)[1]
    assert not np.allclose(other, gusts[0, : other.shape[0]])


def test_bad_inputs_name_the_argument():
    with pytest.raises(ValueError, match="altitude must be in"):
        dynamics.dryden_scales(1000.0)
    with pytest.raises(ValueError, match="intensity must be one of"):
        dynamics.dryden_scales(50.0, "gale")
    with pytest.raises(ValueError, match="finite and >= 0"):
        dynamics.dryden_scales(50.0, -3.0)
    with pytest.raises(ValueError, match="step must be finite and > 0"):
        dynamics.turbulence(jax.random.key(0), duration=10.0, step=0.0, airspeed=20.0)
    with pytest.raises(ValueError, match="airspeed must be finite and > 0"):
        dynamics.turbulence(jax.random.key(0), duration=10.0, step=0.1, airspeed=float("nan"))
    with pytest.raises(ValueError, match="samples of"):
        dynamics.turbulence(jax.random.key(0), duration=1e6, step=0.1, airspeed=20.0)
    with pytest.raises(ValueError, match="component must be"):
        dynamics.gust_correlation(1.0, 10.0, 1.0, 20.0, "sideways")
