"""The cross-entropy method's Gaussian mixture: scikit-learn's EM, vectorised over components."""

import math
import warnings

import numpy as np
import pytest

from benchbin.planning.mixture import fit_gaussian_mixture


def sklearn_fit(x, k, seed, reg_covar=0.01):
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    g = GaussianMixture(
        n_components=k, covariance_type="full", reg_covar=reg_covar, weights_init=np.full(k, 1.0 / k), random_state=seed
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        g.fit(x)
    return g


@pytest.mark.parametrize("n,seed", [(63, 0), (63, 1), (13, 2), (13, 3), (40, 4), (2, 5)])
def test_same_fit_as_scikit_learn(n, seed):
    rng = np.random.default_rng(seed)
    # elites in standardised units: clustered, as CEM elites are
    x = rng.normal(size=(n, 5)) * 0.3 + rng.integers(0, 3, size=(n, 1)) * 1.5
    x = (x - x.mean(axis=0)) / x.std(axis=0)
    k = max(1, math.ceil(0.4 * n))
    ours = fit_gaussian_mixture(x, k, reg_covar=0.01, weights_init=np.full(k, 1.0 / k), seed=seed)
    ref = sklearn_fit(x, k, seed)
    assert ours.n_iter == ref.n_iter_ and ours.converged == ref.converged_
    np.testing.assert_allclose(ours.weights, ref.weights_, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(ours.means, ref.means_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(ours.covariances, ref.covariances_, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(ours.cov_chol @ np.swapaxes(ours.cov_chol, 1, 2), ours.covariances, atol=1e-12)


def test_two_separated_clusters_are_found_and_reg_covar_is_on_the_diagonal():
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.normal(-5, 0.1, (30, 2)), rng.normal(5, 0.1, (30, 2))])
    fit = fit_gaussian_mixture(x, 2, reg_covar=0.5, weights_init=np.full(2, 0.5), seed=0)
    order = np.argsort(fit.means[:, 0])
    np.testing.assert_allclose(fit.means[order], [[-5, -5], [5, 5]], atol=0.1)
    np.testing.assert_allclose(fit.weights, [0.5, 0.5], atol=1e-6)
    # within-cluster variance 0.01, plus 0.5 added to each diagonal
    assert np.all(np.abs(np.diagonal(fit.covariances, axis1=1, axis2=2) - 0.51) < 0.01)
    assert fit.converged
