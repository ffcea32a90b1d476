"""Compiled numeric kernels (numba): the elementwise arithmetic under every update (the rational tanh, softplus, the
fixed-order sums, Adam, SGD, Polyak averaging), a network's *table*, acting, and noise-free rollouts on the paper's car.

Only arithmetic lives here.  The algorithms' logic (noise, replay rule, accounting, records) stays in their
families (:mod:`acvsdps.algos`) and is shared by every engine.  The building blocks of an update on a network's
tapes (forward and backward passes, batch normalization, the critic's and the actor's steps) are in
:mod:`acvsdps.numerics.blocks`; an algorithm's update composes them (DDPG's: :mod:`acvsdps.algos.ddpg.kernels`).

Conventions
-----------
* One learner (a seed, or a CMA-ES candidate) is one row of a flat float32 parameter array, in the *internal*
  layout of :func:`acvsdps.numerics.nets.views` (weights ``[fan_in, fan_out]`` row-major, one block after
  another), which a network's table (:func:`table`) describes: the actor ``W1, b1, W2, b2, ...``; the paper's
  critic ``W1, b1, W2, Wa, b2, W3, b3`` (the action's weights ``Wa`` after those of the layer it joins).
* Gradient sums over a minibatch go through :func:`dot` / :func:`rowsum` (except an action's weights', summed
  sample after sample): eight fixed partial sums combined in a fixed order, vectorisable without ``fastmath``
  and with a result that does not depend on the CPU's vector width (no reassociation is left to the compiler,
  and no FMA contraction).
* Each learner is computed on its own with the same code, so a seed's numbers never depend on which seeds run
  beside it (the contract ``tests/test_contract.py`` checks bit for bit).
* ``tanh`` is a float32 rational approximation (:func:`tanh32`, Eigen's, max error 2e-7 against the exact
  value), used everywhere in this engine (update, acting, rollouts) so the policy that is trained is the policy
  that is evaluated.

``cache=True`` keeps the compiled code on disk (``__pycache__`` beside this file, or ``NUMBA_CACHE_DIR``), so only
the first run on a machine pays the compilation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from acvsdps.core import controller as C
from acvsdps.envs import constants as E
from acvsdps.envs.dynamics import mc_dynamics

F32 = np.float32
RELU, SOFTPLUS, TANH, LINEAR = 0, 1, 2, 3  # activation codes (a layer's, in a network's table: acvsdps.numerics.blocks)

ONE = F32(1.0)
ZERO = F32(0.0)

# Eigen's generic_fast_tanh_float: tanh(x) = x P(x^2) / Q(x^2) on [-c, c], +-1 (to float32) beyond
# (the constants are defined once, in acvsdps.core.controller, whose NumPy tanh32 the linear and DMP controllers use)
_T_CLAMP = F32(C.TANH32_CLAMP)
_T_TINY = F32(C.TANH32_TINY)
_A13, _A11, _A9, _A7, _A5, _A3, _A1 = (F32(k) for k in C.TANH32_P)
_B6, _B4, _B2, _B0 = (F32(k) for k in C.TANH32_Q)


@njit(cache=True, inline="always", error_model="numpy")
def tanh32(a):
    """float32 tanh by a rational approximation (branch-free, so loops over samples vectorise)."""
    x = min(max(a, -_T_CLAMP), _T_CLAMP)
    x2 = x * x
    p = x2 * _A13 + _A11
    p = p * x2 + _A9
    p = p * x2 + _A7
    p = p * x2 + _A5
    p = p * x2 + _A3
    p = p * x2 + _A1
    p = x * p
    q = x2 * _B6 + _B4
    q = q * x2 + _B2
    q = q * x2 + _B0
    return x if abs(a) < _T_TINY else p / q


@njit(cache=True, error_model="numpy")
def tanh32_array(x):
    """:func:`tanh32` elementwise over a float32 array (for tests and analysis)."""
    out = np.empty_like(x)
    flat_in, flat_out = x.ravel(), out.ravel()
    for i in range(flat_in.size):
        flat_out[i] = tanh32(flat_in[i])
    return out


@njit(cache=True, inline="always", error_model="numpy")
def softplus(z):
    # log(1 + e^z), linear above 20 (as torch's softplus)
    return z if z > F32(20.0) else F32(math.log1p(math.exp(min(z, F32(20.0)))))


@njit(cache=True, inline="always", error_model="numpy")
def sigmoid(z):
    return ONE / (ONE + F32(math.exp(-z)))


@njit(cache=True, inline="always", error_model="numpy")
def dot(X, i, Y, j, N):
    """sum_n X[i, n] Y[j, n] as eight fixed partial sums, combined in a fixed order."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = ZERO
    n8 = N - N % 8
    for n in range(0, n8, 8):
        s0 += X[i, n] * Y[j, n]
        s1 += X[i, n + 1] * Y[j, n + 1]
        s2 += X[i, n + 2] * Y[j, n + 2]
        s3 += X[i, n + 3] * Y[j, n + 3]
        s4 += X[i, n + 4] * Y[j, n + 4]
        s5 += X[i, n + 5] * Y[j, n + 5]
        s6 += X[i, n + 6] * Y[j, n + 6]
        s7 += X[i, n + 7] * Y[j, n + 7]
    t = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))
    for n in range(n8, N):
        t += X[i, n] * Y[j, n]
    return t


@njit(cache=True, inline="always", error_model="numpy")
def rowsum(X, i, N):
    """sum_n X[i, n], same fixed order as :func:`dot`."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = ZERO
    n8 = N - N % 8
    for n in range(0, n8, 8):
        s0 += X[i, n]
        s1 += X[i, n + 1]
        s2 += X[i, n + 2]
        s3 += X[i, n + 3]
        s4 += X[i, n + 4]
        s5 += X[i, n + 5]
        s6 += X[i, n + 6]
        s7 += X[i, n + 7]
    t = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))
    for n in range(n8, N):
        t += X[i, n]
    return t


@njit(cache=True, inline="always", error_model="numpy")
def adam(theta, g, m, v, lr_t, b1c, b2, b2c, bc2_sqrt, eps):
    """torch.optim.Adam (single tensor, non-amsgrad), elementwise in float32:
    m <- m + (1 - b1) (g - m);  v <- b2 v + (1 - b2) g^2;  theta <- theta - lr_t m / (sqrt(v) / sqrt(bc2) + eps)."""
    for p in range(theta.shape[0]):
        gp = g[p]
        mp = m[p] + b1c * (gp - m[p])
        vp = v[p] * b2 + b2c * gp * gp
        m[p] = mp
        v[p] = vp
        theta[p] = theta[p] - lr_t * (mp / (F32(math.sqrt(vp)) / bc2_sqrt + eps))


@njit(cache=True, inline="always", error_model="numpy")
def sgd(theta, g, lr):
    """torch.optim.SGD without momentum, dampening, weight decay or Nesterov, elementwise in float32:
    theta <- theta - lr g  (``lr`` a float32)."""
    for p in range(theta.shape[0]):
        theta[p] = theta[p] - lr * g[p]


@njit(cache=True, inline="always", error_model="numpy")
def polyak(target, theta, tau):
    """theta' <- theta' + tau (theta - theta')   (torch's lerp with weight tau < 0.5)."""
    for p in range(target.shape[0]):
        target[p] = target[p] + tau * (theta[p] - target[p])


# -- a network's table ---------------------------------------------------------------------------------
#: The columns of a network's table (:func:`table`), one row per affine layer: its fan-in (the main input's
#: width) and fan-out; the offsets of its weights ``W [fan_in, fan_out]`` (row-major) and bias in the flat
#: vector; its activation (:data:`ACT_CODES`); the first row of its units in the tapes (the rows before the first
#: layer's are the input's); the offset of the action's weights ``Wa [act_dim, fan_out]`` joining the layer (a
#: critic), or -1; whether batch normalization precedes its nonlinearity (DDPG's ``batch_norm``).
T_IN, T_OUT, T_W, T_B, T_ACT, T_ROW, T_WA, T_BN = range(8)
ACT_CODES = {"relu": RELU, "softplus": SOFTPLUS, "tanh": TANH, "linear": LINEAR}


def table(n_in: int, widths, acts, action_dim: int = 0, action_layer: int = -1, normalised: int = 0) -> np.ndarray:
    """The table of a network ``n_in -> widths[0] -> ... -> widths[-1]`` (the last is the output layer), its layers'
    activations ``acts`` (names of :data:`ACT_CODES`), an action of ``action_dim`` joining layer ``action_layer``
    (a critic; -1: none; 0: at the input, ``Q(concat(s, a))``), and its first ``normalised`` layers normalised
    (their pre-activations), with the input, when ``normalised > 0``.  The flat layout puts, layer after layer,
    ``W``, then ``Wa`` (when the action joins the layer), then ``b``."""
    widths, acts = [int(w) for w in widths], [ACT_CODES[a] for a in acts]
    if len(widths) != len(acts) or not widths:
        raise ValueError(f"{len(widths)} layers with {len(acts)} activations")
    if action_layer >= len(widths) - 1:
        raise ValueError(f"the action joins layer {action_layer}: a hidden layer (0..{len(widths) - 2}) of a critic")
    out = np.zeros((len(widths), 8), np.int64)
    p, row, fan_in = 0, int(n_in), int(n_in)
    for l, (w, a) in enumerate(zip(widths, acts)):
        out[l, T_IN], out[l, T_OUT], out[l, T_ACT], out[l, T_ROW], out[l, T_W] = fan_in, w, a, row, p
        p += fan_in * w
        out[l, T_WA] = -1
        if l == action_layer:
            out[l, T_WA] = p
            p += int(action_dim) * w
        out[l, T_B] = p
        p += w
        out[l, T_BN] = int(l < normalised)
        row += w
        fan_in = w
    return out


def table_params(t: np.ndarray) -> int:
    """The flat vector's length of the network of table ``t``."""
    return int(t[-1, T_B] + t[-1, T_OUT])


def table_rows(t: np.ndarray) -> int:
    """The rows of the network's tapes (its input's, then every layer's units)."""
    return int(t[-1, T_ROW] + t[-1, T_OUT])


def table_units(t: np.ndarray) -> int:
    """The normalised units of the network (its input and its normalised layers; 0 without batch normalization):
    its ``bn [2U]`` (``[gamma | beta]``) and ``st [2U]`` (``[mean | var]``)."""
    k = int(t[:, T_BN].sum())
    return 0 if k == 0 else int(t[k - 1, T_ROW] + t[k - 1, T_OUT])


@njit(cache=True, inline="always", error_model="numpy")
def act_value(z, kind):
    """``act(z)`` of one value (:data:`ACT_CODES`)."""
    if kind == RELU:
        return z if z > ZERO else ZERO
    if kind == SOFTPLUS:
        return softplus(z)
    if kind == TANH:
        return tanh32(z)
    return z


@njit(cache=True, inline="always", error_model="numpy")
def act_span(v, r, n, kind):
    """``v[r:r+n] = act(v[r:r+n])`` in place (unsigned offsets), the activation chosen once for the span."""
    if kind == RELU:
        for k in range(n):
            z = v[r + k]
            v[r + k] = z if z > ZERO else ZERO
    elif kind == SOFTPLUS:
        for k in range(n):
            v[r + k] = softplus(v[r + k])
    elif kind == TANH:
        for k in range(n):
            v[r + k] = tanh32(v[r + k])


@njit(cache=True, inline="always", error_model="numpy")
def policy_row(th, x, T, buf, y):
    """The noise-free action ``y [da]`` of one actor (table ``T``) for one observation ``x [ds]`` (float32
    arithmetic); ``buf [R]`` holds each layer's activations at its rows (:func:`table_rows`).

    Each output sums its inputs in order from its bias.  A layer of one output is a dot over its inputs; the others add
    one input at a time to all their outputs (outputs innermost, so it vectorises): the same sums either way.  The
    offsets are unsigned: numba tests a signed index for a negative value (and adds the length), and those tests
    kept the loops from vectorising (the 20x10 rollout 2.1x slower); 1-d views avoid them too, but each view counts
    a reference (the 5x5 rollout 1.6x slower than unsigned offsets)."""
    nl = T.shape[0]
    u = np.uint64
    for l in range(nl):
        n_in, n_out, ow, ob, r = u(T[l, T_IN]), u(T[l, T_OUT]), u(T[l, T_W]), u(T[l, T_B]), u(T[l, T_ROW])
        kind = T[l, T_ACT]
        hr = u(T[l - 1, T_ROW]) if l > 0 else u(0)
        first = l == 0
        if n_out == 1:
            z = th[ob]
            for i in range(n_in):
                z += th[ow + i] * (x[i] if first else buf[hr + i])
            buf[r] = act_value(z, kind)
        else:
            for k in range(n_out):
                buf[r + k] = th[ob + k]
            for i in range(n_in):
                hi = x[i] if first else buf[hr + i]
                row = ow + i * n_out
                for k in range(n_out):
                    buf[r + k] += th[row + k] * hi
            act_span(buf, r, n_out, kind)
    ro = T[nl - 1, T_ROW]
    for j in range(y.shape[0]):
        y[j] = buf[ro + j]


@njit(cache=True, error_model="numpy")
def policy_actions(theta, obs, T):
    """Noise-free actions ``[n, da]`` (float64) of ``n`` actors (rows of ``theta``, table ``T``) for observations ``[n, ds]``."""
    n, ds = obs.shape
    da = T[T.shape[0] - 1, T_OUT]
    out = np.empty((n, da))
    buf = np.empty(T[T.shape[0] - 1, T_ROW] + da, F32)
    x = np.empty(ds, F32)
    y = np.empty(da, F32)
    for r in range(n):
        for i in range(ds):
            x[i] = F32(obs[r, i])
        policy_row(theta[r], x, T, buf, y)
        for j in range(da):
            out[r, j] = y[j]
    return out


@njit(cache=True, error_model="numpy")
def mc_rollout(theta, p0, T, gamma, max_steps, saturation, obs_sum, obs_sq):
    """One noise-free episode per actor (table ``T``) on the paper's car from position ``p0[r]`` (v = 0), to its end.

    Exactly :func:`acvsdps.numerics.rollout.rollout` with :func:`policy_actions` on :class:`acvsdps.envs.mountaincar.MountainCar`
    (tested bit for bit), without a Python iteration per step.  Returns ``length, episode_return,
    discounted_return, reached_goal, abs_action_sum, saturated_count``.

    ``obs_sum``, ``obs_sq``: ``[n, 2]`` float64 zeros to receive, row by row, the sums of the observations
    the actor acted on (``length`` of them, the float64 observation before its float32 cast) and of their
    squares, added step after step; ``[0, 2]`` arrays: not asked (the other outputs are the same either way).
    """
    stats = obs_sum.shape[0] > 0
    n = theta.shape[0]
    length = np.zeros(n, np.int64)
    ret = np.zeros(n)
    disc = np.zeros(n)
    goal = np.zeros(n, np.bool_)
    abs_sum = np.zeros(n)
    sat = np.zeros(n, np.int64)
    buf = np.empty(T[T.shape[0] - 1, T_ROW] + 1, F32)
    x = np.empty(2, F32)
    y = np.empty(1, F32)
    for r in range(n):
        p, v, discount = p0[r], 0.0, 1.0
        th = theta[r]
        for t in range(max_steps):
            o0, o1 = p + E.PAPER_OBS_SHIFT, v * E.PAPER_OBS_VSCALE  # the observation (float64), as paper_observation
            if stats:
                obs_sum[r, 0] += o0
                obs_sum[r, 1] += o1
                obs_sq[r, 0] += o0 * o0
                obs_sq[r, 1] += o1 * o1
            x[0], x[1] = F32(o0), F32(o1)
            policy_row(th, x, T, buf, y)
            mu = np.float64(y[0])
            p, v, g = mc_dynamics(p, v, mu)
            rew = E.GOAL_REWARD * g - E.ACTION_COST * (mu * mu)
            ret[r] += rew
            disc[r] += discount * rew
            discount *= gamma
            abs_sum[r] += abs(mu)
            sat[r] += abs(mu) >= saturation
            if g or t + 1 >= max_steps:
                length[r] = t + 1
                goal[r] = g
                break
    return length, ret, disc, goal, abs_sum, sat


@njit(cache=True, error_model="numpy")
def fold_bn_actor(theta, bn, st, out, T, eps):
    """The controllers ``out [L, P]`` (float32, internal layout) that act as the actors ``theta`` (table ``T``) with
    batch normalization in inference mode: each normalised unit is then the affine map ``y = k x + c`` (``k = gamma
    / sqrt(var + eps)``, ``c = beta - mean k``, the running statistics), folded into the layer it follows
    (torch.nn.utils.fusion's ``fuse_linear_bn_eval``), and the input's map into the first layer::

        W1'[i, j] = k1_j W1[i, j] k0_i    b1'_j = k1_j (b1_j + sum_i W1[i, j] c0_i) + c1_j
        Wl'[j, m] = Wl[j, m] kl_m         bl'_m = kl_m bl_m + cl_m         (a later normalised layer)

    and the layers that are not normalised copied; computed in float64 (the sum over ``i`` in order), rounded
    once to float32."""
    ds = T[0, T_IN]
    U = bn.shape[1] // 2
    k = np.empty(U)
    c = np.empty(U)
    for r in range(theta.shape[0]):
        th, b, s, o = theta[r], bn[r], st[r], out[r]
        for u in range(U):
            k[u] = np.float64(b[u]) / math.sqrt(np.float64(s[U + u]) + eps)
            c[u] = np.float64(b[U + u]) - np.float64(s[u]) * k[u]
        for l in range(T.shape[0]):
            n_in, n_out, ow, ob, row = T[l, T_IN], T[l, T_OUT], T[l, T_W], T[l, T_B], T[l, T_ROW]
            if not T[l, T_BN]:
                for p in range(ow, ob + n_out):
                    o[p] = th[p]
            elif l == 0:
                for j in range(n_out):
                    kj = k[row + j]
                    acc = np.float64(th[ob + j])
                    for i in range(ds):
                        w = np.float64(th[ow + i * n_out + j])
                        o[ow + i * n_out + j] = F32(kj * (w * k[i]))
                        acc += w * c[i]
                    o[ob + j] = F32(kj * acc + c[row + j])
            else:
                for j in range(n_in):
                    for m in range(n_out):
                        o[ow + j * n_out + m] = F32(k[row + m] * np.float64(th[ow + j * n_out + m]))
                for m in range(n_out):
                    o[ob + m] = F32(k[row + m] * np.float64(th[ob + m]) + c[row + m])


def warm_up() -> None:
    """Compile (or load from the on-disk cache) acting and the paper's car's rollouts once, on tiny inputs (every
    registered algorithm's own kernels: :func:`acvsdps.algos.warm_up`)."""
    T = table(2, (5, 5, 1), ("relu", "tanh", "tanh"))
    a = np.zeros((1, 51), np.float32)
    policy_actions(a, np.zeros((1, 2)), T)
    mc_rollout(a, np.full(1, -0.5), T, 0.99, 2, 0.99, np.zeros((0, 2)), np.zeros((0, 2)))
