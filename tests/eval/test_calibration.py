"""eval.calibration's fitted maps: temperature recovers a known over-confidence, isotonic regression
is monotone and calibrates what it was fitted on, and the per-K study fits on validation only."""
import numpy as np
import pytest

from eval.calibration import (
    ace_interval,
    ace_of_draws,
    average_calibration_error,
    fit_beta_calibration,
    fit_calibration,
    fit_temperature,
    methods_study,
)


def overconfident(n: int, seed: int, temperature: float = 2.0):
    """Labels drawn from sigmoid(z) and the reported probabilities sigmoid(temperature * z)."""
    rng = np.random.default_rng(seed)
    z = rng.normal(0, 2, n)
    label = rng.random(n) < 1 / (1 + np.exp(-z))
    return 1 / (1 + np.exp(-temperature * z)), label


def test_temperature_recovers_the_overconfidence():
    prob, label = overconfident(200_000, 0)
    assert fit_temperature(prob, label) == pytest.approx(2.0, rel=0.03)


def test_beta_calibration_recovers_a_known_map():
    """Labels drawn from sigmoid(a ln o - b ln(1 - o) + c) of uniform o: the fit finds (a, b, c)."""
    rng = np.random.default_rng(5)
    prob = rng.uniform(0.001, 0.999, 400_000)
    truth = np.array([0.6, 1.4, 0.3])
    label = rng.random(len(prob)) < 1 / (1 + np.exp(-(truth[0] * np.log(prob) - truth[1] * np.log1p(-prob) + truth[2])))
    assert fit_beta_calibration(prob, label) == pytest.approx(truth, abs=0.03)


@pytest.mark.parametrize("method", ["beta", "temperature", "beta-calibration", "isotonic"])
def test_each_fit_lowers_the_error_on_fresh_data(method):
    prob, label = overconfident(100_000, 1)
    fresh_prob, fresh_label = overconfident(100_000, 2)
    fit, _ = fit_calibration(method, prob, label)
    before = average_calibration_error(fresh_prob, fresh_label)
    after = average_calibration_error(fit(fresh_prob), fresh_label)
    assert after < (0.8 if method == "beta" else 0.5) * before, (before, after)   # beta: another family, a grid
    grid = np.linspace(0, 1, 101)
    assert np.all(np.diff(fit(grid)) >= -1e-12)                   # every map keeps the order of probabilities


def test_methods_study_per_k_is_fitted_on_validation():
    pv, lv = overconfident(50_000, 3)
    pt, lt = overconfident(50_000, 4)
    kv, kt = np.arange(50_000) % 2 + 1, np.arange(50_000) % 2 + 1
    study = methods_study((pv, lv, kv), (pt, lt, kt, np.arange(50_000) % 7))
    assert set(study) == {"raw", "beta", "temperature", "beta-calibration", "isotonic"}
    assert study["raw"]["per_k"]["1"] == pytest.approx(average_calibration_error(pt[kt == 1], lt[kt == 1]))
    assert study["temperature"]["parameter"]["2"] == pytest.approx(fit_temperature(pv[kv == 2], lv[kv == 2]))
    assert all(study["isotonic"]["per_k"][k] < study["raw"]["per_k"][k] for k in ("1", "2"))
    with pytest.raises(ValueError, match="choose from"):
        fit_calibration("platt", pv, lv)


def test_ace_of_a_draw_is_the_ace_of_its_points():
    """A draw of whole objects (object 0 twice, object 2 once, ...) has the ACE of those points
    concatenated; all objects once is the plain ACE; the interval holds it."""
    prob, label = overconfident(30_000, 6)
    objects = np.arange(30_000) % 5
    weights = np.array([[1, 1, 1, 1, 1], [2, 0, 1, 0, 2]], np.float64)
    points = np.concatenate([np.flatnonzero(objects == o) for o, w in enumerate(weights[1]) for _ in range(int(w))])
    ace = ace_of_draws(prob, label, objects, weights)
    assert ace[0] == pytest.approx(average_calibration_error(prob, label))
    assert ace[1] == pytest.approx(average_calibration_error(prob[points], label[points]))
    lo, hi = ace_interval(prob, label, objects)
    assert lo <= average_calibration_error(prob, label) <= hi
