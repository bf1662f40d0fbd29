"""A full-covariance Gaussian mixture fitted by EM: scikit-learn's ``GaussianMixture.fit``, vectorised
over components.

The cross-entropy method refits a mixture three times a plan, on a few dozen elite points in 5-D with
up to ~26 components. scikit-learn loops over components in Python (a Cholesky factorisation and a
triangular solve per component per EM step, each through SciPy's wrappers), which cost ~4.5 ms a fit;
the same steps on (k, d, d) stacks cost a fraction of that. The algorithm is scikit-learn's (1.x,
``covariance_type="full"``, ``n_init=1``, ``init_params="kmeans"``, given initial weights):

- initial responsibilities: one-hot labels of ``sklearn.cluster.KMeans(n_clusters=k, n_init=1,
  random_state=seed)``; initial means and covariances from them, the weights as given;
- E step: log N(x | mu_k, Sigma_k) via the precision Cholesky factors, plus log weights, normalised
  by log-sum-exp; the lower bound is the mean log-likelihood;
- M step: n_k = sum of responsibilities + 10 eps, means, covariances + ``reg_covar`` on the
  diagonal, weights n_k / n;
- stop when the lower bound changes by less than ``tol`` (1e-3) or after ``max_iter`` (100) steps,
  keeping the last M step's parameters (not converging is not an error, as in the reference policy).

``tests/unit/test_mixture.py`` checks the result against scikit-learn's on random elites.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np


@dataclass
class FittedMixture:
    weights: np.ndarray  # (k,) summing to 1
    means: np.ndarray  # (k, d)
    covariances: np.ndarray  # (k, d, d)
    cov_chol: np.ndarray  # (k, d, d) lower Cholesky factors of the covariances
    n_iter: int
    converged: bool


@functools.lru_cache(maxsize=1)
def _threadpools():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # found once: making one scans the loaded libraries (~2 ms)


def _params(x: np.ndarray, resp: np.ndarray, reg_covar: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    nk = resp.sum(axis=0) + 10 * np.finfo(resp.dtype).eps
    means = resp.T @ x / nk[:, None]
    diff = x[None, :, :] - means[:, None, :]  # (k, n, d)
    cov = np.einsum("kn,kni,knj->kij", resp.T, diff, diff) / nk[:, None, None]
    d = x.shape[1]
    cov[:, np.arange(d), np.arange(d)] += reg_covar
    return nk, means, cov


def _precision_cholesky(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lower factors L (L L^T = Sigma) and the (k, d, d) upper factors U with U U^T = Sigma^-1
    (scikit-learn's ``precisions_cholesky_``)."""
    chol = np.linalg.cholesky(cov)
    eye = np.broadcast_to(np.eye(cov.shape[1]), cov.shape)
    return chol, np.swapaxes(np.linalg.solve(chol, eye), 1, 2)  # (L^-1)^T


def _log_resp(x: np.ndarray, weights: np.ndarray, means: np.ndarray, prec_chol: np.ndarray) -> tuple[float, np.ndarray]:
    d = x.shape[1]
    log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)  # (k,)
    y = np.einsum("ni,kij->nkj", x, prec_chol) - np.einsum("ki,kij->kj", means, prec_chol)[None]
    log_prob = -0.5 * (d * np.log(2 * np.pi) + (y * y).sum(axis=2)) + log_det  # (n, k)
    weighted = log_prob + np.log(weights)
    top = weighted.max(axis=1, keepdims=True)
    norm = (top + np.log(np.exp(weighted - top).sum(axis=1, keepdims=True)))[:, 0]
    return float(norm.mean()), weighted - norm[:, None]


def fit_gaussian_mixture(
    x: np.ndarray,
    k: int,
    *,
    reg_covar: float,
    weights_init: np.ndarray,
    seed: int,
    tol: float = 1e-3,
    max_iter: int = 100,
) -> FittedMixture:
    """Fit a ``k``-component full-covariance mixture to (n, d) ``x`` (n >= k >= 1); see the module docstring."""
    from sklearn.cluster import KMeans

    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    # k-means on a few dozen points: one thread (thread pools only slow it down)
    with _threadpools().limit(limits=1):
        labels = KMeans(n_clusters=k, n_init=1, random_state=seed).fit(x).labels_
    resp = np.zeros((n, k))
    resp[np.arange(n), labels] = 1.0
    _, means, cov = _params(x, resp, reg_covar)
    weights = np.asarray(weights_init, dtype=np.float64)
    chol, prec_chol = _precision_cholesky(cov)
    lower, converged, it = -np.inf, False, 0
    for it in range(1, max_iter + 1):
        prev = lower
        lower, log_resp = _log_resp(x, weights, means, prec_chol)
        nk, means, cov = _params(x, np.exp(log_resp), reg_covar)
        weights = nk / nk.sum()
        chol, prec_chol = _precision_cholesky(cov)
        if abs(lower - prev) < tol:
            converged = True
            break
    return FittedMixture(weights, means, cov, chol, it, converged)
