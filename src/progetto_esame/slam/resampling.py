"""Particle weights: gmapping's normalisation, Neff, low-variance resampling, entropy."""
import numpy as np
from numpy.typing import ArrayLike

__all__ = ['normalize_log_weights', 'neff', 'systematic_resample', 'weight_entropy']


def normalize_log_weights(log_w: ArrayLike, gain: float = 1.0) -> np.ndarray:
    """Normalised weights exp(gain (log_w - max)) / sum.

    gmapping uses gain = 1 / (ogain * particles): the log-likelihoods are flattened
    so that one scan does not wipe out all but a few particles."""
    log_w = np.asarray(log_w, dtype=float)
    w = np.exp(gain * (log_w - log_w.max()))
    return w / w.sum()


def neff(w: ArrayLike) -> float:
    """Effective number of particles 1 / sum(w^2) of normalised weights."""
    w = np.asarray(w, dtype=float)
    return 1.0 / float(np.sum(w * w))


def systematic_resample(w: ArrayLike, rng: np.random.Generator) -> np.ndarray:
    """Indices of N particles drawn with one random offset and N equally spaced pointers.

    Low variance: a particle of weight w is copied floor(N w) or ceil(N w) times."""
    w = np.asarray(w, dtype=float)
    n = len(w)
    positions = (rng.random() + np.arange(n)) / n
    cum = np.cumsum(w)
    cum[-1] = 1.0
    return np.minimum(np.searchsorted(cum, positions, side='right'), n - 1)


def weight_entropy(w: ArrayLike) -> float:
    """Entropy -sum(w log w) of normalised weights (log N when all are equal)."""
    w = np.asarray(w, dtype=float)
    w = w[w > 0]
    return float(-np.sum(w * np.log(w)))
