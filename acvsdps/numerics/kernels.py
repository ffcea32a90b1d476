"""Compiled numeric kernels (numba): the building blocks of an update, acting, and noise-free rollouts on
the paper's car.

Only arithmetic lives here.  The algorithms' logic (noise, replay rule, accounting, records) stays in
their families (:mod:`acvsdps.algos`) and is shared by every engine.  The building blocks are public, so
that an algorithm's update composes them without copying them (DDPG's: :mod:`acvsdps.algos.ddpg.kernels`):

- :func:`dense` (``Z = W^T X + b``), :func:`back_dense` (``DX = W DZ``), :func:`grad_dense` (``dW``, ``db``
  by the fixed-order sums :func:`dot` and :func:`rowsum`);
- :func:`act_rows` / :func:`back_act_rows` (relu or softplus and their derivatives), :func:`tanh_rows`,
  :func:`tanh32` (the rational tanh), :func:`softplus`, :func:`sigmoid`;
- :func:`actor_forward` (the controller, keeping what the backward pass needs), :func:`critic_hidden`
  and :func:`critic_out` (the critic, the action joining its second layer);
- :func:`adam` (torch.optim.Adam's arithmetic, elementwise), :func:`sgd` (torch.optim.SGD's, no momentum) and
  :func:`polyak` (soft target update);
- batch normalization (DDPG's ``batch_norm``): :func:`bn_train`, :func:`bn_eval`, :func:`bn_back`, the
  normalised networks :func:`actor_forward_bn` and :func:`critic_hidden_bn`, and :func:`fold_bn_actor` (an actor
  in inference mode as a plain controller).

The torch engine's counterparts are :mod:`acvsdps.numerics.nets` (``contract``, ``affine``, ``fixed_sum``, the
activations) and :mod:`acvsdps.numerics.engines` (``TorchAdam``, ``TorchSGD``, ``polyak_``, ``sample_sum``, ``d_relu``).

Conventions
-----------
* One learner (a seed, or a CMA-ES candidate) is one row of a flat float32 parameter array, in the
  *internal* layout of :func:`acvsdps.numerics.nets.views` (weights ``[fan_in, fan_out]`` row-major, one block
  after another): actor ``W1, b1, W2, b2, W3, b3``; critic ``W1, b1, W2, Wa, b2, W3, b3``.
* Activations are held ``[features, samples]``: samples innermost, so elementwise loops over the
  minibatch vectorise.  Gradient sums over the minibatch go through :func:`dot` / :func:`rowsum`
  (except ``dWa``, summed sample after sample), eight fixed partial sums
  combined in a fixed order: vectorisable without ``fastmath`` and with a result that does not depend
  on the CPU's vector width (no reassociation is left to the compiler, and no FMA contraction).
* Each learner is computed on its own with the same code, so a seed's numbers never depend on which
  seeds run beside it (the contract ``tests/test_contract.py`` checks bit for bit).
* ``tanh`` is a float32 rational approximation (:func:`tanh32`, Eigen's, max error 2e-7 against the
  exact value), used everywhere in this engine (update, acting, rollouts) so the policy that is
  trained is the policy that is evaluated.

``cache=True`` keeps the compiled code on disk (``__pycache__`` beside this file, or
``NUMBA_CACHE_DIR``), so only the first run on a machine pays the compilation (about a minute).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from acvsdps.core import controller as C
from acvsdps.envs import constants as E
from acvsdps.envs.dynamics import mc_dynamics

F32 = np.float32
RELU, SOFTPLUS = 0, 1  # hidden-layer-1 activation codes
OUT_TANH, OUT_LINEAR = 0, 1  # actor output codes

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
def dense(theta, ow, ob, X, n_in, n_out, Z, N):
    """Z[j, n] = b[j] + sum_i W[i, j] X[i, n]   (W at ``ow``, [n_in, n_out] row-major; b at ``ob``)."""
    for j in range(n_out):
        b = theta[ob + j]
        for n in range(N):
            Z[j, n] = b
        for i in range(n_in):
            w = theta[ow + i * n_out + j]
            for n in range(N):
                Z[j, n] += w * X[i, n]


@njit(cache=True, inline="always", error_model="numpy")
def act_rows(Z, H, rows, N, kind):
    """H = act1(Z) on the first ``rows`` rows (relu or softplus)."""
    if kind == RELU:
        for j in range(rows):
            for n in range(N):
                z = Z[j, n]
                H[j, n] = z if z > ZERO else ZERO
    else:
        for j in range(rows):
            for n in range(N):
                H[j, n] = softplus(Z[j, n])


@njit(cache=True, inline="always", error_model="numpy")
def tanh_rows(Z, H, rows, N):
    for j in range(rows):
        for n in range(N):
            H[j, n] = tanh32(Z[j, n])


@njit(cache=True, inline="always", error_model="numpy")
def back_act_rows(DH, Z, rows, N, kind):
    """DH *= act1'(Z) in place (relu: [z > 0]; softplus: sigmoid(z))."""
    if kind == RELU:
        for j in range(rows):
            for n in range(N):
                if not Z[j, n] > ZERO:
                    DH[j, n] = ZERO
    else:
        for j in range(rows):
            for n in range(N):
                DH[j, n] = DH[j, n] * sigmoid(Z[j, n])


@njit(cache=True, inline="always", error_model="numpy")
def back_dense(theta, ow, DZ, n_in, n_out, DX, N):
    """DX[i, n] = sum_j W[i, j] DZ[j, n]."""
    for i in range(n_in):
        for n in range(N):
            DX[i, n] = ZERO
        for j in range(n_out):
            w = theta[ow + i * n_out + j]
            for n in range(N):
                DX[i, n] += w * DZ[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def grad_dense(g, ow, ob, X, DZ, n_in, n_out, N):
    """dW[i, j] = sum_n X[i, n] DZ[j, n];  db[j] = sum_n DZ[j, n]."""
    for i in range(n_in):
        for j in range(n_out):
            g[ow + i * n_out + j] = dot(X, i, DZ, j, N)
    for j in range(n_out):
        g[ob + j] = rowsum(DZ, j, N)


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


@njit(cache=True, inline="always", error_model="numpy")
def actor_forward(th, S, X1, G1, X2, G2, X3, A, h1, h2, N, act_kind, out_kind, ds, da):
    """Actor on states S [ds, N] -> actions A [da, N]: pre-activations and activations kept for the backward pass."""
    oW1 = 0
    ob1 = ds * h1
    oW2 = ob1 + h1
    ob2 = oW2 + h1 * h2
    oW3 = ob2 + h2
    ob3 = oW3 + h2 * da
    dense(th, oW1, ob1, S, ds, h1, X1, N)
    act_rows(X1, G1, h1, N, act_kind)
    dense(th, oW2, ob2, G1, h1, h2, X2, N)
    tanh_rows(X2, G2, h2, N)
    dense(th, oW3, ob3, G2, h2, da, X3, N)
    for j in range(da):
        for n in range(N):
            A[j, n] = tanh32(X3[j, n]) if out_kind == OUT_TANH else X3[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def critic_hidden(th, S, Avec, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da):
    """Critic up to its second hidden layer: H2 = tanh(W2^T act1(W1^T s + b1) + Wa^T a + b2); S [ds, N], Avec [da, N]."""
    oW1 = 0
    ob1 = ds * c1
    oW2 = ob1 + c1
    oWa = oW2 + c1 * c2
    dense(th, oW1, ob1, S, ds, c1, Z1, N)
    act_rows(Z1, H1, c1, N, act_kind)
    dense(th, oW2, oWa + da * c2, H1, c1, c2, Z2, N)
    for j in range(da):  # the action joins layer 2, one action dimension after another
        for k in range(c2):
            wa = th[oWa + j * c2 + k]
            for n in range(N):
                Z2[k, n] += wa * Avec[j, n]
    tanh_rows(Z2, H2, c2, N)


@njit(cache=True, inline="always", error_model="numpy")
def critic_out(th, H2, Q, c1, c2, N, ds, da):
    oW3 = ds * c1 + c1 + c1 * c2 + da * c2 + c2
    ob3 = oW3 + c2
    b = th[ob3]
    for n in range(N):
        Q[n] = b
    for k in range(c2):
        w = th[oW3 + k]
        for n in range(N):
            Q[n] += w * H2[k, n]


# -- batch normalization (Ioffe & Szegedy 2015; DDPG's ``batch_norm``, Lillicrap et al. 2016) ------------------
# A normalised layer's units are numbered within its network: unit ``u`` has gamma ``bn[u]`` and beta ``bn[U + u]``
# (``bn [2U]``, the network's trainable normalisation parameters, ``U`` units in all), running mean ``st[u]`` and
# running variance ``st[U + u]`` (``st [2U]``); a layer of ``rows`` units starts at unit ``u0``.  Its rows of
# ``X`` are the layer's pre-normalisation values ``[rows, N]``, ``Y`` its output.  torch.nn.BatchNorm1d's arithmetic.
@njit(cache=True, inline="always", error_model="numpy")
def bn_train(X, Y, XH, INV, rows, N, bn, st, u0, U, eps, momentum):
    """Training mode: ``Y = gamma (X - mean_N X) / sqrt(var_N X + eps) + beta`` with the minibatch's mean and
    biased variance (both by the fixed-order sums); keeps ``XH`` (the normalised values) and ``INV[u0 + j] =
    1 / sqrt(var + eps)`` for :func:`bn_back`, and moves the running statistics ``r <- (1 - m) r + m x``
    towards the minibatch's mean and its unbiased variance (``sum (x - mean)^2 / (N - 1)``).  ``eps``,
    ``momentum`` float32; ``N >= 2``."""
    fN, fN1 = F32(N), F32(N - 1)
    keep = ONE - momentum
    for j in range(rows):
        u = u0 + j
        mean = rowsum(X, j, N) / fN
        for n in range(N):
            XH[j, n] = X[j, n] - mean
        ss = dot(XH, j, XH, j, N)
        inv = ONE / F32(math.sqrt(ss / fN + eps))
        g, b = bn[u], bn[U + u]
        for n in range(N):
            xh = XH[j, n] * inv
            XH[j, n] = xh
            Y[j, n] = g * xh + b
        INV[u] = inv
        st[u] = keep * st[u] + momentum * mean
        st[U + u] = keep * st[U + u] + momentum * (ss / fN1)


@njit(cache=True, inline="always", error_model="numpy")
def bn_eval(X, Y, rows, N, bn, st, u0, U, eps):
    """Inference mode, the running statistics: ``Y = X k + (beta - mean k)``, ``k = gamma / sqrt(var + eps)``
    (an affine map per unit: torch's CPU ``batch_norm`` in eval mode computes it so)."""
    for j in range(rows):
        u = u0 + j
        k = bn[u] * (ONE / F32(math.sqrt(st[U + u] + eps)))
        c = bn[U + u] - st[u] * k
        for n in range(N):
            Y[j, n] = X[j, n] * k + c


@njit(cache=True, inline="always", error_model="numpy")
def bn_back(DY, XH, INV, rows, N, bn, gb, u0, U, DX, need_dx):
    """Backward of :func:`bn_train`: ``dgamma = sum_n DY XH``, ``dbeta = sum_n DY`` into ``gb`` (``bn``'s layout),
    and, when ``need_dx``, ``DX = gamma INV ((DY - dbeta / N) - XH dgamma / N)`` (may be ``DY`` itself)."""
    fN = F32(N)
    for j in range(rows):
        u = u0 + j
        db = rowsum(DY, j, N)
        dg = dot(DY, j, XH, j, N)
        gb[u] = dg
        gb[U + u] = db
        if need_dx:
            k = bn[u] * INV[u]
            mb, mg = db / fN, dg / fN
            for n in range(N):
                DX[j, n] = k * ((DY[j, n] - mb) - XH[j, n] * mg)


@njit(cache=True, inline="always", error_model="numpy")
def bn_layer(X, Y, XH, INV, rows, N, bn, st, u0, U, eps, momentum, train):
    """:func:`bn_train` (``train``) or :func:`bn_eval`."""
    if train:
        bn_train(X, Y, XH, INV, rows, N, bn, st, u0, U, eps, momentum)
    else:
        bn_eval(X, Y, rows, N, bn, st, u0, U, eps)


@njit(cache=True, inline="always", error_model="numpy")
def actor_forward_bn(th, bn, st, S, U0, XH0, X1, XH1, Y1, G1, X2, XH2, Y2, G2, X3, A, INV, h1, h2, N, act_kind, out_kind, ds, da,
                     train, eps, momentum):  # fmt: skip
    """:func:`actor_forward` with batch normalization (rllab's ``DeterministicMLPPolicy(bn=True)``): on the state
    input, and after each hidden layer's affine map before its nonlinearity (units ``0..ds``, ``ds..ds+h1``,
    ``ds+h1..ds+h1+h2`` of ``bn`` and ``st``); the output layer is not normalised.  The normalised layers' biases
    ``b1``, ``b2`` are held at zero (beta replaces them).  ``train``: the minibatch's statistics (``XH*``,
    ``INV`` kept, the running statistics moved); else the running ones."""
    U = ds + h1 + h2
    ob1 = ds * h1
    oW2 = ob1 + h1
    ob2 = oW2 + h1 * h2
    oW3 = ob2 + h2
    ob3 = oW3 + h2 * da
    bn_layer(S, U0, XH0, INV, ds, N, bn, st, 0, U, eps, momentum, train)
    dense(th, 0, ob1, U0, ds, h1, X1, N)
    bn_layer(X1, Y1, XH1, INV, h1, N, bn, st, ds, U, eps, momentum, train)
    act_rows(Y1, G1, h1, N, act_kind)
    dense(th, oW2, ob2, G1, h1, h2, X2, N)
    bn_layer(X2, Y2, XH2, INV, h2, N, bn, st, ds + h1, U, eps, momentum, train)
    tanh_rows(Y2, G2, h2, N)
    dense(th, oW3, ob3, G2, h2, da, X3, N)
    for j in range(da):
        for n in range(N):
            A[j, n] = tanh32(X3[j, n]) if out_kind == OUT_TANH else X3[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def critic_hidden_bn(th, bn, st, S, Avec, U0, XH0, Z1, XH1, Y1, H1, Z2, H2, INV, c1, c2, N, act_kind, ds, da, train, eps, momentum):
    """:func:`critic_hidden` with batch normalization on the state input and on the first hidden layer's affine
    map before its nonlinearity (units ``0..ds`` and ``ds..ds+c1``): every layer before the action joins (rllab's
    ``ContinuousMLPQFunction(bn=True)``); the second layer and the output are not normalised.  ``b1`` is held
    at zero."""
    U = ds + c1
    ob1 = ds * c1
    oW2 = ob1 + c1
    oWa = oW2 + c1 * c2
    bn_layer(S, U0, XH0, INV, ds, N, bn, st, 0, U, eps, momentum, train)
    dense(th, 0, ob1, U0, ds, c1, Z1, N)
    bn_layer(Z1, Y1, XH1, INV, c1, N, bn, st, ds, U, eps, momentum, train)
    act_rows(Y1, H1, c1, N, act_kind)
    dense(th, oW2, oWa + da * c2, H1, c1, c2, Z2, N)
    for j in range(da):
        for k in range(c2):
            wa = th[oWa + j * c2 + k]
            for n in range(N):
                Z2[k, n] += wa * Avec[j, n]
    tanh_rows(Z2, H2, c2, N)


@njit(cache=True, error_model="numpy")
def fold_bn_actor(theta, bn, st, out, h1, h2, ds, da, eps):
    """The controllers ``out [L, P]`` (float32, internal layout) that act as the actors ``theta`` with batch
    normalization in inference mode (:func:`actor_forward_bn`, ``train`` off): each normalised unit is then the
    affine map ``y = k x + c`` (``k = gamma / sqrt(var + eps)``, ``c = beta - mean k``, the running statistics),
    folded into the layer around it (torch.nn.utils.fusion's ``fuse_linear_bn_eval``, and the input's map into
    the first layer)::

        W1'[i, j] = k1_j W1[i, j] k0_i    b1'_j = k1_j (b1_j + sum_i W1[i, j] c0_i) + c1_j
        W2'[j, m] = W2[j, m] k2_m         b2'_m = k2_m b2_m + c2_m                       W3', b3' = W3, b3

    computed in float64 (the sum over ``i`` in order), rounded once to float32."""
    U = ds + h1 + h2
    ob1 = ds * h1
    oW2 = ob1 + h1
    ob2 = oW2 + h1 * h2
    oW3 = ob2 + h2
    k = np.empty(U)
    c = np.empty(U)
    for r in range(theta.shape[0]):
        th, b, s, o = theta[r], bn[r], st[r], out[r]
        for u in range(U):
            k[u] = np.float64(b[u]) / math.sqrt(np.float64(s[U + u]) + eps)
            c[u] = np.float64(b[U + u]) - np.float64(s[u]) * k[u]
        for j in range(h1):
            kj = k[ds + j]
            acc = np.float64(th[ob1 + j])
            for i in range(ds):
                w = np.float64(th[i * h1 + j])
                o[i * h1 + j] = F32(kj * (w * k[i]))
                acc += w * c[i]
            o[ob1 + j] = F32(kj * acc + c[ds + j])
        for j in range(h1):
            for m in range(h2):
                o[oW2 + j * h2 + m] = F32(k[ds + h1 + m] * np.float64(th[oW2 + j * h2 + m]))
        for m in range(h2):
            o[ob2 + m] = F32(k[ds + h1 + m] * np.float64(th[ob2 + m]) + c[ds + h1 + m])
        for p in range(oW3, theta.shape[1]):
            o[p] = th[p]


@njit(cache=True, inline="always", error_model="numpy")
def _policy_row(th, x, ds, da, h1, h2, act_kind, out_kind, buf, z2, y):
    """The noise-free action ``y [da]`` of one actor for one observation ``x [ds]`` (float32 arithmetic).

    ``buf [h1]`` and ``z2 [h2]`` are scratch.  Layer 2 accumulates over its inputs with the outputs
    innermost (contiguous rows of W2), so it vectorises.
    """
    ob1 = ds * h1
    oW2 = ob1 + h1
    ob2 = oW2 + h1 * h2
    oW3 = ob2 + h2
    ob3 = oW3 + h2 * da
    for j in range(h1):
        z = th[ob1 + j]
        for i in range(ds):
            z += th[i * h1 + j] * x[i]
        if act_kind == RELU:
            buf[j] = z if z > ZERO else ZERO
        else:
            buf[j] = softplus(z)
    for k in range(h2):
        z2[k] = th[ob2 + k]
    for j in range(h1):
        hj = buf[j]
        row = oW2 + j * h2
        for k in range(h2):
            z2[k] += th[row + k] * hj
    for k in range(h2):
        z2[k] = tanh32(z2[k])
    for j in range(da):
        out = th[ob3 + j]
        for k in range(h2):
            out += th[oW3 + k * da + j] * z2[k]
        y[j] = tanh32(out) if out_kind == OUT_TANH else out


@njit(cache=True, error_model="numpy")
def policy_actions(theta, obs, h1, h2, act_kind, out_kind, da):
    """Noise-free actions ``[n, da]`` (float64) of ``n`` actors (rows of ``theta``) for observations ``[n, ds]``."""
    n, ds = obs.shape
    out = np.empty((n, da))
    buf = np.empty(h1, F32)
    z2 = np.empty(h2, F32)
    x = np.empty(ds, F32)
    y = np.empty(da, F32)
    for r in range(n):
        for i in range(ds):
            x[i] = F32(obs[r, i])
        _policy_row(theta[r], x, ds, da, h1, h2, act_kind, out_kind, buf, z2, y)
        for j in range(da):
            out[r, j] = y[j]
    return out


@njit(cache=True, error_model="numpy")
def mc_rollout(theta, p0, h1, h2, act_kind, out_kind, gamma, max_steps, saturation, obs_sum, obs_sq):
    """One noise-free episode per actor on the paper's car from position ``p0[r]`` (v = 0), to its end.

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
    buf = np.empty(h1, F32)
    z2 = np.empty(h2, F32)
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
            _policy_row(th, x, 2, 1, h1, h2, act_kind, out_kind, buf, z2, y)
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


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel once, on tiny inputs: acting and the paper's
    car's rollouts (every registered algorithm's own too: :func:`acvsdps.algos.warm_up`)."""
    f = np.float32
    for act in (RELU, SOFTPLUS):
        for out in (OUT_TANH, OUT_LINEAR):
            a = np.zeros((1, 51), f)
            policy_actions(a, np.zeros((1, 2)), 5, 5, act, out, 1)
            mc_rollout(a, np.full(1, -0.5), 5, 5, act, out, 0.99, 2, 0.99, np.zeros((0, 2)), np.zeros((0, 2)))
