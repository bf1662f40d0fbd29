"""The cross-entropy method of Dex-Net 2.0's grasping policy, on plain feature vectors.

Nothing here knows about images or networks: the caller gives seed candidates as an (m, d) array of
features, a ``score`` callable ((n, d) -> (n,) quality, called once per round with the whole round)
and an ``accept`` callable ((n, d) -> (n,) bool: may this sample be kept?). The policy's features
are [p1_u, p1_v, p2_u, p2_v, depth_m]; its score is the GQ-CNN and its accept the segmentation mask.

The loop is the public gqcnn implementation's (``CrossEntropyRobustGraspingPolicy``):

1. ``seed_samples`` of the accepted candidates, drawn uniformly without replacement (all when fewer;
   the candidates are visited in a random order and tested in chunks until enough are accepted).
2. ``iterations`` times: score the current samples; the elite are the top
   ``ceil(elite_frac * n)`` (at least 2; a round of one sample ends the method); standardise them (their own mean and
   standard deviation per feature, a
   zero deviation read as 1); fit a Gaussian mixture of ``ceil(gmm_component_frac * n_elite)``
   full-covariance components (scikit-learn's EM, vectorised in ``mixture.py``: k-means
   initialisation, uniform initial weights, ``reg_covar`` added to the diagonals in standardised
   units); draw ``samples_per_round`` samples and map them back to
   feature units, keeping only the accepted ones (drawing again, up to ``resample_tries`` draws, until
   the round is full; it may end smaller, and one with none accepted is a failure).
3. Score the last round and return its argmax, as the reference does (``select: final``); or, with
   ``select: all``, the best sample scored in any round (never worse in predicted quality: in 5-D the
   final round of 50 often holds nothing as good as the best seed).

With the defaults (250 seeds, 3 iterations of 50) that is 4 ``score`` calls and 400 scored samples.
Randomness: the seed subset, the mixture's k-means initialisation (its ``random_state`` drawn from
``rng``) and the mixture samples (drawn here from the fitted weights, means and Cholesky factors
with ``rng``) all come from the ``rng`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from benchbin.errors import BenchbinError, InputError

from .mixture import fit_gaussian_mixture

ScoreFn = Callable[[np.ndarray], np.ndarray]
AcceptFn = Callable[[np.ndarray], np.ndarray]


class CEMConfig(BaseModel):
    """The cross-entropy method's parameters; defaults are Dex-Net 2.0's (PARAMETERS.md)."""

    model_config = ConfigDict(extra="forbid")
    seed_samples: int = Field(250, ge=1, description="candidates scored first (paper 250; supplement 100)")
    iterations: int = Field(3, ge=0, description="refits of the mixture")
    samples_per_round: int = Field(50, ge=1, description="mixture samples scored per iteration")
    elite_frac: float = Field(0.25, gt=0, le=1, description="fraction of a round that forms the elite")
    gmm_component_frac: float = Field(0.4, gt=0, le=1, description="mixture components per elite sample")
    gmm_reg_covar: float = Field(0.01, gt=0, description="added to covariance diagonals (standardised units)")
    resample_tries: int = Field(10, ge=1, description="mixture draws per round to fill it with accepted samples")
    select: Literal["final", "all"] = Field(
        "final", description="argmax of the final round (the reference) or of every scored sample"
    )


class CEMError(BenchbinError):
    """A round could not be filled: no mixture sample was accepted in ``resample_tries`` draws."""


@dataclass
class RoundStats:
    n: int  # samples scored in this round
    best_q: float
    elite_mean_q: float | None  # None for the final round (no refit)


@dataclass
class CEMResult:
    features: np.ndarray  # (d,) the returned sample
    q: float  # its score
    evaluated: int  # samples scored in all
    rounds: list[RoundStats] = field(default_factory=list)
    last_round: np.ndarray | None = None  # (n, d) the samples of the final round
    seeds: np.ndarray | None = None  # (m, d) the first round (the accepted seed candidates)
    seed_q: np.ndarray | None = None  # (m,) their scores


def elite_indices(q: np.ndarray, frac: float) -> np.ndarray:
    """Indices of the top ``ceil(frac * n)`` scores (at least 2, at most n: a mixture needs two
    points), best first (ties: the lower index first)."""
    n_elite = min(len(q), max(2, math.ceil(frac * len(q))))
    order = np.lexsort((np.arange(len(q)), -np.asarray(q, dtype=np.float64)))
    return order[:n_elite]


@dataclass
class Mixture:
    """A Gaussian mixture in feature units: samples are ``mean + std * (standardised sample)``."""

    weights: np.ndarray  # (k,)
    means: np.ndarray  # (k, d) standardised
    chol: np.ndarray  # (k, d, d) lower Cholesky factors of the standardised covariances
    mean: np.ndarray  # (d,) of the elite
    std: np.ndarray  # (d,)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        comp = rng.choice(len(self.weights), size=n, p=self.weights)
        eps = rng.standard_normal((n, self.means.shape[1]))
        z = self.means[comp] + np.einsum("nij,nj->ni", self.chol[comp], eps)
        return self.mean + self.std * z


def fit_mixture(elite: np.ndarray, cfg: CEMConfig, rng: np.random.Generator) -> Mixture:
    """The mixture of step 2, fitted to the (e, d) elite features."""
    mean = elite.mean(axis=0)
    std = elite.std(axis=0)
    std[std == 0] = 1.0
    z = (elite - mean) / std
    k = max(1, math.ceil(cfg.gmm_component_frac * len(elite)))
    # a few elite points per component may not converge to 1e-3 in 100 EM steps; the fit is used as
    # it stands, as in the reference implementation
    fit = fit_gaussian_mixture(
        z, k, reg_covar=cfg.gmm_reg_covar, weights_init=np.full(k, 1.0 / k), seed=int(rng.integers(2**31 - 1))
    )
    return Mixture(fit.weights, fit.means, fit.cov_chol, mean, std)  # weights: n_k / n, summing to 1


def sample_round(mix: Mixture, n: int, accept: AcceptFn, tries: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` accepted mixture samples (the first accepted of up to ``tries`` draws of ``n``)."""
    kept: list[np.ndarray] = []
    have = 0
    for _ in range(tries):
        x = mix.sample(n, rng)
        ok = _accept(accept, x)
        kept.append(x[ok])
        have += int(ok.sum())
        if have >= n:
            break
    if have == 0:
        raise CEMError(f"no mixture sample was accepted in {tries} draws of {n}")
    return np.concatenate(kept)[:n]


def _accept(accept: AcceptFn, x: np.ndarray) -> np.ndarray:
    ok = np.asarray(accept(x))
    if ok.shape != (len(x),) or ok.dtype != bool:
        raise InputError(f"accept returned {ok.dtype} of shape {ok.shape}, expected bool of shape ({len(x)},)")
    return ok


def _score(score: ScoreFn, x: np.ndarray) -> np.ndarray:
    q = np.asarray(score(x), dtype=np.float64)
    if q.shape != (len(x),):
        raise InputError(f"score returned shape {q.shape}, expected ({len(x)},)")
    if not np.isfinite(q).all():
        raise InputError(f"score returned {int((~np.isfinite(q)).sum())} non-finite values")
    return q


def accepted_in_random_order(cand: np.ndarray, accept: AcceptFn, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of the first ``k`` accepted candidates (all when fewer) of a uniform random order,
    in that order: a uniform sample without replacement of the accepted ones. ``accept`` is called
    on chunks only until ``k`` are found, so a costly ``accept`` (the jaw-room test) sees a fraction
    of thousands of candidates. (The Dex-Net 2.1 dataset's image candidates are drawn with it too.)"""
    order = rng.permutation(len(cand))
    found: list[np.ndarray] = []
    n_found, chunk = 0, max(2 * k, 64)
    for start in range(0, len(order), chunk):
        idx = order[start : start + chunk]
        hit = idx[_accept(accept, cand[idx])]
        found.append(hit)
        n_found += len(hit)
        if n_found >= k:
            break
    return np.concatenate(found)[:k] if found else np.zeros(0, dtype=np.intp)


def _accepted_seeds(cand: np.ndarray, accept: AcceptFn, k: int, rng: np.random.Generator) -> np.ndarray:
    """``k`` of the accepted candidates uniformly without replacement (all when fewer), in their
    original order."""
    idx = accepted_in_random_order(cand, accept, k, rng)
    if len(idx) == 0:
        raise CEMError(f"none of the {len(cand)} candidates is accepted")
    return cand[np.sort(idx)]


def cross_entropy_method(
    candidates: np.ndarray, score: ScoreFn, accept: AcceptFn, cfg: CEMConfig, rng: np.random.Generator
) -> CEMResult:
    """Run the method from (m, d) ``candidates`` (m >= 1); see the module docstring.

    Raises CEMError when a round gets no accepted sample."""
    cand = np.asarray(candidates, dtype=np.float64)
    if cand.ndim != 2 or len(cand) == 0:
        raise InputError(f"candidates must be a non-empty (m, d) array (got shape {cand.shape})")
    cand = _accepted_seeds(cand, accept, cfg.seed_samples, rng)
    x, rounds, evaluated = cand, [], 0
    best_x, best_q = None, -np.inf
    seed_q = None
    for i in range(cfg.iterations + 1):
        q = _score(score, x)
        if i == 0:
            seed_q = q
        evaluated += len(x)
        k = int(np.argmax(q))
        last = i == cfg.iterations or len(x) < 2  # a single sample: nothing to fit a mixture to
        if (q[k] > best_q) if cfg.select == "all" else last:
            best_x, best_q = x[k].copy(), float(q[k])
        if last:
            rounds.append(RoundStats(len(x), float(q[k]), None))
            break
        elite = elite_indices(q, cfg.elite_frac)
        rounds.append(RoundStats(len(x), float(q[k]), float(q[elite].mean())))
        mix = fit_mixture(x[elite], cfg, rng)
        x = sample_round(mix, cfg.samples_per_round, accept, cfg.resample_tries, rng)
    return CEMResult(best_x, best_q, evaluated, rounds, x, cand, seed_q)
