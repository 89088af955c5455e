"""A bit-reproducible float64 forward pass of a trained SB3 policy's deterministic action.

Why: a learned policy in closed loop with the arm is chaotic enough that float32 rounding
differences between CPUs (MKL/oneDNN GEMM kernels chosen per ISA, SIMD ``asinh``/``tanh``) grow
into different COFs: the shipped SAC policy gives 0.4076 on one x86-64 machine and 0.4181 on
another (``benchmarks/policy_spread.py`` measures the spread). This module evaluates the *same
weights* in float64 with one fixed order of operations:

- explicit loops compiled by numba (``@njit(cache=True)``), no ``fastmath`` (so no reassociation,
  no contraction to FMA, no vectorised reductions), no ``np.dot``/``@`` (BLAS kernels differ per
  CPU);
- transcendental functions through ``math.tanh``/``math.asinh``/... inside numba, i.e. scalar
  glibc libm calls, never numpy's SIMD ufuncs (``np.tanh``, ``np.arcsinh`` dispatch AVX-512 and
  AVX2 kernels whose last bits differ).

The action it computes is SB3's ``predict(obs, deterministic=True)`` evaluated in float64:

- SAC: ``features -> actor.latent_pi -> actor.mu -> tanh -> unscale to the action box``;
- TD3: ``features -> actor.mu`` (ending in ``Tanh``) ``-> unscale``;
- PPO (``ActorCriticPolicy`` with a diagonal Gaussian): ``features -> mlp_extractor.policy_net ->
  action_net -> clip to the action box`` (what ``predict`` does for an unsquashed policy).

``features`` is SB3's ``FlattenExtractor`` (identity) or `agents.rl.features.AsinhObs`
(``asinh(obs / scale)``). It agrees with torch's float32 ``predict`` to float32 precision
(~1e-5 relative, checked in ``tests/test_rl.py``), and its result is the same on every x86-64
CPU with FMA (checked there under ``NPY_DISABLE_CPU_FEATURES``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

#: Activation name -> code of the compiled kernel.
ACTIVATIONS = {"identity": 0, "relu": 1, "tanh": 2, "elu": 3, "leaky_relu": 4, "gelu": 5}
POSTS = ("unscale", "clip", "none")


@njit(cache=True)
def _act(s, code, alpha):
    if code == 0:
        return s
    if code == 1:
        return s if s > 0.0 else 0.0
    if code == 2:
        return math.tanh(s)
    if code == 3:
        return s if s > 0.0 else alpha * math.expm1(s)
    if code == 4:
        return s if s >= 0.0 else alpha * s
    return 0.5 * s * (1.0 + math.erf(s / math.sqrt(2.0)))


@njit(cache=True)
def dense(x, w, b, code, alpha):
    """Apply a dense layer ``act(x @ w.T + b)`` row by row, each sum in index order from 0.

    The bias is added after the sum.

    Parameters
    ----------
    x : ndarray, shape (n, n_in)
        The layer's inputs.
    w : ndarray, shape (n_out, n_in)
        Its weights.
    b : ndarray, shape (n_out,)
        Its biases.
    code : int
        The activation's code (`ACTIVATIONS`).
    alpha : float
        The activation's parameter (ELU's alpha, leaky ReLU's slope; else unused).

    Returns
    -------
    ndarray, shape (n, n_out)
        The layer's outputs.
    """
    n, n_in = x.shape
    n_out = w.shape[0]
    y = np.empty((n, n_out))
    for r in range(n):
        for i in range(n_out):
            s = 0.0
            for j in range(n_in):
                s += w[i, j] * x[r, j]
            y[r, i] = _act(s + b[i], code, alpha)
    return y


@njit(cache=True)
def asinh_map(x, scale):
    """Compute ``asinh(x / scale)`` entry-wise with libm's scalar ``asinh``.

    Parameters
    ----------
    x : ndarray, shape (n, m)
        Observations.
    scale : ndarray, shape (m,)
        The scale of each entry.

    Returns
    -------
    ndarray, shape (n, m)
        The mapped observations.
    """
    n, m = x.shape
    y = np.empty((n, m))
    for r in range(n):
        for j in range(m):
            y[r, j] = math.asinh(x[r, j] / scale[j])
    return y


@njit(cache=True)
def normalize_map(x, mean, var, eps, clip):
    """Apply VecNormalize's observation map ``clip((x - mean) / sqrt(var + eps), -clip, clip)``.

    Parameters
    ----------
    x : ndarray, shape (n, m)
        Observations.
    mean : ndarray, shape (m,)
        The running mean of each entry.
    var : ndarray, shape (m,)
        The running variance of each entry.
    eps : float
        Added to the variance.
    clip : float
        The bound of the normalised value.

    Returns
    -------
    ndarray, shape (n, m)
        The normalised observations.
    """
    n, m = x.shape
    y = np.empty((n, m))
    for r in range(n):
        for j in range(m):
            v = (x[r, j] - mean[j]) / math.sqrt(var[j] + eps)
            y[r, j] = min(max(v, -clip), clip)
    return y


@njit(cache=True)
def _post(a, low, high, mode):
    n, m = a.shape
    y = np.empty((n, m))
    for r in range(n):
        for j in range(m):
            v = a[r, j]
            if mode == 0:    # unscale from [-1, 1] (SB3's BasePolicy.unscale_action)
                v = low[j] + 0.5 * (v + 1.0) * (high[j] - low[j])
            elif mode == 1:  # clip to the box
                v = min(max(v, low[j]), high[j])
            y[r, j] = v
    return y


@dataclass
class Layer:
    """One dense layer: ``act(x @ weight.T + bias)`` (float64 copies of the saved weights)."""

    weight: np.ndarray
    bias: np.ndarray
    activation: str = "identity"
    alpha: float = 0.0


@dataclass
class Float64Policy:
    """The deterministic action of an SB3 actor in float64 (module docstring).

    Attributes
    ----------
    layers : list of Layer
        The dense layers in order.
    post : str
        ``"unscale"`` (tanh-squashed SAC/TD3), ``"clip"`` (PPO) or ``"none"``; another
        raises ``ValueError``.
    low : ndarray
        Action lower bound.
    high : ndarray
        Action upper bound.
    asinh_scale : ndarray or None
        The features extractor's scales (AsinhObs), or None (FlattenExtractor).
    """

    layers: list[Layer]
    post: str
    low: np.ndarray
    high: np.ndarray
    asinh_scale: np.ndarray | None = None
    _codes: list[tuple[int, float]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        """Check ``post`` and make the arrays contiguous float64."""
        if self.post not in POSTS:
            raise ValueError(f"post must be one of {POSTS}, got {self.post!r}")
        self._codes = [(ACTIVATIONS[la.activation], float(la.alpha)) for la in self.layers]
        self.low = np.ascontiguousarray(self.low, dtype=np.float64)
        self.high = np.ascontiguousarray(self.high, dtype=np.float64)
        for la in self.layers:
            la.weight = np.ascontiguousarray(la.weight, dtype=np.float64)
            la.bias = np.ascontiguousarray(la.bias, dtype=np.float64)
        if self.asinh_scale is not None:
            self.asinh_scale = np.ascontiguousarray(self.asinh_scale, dtype=np.float64)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Return the actions for observations ``(n, obs_dim)`` (or one ``(obs_dim,)``), float64."""
        x = np.ascontiguousarray(obs, dtype=np.float64)
        single = x.ndim == 1
        if single:
            x = x[None, :]
        if self.asinh_scale is not None:
            x = asinh_map(x, self.asinh_scale)
        for la, (code, alpha) in zip(self.layers, self._codes, strict=True):
            x = dense(x, la.weight, la.bias, code, alpha)
        x = _post(x, self.low, self.high, POSTS.index(self.post))
        return x[0] if single else x


def _activation_name(module) -> tuple[str, float] | None:
    import torch.nn as nn

    if isinstance(module, nn.ReLU):
        return "relu", 0.0
    if isinstance(module, nn.Tanh):
        return "tanh", 0.0
    if isinstance(module, nn.ELU):
        return "elu", float(module.alpha)
    if isinstance(module, nn.LeakyReLU):
        return "leaky_relu", float(module.negative_slope)
    if isinstance(module, nn.GELU) and module.approximate == "none":
        return "gelu", 0.0
    return None


def _layers(modules, where: str) -> list[Layer]:
    import torch.nn as nn

    layers: list[Layer] = []
    for m in modules:
        if isinstance(m, nn.Linear):
            b = m.bias.detach().cpu().numpy() if m.bias is not None else \
                np.zeros(m.out_features)
            layers.append(Layer(m.weight.detach().cpu().numpy().astype(np.float64),
                                np.asarray(b, dtype=np.float64)))
            continue
        if isinstance(m, nn.Identity):
            continue
        act = _activation_name(m)
        if act is None or not layers or layers[-1].activation != "identity":
            raise ValueError(f"float64 evaluation cannot reproduce {type(m).__name__} in "
                             f"{where}; use precision='torch'")
        layers[-1].activation, layers[-1].alpha = act
    if not layers:
        raise ValueError(f"{where} has no linear layer")
    return layers


def _features_scale(fe) -> np.ndarray | None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    from agents.rl.features import AsinhObs

    if isinstance(fe, AsinhObs):
        return np.asarray(fe.scale_list, dtype=np.float64)
    if isinstance(fe, FlattenExtractor):
        return None
    raise ValueError(f"float64 evaluation knows the FlattenExtractor and AsinhObs features, not "
                     f"{type(fe).__name__}; use precision='torch'")


def from_sb3_policy(policy) -> Float64Policy:
    """Build the float64 twin of an SB3 ``SACPolicy``, ``TD3Policy`` or ``ActorCriticPolicy``.

    Parameters
    ----------
    policy : stable_baselines3.common.policies.BasePolicy
        The SB3 policy.

    Returns
    -------
    Float64Policy
        Its deterministic action in float64, from float64 copies of its weights.

    Raises
    ------
    ValueError
        For another policy class, a non-Box action space, a stochastic-only
        distribution or layers the kernel does not know.
    """
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    if not isinstance(policy.action_space, spaces.Box):
        raise ValueError("float64 evaluation needs a Box action space")
    low, high = policy.action_space.low, policy.action_space.high
    if isinstance(policy, SACPolicy):
        actor = policy.actor
        layers = _layers(list(actor.latent_pi) + [actor.mu], "the SAC actor")
        if layers[-1].activation != "identity":
            raise ValueError("unexpected activation after the SAC actor's mu layer")
        layers[-1].activation = "tanh"  # the squashed Gaussian's mode
        return Float64Policy(layers, "unscale", low, high,
                             _features_scale(actor.features_extractor))
    if isinstance(policy, TD3Policy):
        td3_actor = policy.actor
        layers = _layers(list(td3_actor.mu), "the TD3 actor")
        if layers[-1].activation != "tanh":
            raise ValueError("the TD3 actor does not end in Tanh")
        return Float64Policy(layers, "unscale", low, high,
                             _features_scale(td3_actor.features_extractor))
    if isinstance(policy, ActorCriticPolicy):
        if not isinstance(policy.action_dist, DiagGaussianDistribution) or policy.squash_output:
            raise ValueError(f"float64 evaluation supports PPO with a diagonal Gaussian, not "
                             f"{type(policy.action_dist).__name__}; use precision='torch'")
        layers = _layers(list(policy.mlp_extractor.policy_net) + [policy.action_net],
                         "the PPO policy network")
        return Float64Policy(layers, "clip", low, high,
                             _features_scale(policy.pi_features_extractor))
    raise ValueError(f"float64 evaluation knows SAC, TD3 and PPO policies, not "
                     f"{type(policy).__name__}; use precision='torch'")
