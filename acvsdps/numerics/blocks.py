"""The building blocks of an off-policy update on the numba engine, for networks of any depth: a network's
forward pass and its backward pass, the gradient of a critic's output with respect to its action, the minibatch
gather, the critic's step and the deterministic-policy-gradient step of an actor, the optimiser's step.  DDPG's,
TD3's and SAC's updates (``acvsdps/algos/*/kernels.py``) are compositions of these; the elementwise pieces under
them (the fixed-order sums, the rational tanh, Adam) are in
:mod:`acvsdps.numerics.kernels`.

A network is described by its *table* (:func:`acvsdps.numerics.kernels.table`, made once in Python), one row per
affine layer: its widths, the offsets of its weights and bias in the flat vector, its activation, the rows of its
units in the tapes, the offset of the action's weights when the action joins it (a critic), whether batch
normalization precedes its nonlinearity.  The flat layout puts, layer after layer, ``W``, then ``Wa`` (when the
action joins the layer), then ``b``: the actor ``W1 b1 W2 b2 W3 b3``; the paper's critic ``W1 b1 W2 Wa b2 W3 b3``
(the action joining its second layer); a critic whose action joins at its input (Stable-Baselines3's
``ContinuousCritic``, ``Q(concat(s, a))``) ``W1 Wa b1 W2 b2 ...``, which is ``nn.Linear(ds + da, c1)``'s weights
for the concatenated input.

The *tapes* of a network on ``N`` samples are ``[R, N]`` float32 arrays (samples innermost): rows ``0..ds`` its
normalised input (batch normalization only), then each layer's units.  ``Z`` holds each layer's pre-activation (after
its normalization, when it has one), ``H`` its activation, ``D`` the backward pass's ``dL/dz``; with batch
normalization ``XH`` holds the normalised values and ``INV`` each unit's ``1 / sqrt(var + eps)``, a unit's index being
its row (the normalised units come first: the input, then the layers that are normalised).

The arithmetic is that of the paper's fixed two-layer kernels this replaced, operation for operation and in the same
order (the same bits: checked against them on every algorithm before they went), so that a learner's numbers depend
neither on the learners beside it nor on the CPU's vector width.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from acvsdps.numerics.kernels import (  # noqa: F401  (T_*, table: re-exported, the tables the blocks read)
    F32,
    ONE,
    RELU,
    SOFTPLUS,
    T_ACT,
    T_B,
    T_BN,
    T_IN,
    T_OUT,
    T_ROW,
    T_W,
    T_WA,
    TANH,
    ZERO,
    adam,
    dot,
    polyak,
    rowsum,
    sgd,
    sigmoid,
    softplus,
    table,
    tanh32,
)  # fmt: skip

# batch normalization's modes (the ``mode`` argument of :func:`forward`)
BN_OFF, BN_TRAIN, BN_EVAL = 0, 1, 2
#: A layer of at least this many weights (``n_in * n_out``: 64x64 and up; the paper's largest is 20 x 10) runs its
#: products as matrix products on BLAS (``np.dot``: sgemm) instead of the fixed-order loops: at the field's sizes the
#: loops reach about a fifth of a core's FMA peak, BLAS most of it.  A learner's GEMMs have its own shapes, so a seed
#: still does the same alone or beside others on one machine; across CPUs the sums are BLAS's (docs/design.md).
GEMM_MIN = 4096


# -- elementwise pieces on the tapes' rows ----------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def dense(theta, ow, ob, X, xr, n_in, n_out, Z, zr, N):
    """``Z[zr + j, n] = b[j] + sum_i W[i, j] X[xr + i, n]``, the inputs in order (a large layer: ``W^T X`` on BLAS,
    then the bias; :data:`GEMM_MIN`)."""
    if n_in * n_out >= GEMM_MIN and X.shape[1] == N == Z.shape[1]:  # whole rows: contiguous blocks for BLAS
        np.dot(theta[ow : ow + n_in * n_out].reshape((n_in, n_out)).T, X[xr : xr + n_in], Z[zr : zr + n_out])  # into the tape's rows
        for j in range(n_out):
            b = theta[ob + j]
            for n in range(N):
                Z[zr + j, n] += b
        return
    j0 = 0
    while j0 + 4 <= n_out:  # four outputs at a time: each input row read once for the four
        z0, z1, z2, z3 = zr + j0, zr + j0 + 1, zr + j0 + 2, zr + j0 + 3
        b0, b1, b2, b3 = theta[ob + j0], theta[ob + j0 + 1], theta[ob + j0 + 2], theta[ob + j0 + 3]
        for n in range(N):
            Z[z0, n] = b0
            Z[z1, n] = b1
            Z[z2, n] = b2
            Z[z3, n] = b3
        for i in range(n_in):
            o = ow + i * n_out + j0
            axpy4(Z, z0, z1, z2, z3, theta[o], theta[o + 1], theta[o + 2], theta[o + 3], X, xr + i, N, True)
        j0 += 4
    for j in range(j0, n_out):
        b = theta[ob + j]
        for n in range(N):
            Z[zr + j, n] = b
        for i in range(n_in):
            w = theta[ow + i * n_out + j]
            for n in range(N):
                Z[zr + j, n] += w * X[xr + i, n]


@njit(cache=True, inline="always", error_model="numpy")
def axpy4(Y, y0, y1, y2, y3, w0, w1, w2, w3, X, xr, N, add):
    """``Y[y_q, n] += w_q X[xr, n]`` for the four rows ``y_q`` (``Y[y_q, n] = w_q X[xr, n]`` without ``add``): one
    pass over ``X``'s row for four outputs."""
    if add:
        for n in range(N):
            x = X[xr, n]
            Y[y0, n] += w0 * x
            Y[y1, n] += w1 * x
            Y[y2, n] += w2 * x
            Y[y3, n] += w3 * x
    else:
        for n in range(N):
            x = X[xr, n]
            Y[y0, n] = w0 * x
            Y[y1, n] = w1 * x
            Y[y2, n] = w2 * x
            Y[y3, n] = w3 * x


@njit(cache=True, inline="always", error_model="numpy")
def join_action(theta, owa, A, n_out, Z, zr, N):
    """``Z[zr + k, n] += sum_j Wa[j, k] A[j, n]``: the action joins a layer, one action dimension after another."""
    for j in range(A.shape[0]):
        for k in range(n_out):
            wa = theta[owa + j * n_out + k]
            for n in range(N):
                Z[zr + k, n] += wa * A[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def activate(Z, H, r, width, N, kind):
    """``H = act(Z)`` on rows ``r..r+width``."""
    if kind == RELU:
        for j in range(r, r + width):
            for n in range(N):
                z = Z[j, n]
                H[j, n] = z if z > ZERO else ZERO
    elif kind == SOFTPLUS:
        for j in range(r, r + width):
            for n in range(N):
                H[j, n] = softplus(Z[j, n])
    elif kind == TANH:
        for j in range(r, r + width):
            for n in range(N):
                H[j, n] = tanh32(Z[j, n])
    else:
        for j in range(r, r + width):
            for n in range(N):
                H[j, n] = Z[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def back_act(D, Z, H, r, width, N, kind):
    """``D *= act'(Z)`` in place on rows ``r..r+width`` (relu: zero where ``Z <= 0``; softplus: ``sigmoid(Z)``;
    tanh: ``1 - H^2``; linear: nothing)."""
    if kind == RELU:
        for j in range(r, r + width):
            for n in range(N):
                if not Z[j, n] > ZERO:
                    D[j, n] = ZERO
    elif kind == SOFTPLUS:
        for j in range(r, r + width):
            for n in range(N):
                D[j, n] = D[j, n] * sigmoid(Z[j, n])
    elif kind == TANH:
        for j in range(r, r + width):
            for n in range(N):
                h = H[j, n]
                D[j, n] = D[j, n] * (ONE - h * h)


@njit(cache=True, inline="always", error_model="numpy")
def d_act(z, h, kind):
    """``act'(z)`` as a value (``h = act(z)``)."""
    if kind == RELU:
        return ONE if z > ZERO else ZERO
    if kind == SOFTPLUS:
        return sigmoid(z)
    if kind == TANH:
        return ONE - h * h
    return ONE


@njit(cache=True, inline="always", error_model="numpy")
def back_dense(theta, ow, DZ, zr, n_in, n_out, DX, xr, N, accumulate):
    """``DX[xr + i, n] (+)= sum_j W[i, j] DZ[zr + j, n]``, the outputs in order (from the first term, or added to
    what ``DX`` holds with ``accumulate``; a large layer: ``W DZ`` on BLAS)."""
    if n_in * n_out >= GEMM_MIN and DZ.shape[1] == N == DX.shape[1]:
        W = theta[ow : ow + n_in * n_out].reshape((n_in, n_out))
        if accumulate:
            DX[xr : xr + n_in] += np.dot(W, DZ[zr : zr + n_out])
        else:
            np.dot(W, DZ[zr : zr + n_out], DX[xr : xr + n_in])  # into the tape's rows (never the rows it reads)
        return
    i0 = 0
    while i0 + 4 <= n_in:  # four inputs at a time: each output row read once for the four
        o0 = ow + i0 * n_out
        for j in range(n_out):
            w0, w1, w2, w3 = theta[o0 + j], theta[o0 + n_out + j], theta[o0 + 2 * n_out + j], theta[o0 + 3 * n_out + j]
            axpy4(DX, xr + i0, xr + i0 + 1, xr + i0 + 2, xr + i0 + 3, w0, w1, w2, w3, DZ, zr + j, N, j > 0 or accumulate)
        i0 += 4
    for i in range(i0, n_in):
        for j in range(n_out):
            w = theta[ow + i * n_out + j]
            if j == 0 and not accumulate:
                for n in range(N):
                    DX[xr + i, n] = w * DZ[zr, n]
            else:
                for n in range(N):
                    DX[xr + i, n] += w * DZ[zr + j, n]


@njit(cache=True, inline="always", error_model="numpy")
def grad_dense(g, ow, ob, X, xr, DZ, zr, n_in, n_out, N):
    """``dW[i, j] = sum_n X[xr + i, n] DZ[zr + j, n]``; ``db[j] = sum_n DZ[zr + j, n]`` (the fixed-order sums; a large
    layer's ``dW``: ``X DZ^T`` on BLAS)."""
    if n_in * n_out >= GEMM_MIN and X.shape[1] == N == DZ.shape[1]:
        np.dot(X[xr : xr + n_in], DZ[zr : zr + n_out].T, g[ow : ow + n_in * n_out].reshape((n_in, n_out)))  # into g's weights
        for j in range(n_out):
            g[ob + j] = rowsum(DZ, zr + j, N)
        return
    for i in range(n_in):
        for j in range(n_out):
            g[ow + i * n_out + j] = dot(X, xr + i, DZ, zr + j, N)
    for j in range(n_out):
        g[ob + j] = rowsum(DZ, zr + j, N)


@njit(cache=True, inline="always", error_model="numpy")
def grad_action(g, owa, A, DZ, zr, n_out, N):
    """``dWa[j, k] = sum_n A[j, n] DZ[zr + k, n]``, summed sample after sample."""
    for j in range(A.shape[0]):
        k0 = 0
        while k0 + 4 <= n_out:  # four sums at once, each sample after sample: four chains of additions in flight
            r0, r1, r2, r3 = zr + k0, zr + k0 + 1, zr + k0 + 2, zr + k0 + 3
            s0 = s1 = s2 = s3 = ZERO
            for n in range(N):
                a = A[j, n]
                s0 += a * DZ[r0, n]
                s1 += a * DZ[r1, n]
                s2 += a * DZ[r2, n]
                s3 += a * DZ[r3, n]
            o = owa + j * n_out + k0
            g[o], g[o + 1], g[o + 2], g[o + 3] = s0, s1, s2, s3
            k0 += 4
        for k in range(k0, n_out):
            s = ZERO
            for n in range(N):
                s += A[j, n] * DZ[zr + k, n]
            g[owa + j * n_out + k] = s


# -- batch normalization (Ioffe & Szegedy 2015; torch.nn.BatchNorm1d's arithmetic) -------------------------
@njit(cache=True, inline="always", error_model="numpy")
def bn_train(X, xr, Y, u0, XH, INV, width, N, bn, st, U, eps, momentum):
    """Training mode on units ``u0..u0+width`` (rows ``xr..`` of ``X`` in, rows ``u0..`` of ``Y`` out; ``Y`` may be
    ``X``): ``Y = gamma (X - mean) / sqrt(var + eps) + beta`` with the minibatch's mean and biased variance (the
    fixed-order sums), ``XH`` the normalised values and ``INV`` kept for :func:`bn_back`, and the running statistics
    moved towards the minibatch's mean and unbiased variance, ``r <- (1 - m) r + m x``.  ``N >= 2``."""
    fN, fN1 = F32(N), F32(N - 1)
    keep = ONE - momentum
    for j in range(width):
        u = u0 + j
        mean = rowsum(X, xr + j, N) / fN
        for n in range(N):
            XH[u, n] = X[xr + j, n] - mean
        ss = dot(XH, u, XH, u, N)
        inv = ONE / F32(math.sqrt(ss / fN + eps))
        g, b = bn[u], bn[U + u]
        for n in range(N):
            xh = XH[u, n] * inv
            XH[u, n] = xh
            Y[u, n] = g * xh + b
        INV[u] = inv
        st[u] = keep * st[u] + momentum * mean
        st[U + u] = keep * st[U + u] + momentum * (ss / fN1)


@njit(cache=True, inline="always", error_model="numpy")
def bn_eval(X, xr, Y, u0, width, N, bn, st, U, eps):
    """Inference mode, the running statistics: ``Y = X k + (beta - mean k)``, ``k = gamma / sqrt(var + eps)``."""
    for j in range(width):
        u = u0 + j
        k = bn[u] * (ONE / F32(math.sqrt(st[U + u] + eps)))
        c = bn[U + u] - st[u] * k
        for n in range(N):
            Y[u, n] = X[xr + j, n] * k + c


@njit(cache=True, inline="always", error_model="numpy")
def bn_back(D, XH, INV, u0, width, N, bn, gb, U, need_dx):
    """Backward of :func:`bn_train` on units ``u0..u0+width`` (rows of ``D`` and ``XH``): ``dgamma = sum_n D XH``,
    ``dbeta = sum_n D`` into ``gb``, and, with ``need_dx``, ``D <- gamma INV ((D - dbeta / N) - XH dgamma / N)``."""
    fN = F32(N)
    for j in range(width):
        u = u0 + j
        db = rowsum(D, u, N)
        dg = dot(D, u, XH, u, N)
        gb[u] = dg
        gb[U + u] = db
        if need_dx:
            k = bn[u] * INV[u]
            mb, mg = db / fN, dg / fN
            for n in range(N):
                D[u, n] = k * ((D[u, n] - mb) - XH[u, n] * mg)


@njit(cache=True, inline="always", error_model="numpy")
def bn_layer(X, xr, Y, u0, XH, INV, width, N, bn, st, U, eps, momentum, mode):
    if mode == BN_TRAIN:
        bn_train(X, xr, Y, u0, XH, INV, width, N, bn, st, U, eps, momentum)
    else:
        bn_eval(X, xr, Y, u0, width, N, bn, st, U, eps)


# -- a network ------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def forward(th, T, X, A, Z, H, N, upto, bn, st, XH, INV, mode, eps, momentum):
    """The network of table ``T`` and parameters ``th`` on inputs ``X [ds, N]`` (and the action ``A [da, N]`` of a
    critic), its first ``upto`` layers: pre-activations into ``Z``, activations into ``H`` (its output: the last
    layer's rows of ``H``).  ``mode``: batch normalization off, in training mode (the minibatch's statistics; the
    running ones ``st`` moved) or in inference mode; ``bn``, ``st``, ``XH``, ``INV`` are read only when it is on."""
    ds = X.shape[0]
    U = bn.shape[0] // 2
    src, sr = X, 0
    if mode != BN_OFF:  # the input normalised into rows 0..ds of Z
        bn_layer(X, 0, Z, 0, XH, INV, ds, N, bn, st, U, eps, momentum, mode)
        src = Z
    for l in range(upto):
        n_in, n_out, r = T[l, T_IN], T[l, T_OUT], T[l, T_ROW]
        dense(th, T[l, T_W], T[l, T_B], src, sr, n_in, n_out, Z, r, N)
        if T[l, T_WA] >= 0:
            join_action(th, T[l, T_WA], A, n_out, Z, r, N)
        if mode != BN_OFF and T[l, T_BN]:
            bn_layer(Z, r, Z, r, XH, INV, n_out, N, bn, st, U, eps, momentum, mode)
        activate(Z, H, r, n_out, N, T[l, T_ACT])
        src, sr = H, r


@njit(cache=True, error_model="numpy")
def backward(th, T, X, A, Z, H, D, g, N, top, bn, XH, INV, gb, bn_on):
    """The gradient ``g`` (the flat layout) of the loss whose ``dL/dz`` of layer ``top`` is in ``D``'s rows (after
    :func:`forward`, ``Z`` and ``H`` kept), layers ``top..0``; with ``bn_on`` (the forward pass in training mode)
    the normalization's ``dgamma``, ``dbeta`` into ``gb``, the normalised layers' biases and the input's betas held
    at zero (their gradients written 0: beta replaces a bias, and the next layer's normalization removes any shift
    of the input)."""
    ds = X.shape[0]
    U = bn.shape[0] // 2
    for l in range(top, -1, -1):
        n_in, n_out, r = T[l, T_IN], T[l, T_OUT], T[l, T_ROW]
        src, sr = (H, T[l - 1, T_ROW]) if l > 0 else ((Z, 0) if bn_on else (X, 0))
        grad_dense(g, T[l, T_W], T[l, T_B], src, sr, D, r, n_in, n_out, N)
        if T[l, T_WA] >= 0:
            grad_action(g, T[l, T_WA], A, D, r, n_out, N)
        if bn_on and T[l, T_BN]:
            for j in range(n_out):
                g[T[l, T_B] + j] = ZERO
        if l > 0:
            pr = T[l - 1, T_ROW]
            back_dense(th, T[l, T_W], D, r, n_in, n_out, D, pr, N, False)
            back_act(D, Z, H, pr, n_in, N, T[l - 1, T_ACT])
            if bn_on and T[l - 1, T_BN]:
                bn_back(D, XH, INV, pr, n_in, N, bn, gb, U, True)
        elif bn_on:  # the input's normalization: its gammas' gradient
            back_dense(th, T[0, T_W], D, r, ds, n_out, D, 0, N, False)
            bn_back(D, XH, INV, 0, ds, N, bn, gb, U, False)
            for q in range(ds):
                gb[U + q] = ZERO


@njit(cache=True, error_model="numpy")
def action_grad(th, T, Z, H, D, DA, N):
    """``DA[j, n] = dQ/da_j`` of the critic of table ``T`` at the action its last :func:`forward` joined (at least
    up to its last hidden layer): ``sum_k act'(z_k) (dQ/dh_k Wa[j, k])`` over the units ``k`` of the layer the
    action joins, ``dQ/dh`` by the backward pass from the output (``D`` its scratch)."""
    out = T.shape[0] - 1
    ja = 0
    while T[ja, T_WA] < 0:
        ja += 1
    r, c, kind, owa = T[ja, T_ROW], T[ja, T_OUT], T[ja, T_ACT], T[ja, T_WA]
    wo = T[out, T_W]
    if ja == out - 1:  # the action joins the last hidden layer (the paper's critic): dQ/dh = W_out, the same for every sample
        for j in range(DA.shape[0]):
            for n in range(N):
                DA[j, n] = ZERO
            for k in range(c):
                w = th[wo + k] * th[owa + j * c + k]
                for n in range(N):
                    DA[j, n] += d_act(Z[r + k, n], H[r + k, n], kind) * w
        return
    rl, cl = T[out - 1, T_ROW], T[out - 1, T_OUT]
    for k in range(cl):
        for n in range(N):
            D[rl + k, n] = th[wo + k]
    for l in range(out - 1, ja, -1):  # dQ/dh of layer l-1 from layer l's
        back_act(D, Z, H, T[l, T_ROW], T[l, T_OUT], N, T[l, T_ACT])
        back_dense(th, T[l, T_W], D, T[l, T_ROW], T[l, T_IN], T[l, T_OUT], D, T[l - 1, T_ROW], N, False)
    for j in range(DA.shape[0]):
        for n in range(N):
            DA[j, n] = ZERO
        for k in range(c):
            wa = th[owa + j * c + k]
            for n in range(N):
                DA[j, n] += d_act(Z[r + k, n], H[r + k, n], kind) * (D[r + k, n] * wa)


# -- the steps of an update ---------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def gather(buf, idx, l, k, N, S, A, R, Dn, S2):
    """Minibatch ``k`` of learner ``l`` (``buf[idx[l, kN:(k+1)N]]``, replay rows ``s | a | r | s' | done``), samples
    innermost: ``S``, ``A``, ``R``, ``Dn``, ``S2``."""
    ds, da = S.shape[0], A.shape[0]
    cR, cS2, cD = ds + da, ds + da + 1, 2 * ds + da + 1
    for n in range(N):
        i = idx[l, k * N + n]
        for q in range(ds):
            S[q, n] = buf[i, q]
            S2[q, n] = buf[i, cS2 + q]
        for j in range(da):
            A[j, n] = buf[i, ds + j]
        R[n] = buf[i, cR]
        Dn[n] = buf[i, cD]


@njit(cache=True, inline="always", error_model="numpy")
def optimiser_step(th, g, m, v, use_sgd, lr, lr_t, b1c, b2, b2c, bc2_sqrt, eps):
    """Adam's step (``lr_t`` the bias-corrected rate) or, with ``use_sgd``, plain SGD's (``lr``)."""
    if use_sgd:
        sgd(th, g, lr)
    else:
        adam(th, g, m, v, lr_t, b1c, b2, b2c, bc2_sqrt, eps)


@njit(cache=True, inline="always", error_model="numpy")
def critic_grad(th, T, S, A, Y, Z, H, D, g, N, scale, l2x2, norm_c, bn_mode, bn_eps, bn_m):
    """The gradient ``g`` of a critic's ``mean_N (Q(s, a) - y)^2`` (``scale``: its ``dL/dQ = (Q - y) scale``, 2/N;
    SAC's half-MSE 1/N), plus ``l2 (|W2|^2 + |b2|^2)`` on its second layer (``l2x2 = 2 l2``; not the action's
    weights); the critic in training mode when it has batch normalization (``norm_c``: its :func:`norm` bundle)."""
    bn, st, XH, INV, gb = norm_c
    out = T.shape[0] - 1
    forward(th, T, S, A, Z, H, N, out + 1, bn, st, XH, INV, bn_mode, bn_eps, bn_m)
    r = T[out, T_ROW]
    for n in range(N):
        D[r, n] = (H[r, n] - Y[n]) * scale
    backward(th, T, S, A, Z, H, D, g, N, out, bn, XH, INV, gb, bn_mode == BN_TRAIN)
    if l2x2 != ZERO:
        w2, b2, n2 = T[1, T_W], T[1, T_B], T[1, T_OUT]
        for k in range(n2):
            g[b2 + k] += l2x2 * th[b2 + k]
        for p in range(w2, w2 + T[1, T_IN] * n2):
            g[p] += l2x2 * th[p]


@njit(cache=True, inline="always", error_model="numpy")
def dpg_grad(tha, Ta, thc, Tc, S, Za, Ha, Da, Zc, Hc, Dc, API, DA, ga, N, invert, lo, hi, scale, norm_a, norm_c, bn_mode, bn_eps, bn_m):
    """The gradient ``ga`` of an actor's ``-mean_N Q(s, mu(s))`` through the critic ``thc`` (the deterministic policy
    gradient; ``scale = -1/N``), ``dQ/da`` scaled with ``invert`` by the room left towards the bound it pushes to
    (Hausknecht & Stone's inverting gradients, bounds ``[lo, hi]``).  With batch normalization the actor in training
    mode and the critic in inference mode (``norm_a``, ``norm_c``: their :func:`norm` bundles)."""
    bna, sta, XHa, INVa, gba = norm_a
    bnc, stc, XHc, INVc, _ = norm_c
    out = Ta.shape[0] - 1
    da, ro = API.shape[0], Ta[out, T_ROW]
    forward(tha, Ta, S, S, Za, Ha, N, out + 1, bna, sta, XHa, INVa, bn_mode, bn_eps, bn_m)
    for j in range(da):
        for n in range(N):
            API[j, n] = Ha[ro + j, n]
    forward(thc, Tc, S, API, Zc, Hc, N, Tc.shape[0] - 1, bnc, stc, XHc, INVc, BN_EVAL if bn_mode != BN_OFF else BN_OFF, bn_eps, bn_m)
    action_grad(thc, Tc, Zc, Hc, Dc, DA, N)
    span = hi - lo
    for j in range(da):
        for n in range(N):
            dqa = DA[j, n]
            if invert:
                a_jn = API[j, n]
                dqa = dqa * (hi - a_jn) / span if dqa > ZERO else dqa * (a_jn - lo) / span
            Da[ro + j, n] = dqa * scale
    back_act(Da, Za, Ha, ro, da, N, Ta[out, T_ACT])
    backward(tha, Ta, S, S, Za, Ha, Da, ga, N, out, bna, XHa, INVa, gba, bn_mode == BN_TRAIN)


@njit(cache=True, inline="always", error_model="numpy")
def td_target(ta, Ta, tc, Tc, S2, R, Dn, Y, Za, Ha, Zc, Hc, API, N, gamma, terminal_mask, norm_a, norm_c, mode, bn_eps, bn_m):
    """DDPG's target ``Y = r + gamma Q'(s', mu'(s'))`` (times ``1 - done`` with ``terminal_mask``) of the target actor
    ``ta`` and target critic ``tc`` (in inference mode with batch normalization: ``mode``; their :func:`norm` bundles)."""
    bna, sta, XHa, INVa, _ = norm_a
    bnc, stc, XHc, INVc, _ = norm_c
    da, qa, qc = API.shape[0], Ta[Ta.shape[0] - 1, T_ROW], Tc[Tc.shape[0] - 1, T_ROW]
    forward(ta, Ta, S2, S2, Za, Ha, N, Ta.shape[0], bna, sta, XHa, INVa, mode, bn_eps, bn_m)
    for j in range(da):
        for n in range(N):
            API[j, n] = Ha[qa + j, n]
    forward(tc, Tc, S2, API, Zc, Hc, N, Tc.shape[0], bnc, stc, XHc, INVc, mode, bn_eps, bn_m)
    for n in range(N):
        qn = Hc[qc, n] * (ONE - Dn[n]) if terminal_mask else Hc[qc, n]
        Y[n] = R[n] + gamma * qn


@njit(cache=True, inline="always", error_model="numpy")
def critic_update(th_c, tc, m_c, v_c, ta, Ta, Tc, t, batch, tapes, gc, N, terminal_mask, gamma, tau, l2, lr_c, beta1, beta2, eps, use_sgd,
                  norm_c, moments_c, norm_ct, norm_at, bn_on, bn_eps, bn_m):  # fmt: skip
    """DDPG's critic step ``t`` (its Adam step count) on a gathered minibatch: the target of :func:`td_target`
    through the target actor ``ta``, Adam (or SGD) on ``mean_N (Q(s, a) - y)^2 + l2 (|W2|^2 + |b2|^2)``, and the
    soft update of its target ``tc`` (with batch normalization: the critic in training mode, its gammas and betas
    stepped by the same optimiser, and the target's copies of them and of the running statistics moved too).
    ``batch``: the minibatch ``(S, A, R, Dn, S2, Y)`` (``Y`` written); ``tapes``: ``(Za, Ha, Zc, Hc, Dc, API)``;
    ``norm_c``, ``norm_ct``, ``norm_at``: the critic's, its target's and the target actor's :func:`norm` bundles,
    ``moments_c`` the Adam moments of the critic's gammas and betas."""
    S, A, R, Dn, S2, Y = batch
    Za, Ha, Zc, Hc, Dc, API = tapes
    bnc, stc, _, _, gbc = norm_c
    bnct, stct, _, _, _ = norm_ct
    mbc, vbc = moments_c
    f = F32
    lr_ct = f(lr_c / (1.0 - beta1**t))
    bc2_sqrt = f((1.0 - beta2**t) ** 0.5)
    b1c, fb2, b2c, feps, ftau = f(1.0 - beta1), f(beta2), f(1.0 - beta2), f(eps), f(tau)
    infer, train = (BN_EVAL, BN_TRAIN) if bn_on else (BN_OFF, BN_OFF)
    td_target(ta, Ta, tc, Tc, S2, R, Dn, Y, Za, Ha, Zc, Hc, API, N, f(gamma), terminal_mask, norm_at, norm_ct, infer, bn_eps, bn_m)
    critic_grad(th_c, Tc, S, A, Y, Zc, Hc, Dc, gc, N, f(2.0 / N), f(2.0 * l2), norm_c, train, bn_eps, bn_m)
    optimiser_step(th_c, gc, m_c, v_c, use_sgd, f(lr_c), lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
    polyak(tc, th_c, ftau)
    if bn_on:
        optimiser_step(bnc, gbc, mbc, vbc, use_sgd, f(lr_c), lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
        polyak(bnct, bnc, ftau)
        polyak(stct, stc, ftau)


@njit(cache=True, error_model="numpy")
def critic_objective(cands, critic, buffer, idx, Ta, Tc):
    """``J [L, K]`` (float64): ``mean_n Q_l(s_n, mu_{l,k}(s_n))`` of learner ``l``'s critic ``critic[l]`` (table ``Tc``) for
    its candidate actors ``cands [L, K, P]`` (float32, the internal layout, table ``Ta``) on its minibatch states
    ``buffer[l, idx[l, n], :ds]``: DDPG's actor objective, the score of a gradient-free search on a critic (DDPG's
    ``actor_update=cem``, CMA-ES's ``critic_runs``); the mean over the minibatch summed in float64, sample after sample."""
    L, K = cands.shape[0], cands.shape[1]
    N = idx.shape[1]
    ds, da = Ta[0, T_IN], Ta[Ta.shape[0] - 1, T_OUT]
    qa, qc = Ta[Ta.shape[0] - 1, T_ROW], Tc[Tc.shape[0] - 1, T_ROW]
    out = np.empty((L, K))
    S = np.empty((ds, N), F32)
    A = np.empty((da, N), F32)
    Za, Ha, _ = scratch(Ta, N)
    Zc, Hc, _ = scratch(Tc, N)
    e0, e1 = np.empty(0, F32), np.empty((0, 0), F32)
    for l in range(L):
        for n in range(N):
            for i in range(ds):
                S[i, n] = buffer[l, idx[l, n], i]
        for k in range(K):
            forward(cands[l, k], Ta, S, S, Za, Ha, N, Ta.shape[0], e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            for j in range(da):
                for n in range(N):
                    A[j, n] = Ha[qa + j, n]
            forward(critic[l], Tc, S, A, Zc, Hc, N, Tc.shape[0], e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            acc = 0.0
            for n in range(N):
                acc += Hc[qc, n]
            out[l, k] = acc / N
    return out


@njit(cache=True, inline="always", error_model="numpy")
def batch_scratch(ds, da, N, n_actions, n_values):
    """Empty rows of one minibatch of ``N``: states and next states ``[ds, N]``, ``n_actions`` rows of actions
    ``[n_actions, da, N]`` and ``n_values`` rows of scalars ``[n_values, N]`` (rewards, done flags, targets...), each
    taken by its first index."""
    f = F32
    return np.empty((ds, N), f), np.empty((ds, N), f), np.empty((n_actions, da, N), f), np.empty((n_values, N), f)


@njit(cache=True, inline="always", error_model="numpy")
def scratch(T, N):
    """Empty tapes ``Z``, ``H``, ``D`` ``[R, N]`` for a network of table ``T``."""
    R = T[T.shape[0] - 1, T_ROW] + T[T.shape[0] - 1, T_OUT]
    return np.empty((R, N), F32), np.empty((R, N), F32), np.empty((R, N), F32)


@njit(cache=True, inline="always", error_model="numpy")
def norm(bn, st, XH, INV, gb):
    """A network's batch-normalization bundle, as the steps take it: its ``[gamma | beta]`` ``bn``, running statistics
    ``st`` (``[mean | var]``), the scratch ``XH`` and ``INV`` of :func:`forward` and the gradient ``gb`` of ``bn``."""
    return bn, st, XH, INV, gb


@njit(cache=True, inline="always", error_model="numpy")
def no_norm():
    """The :func:`norm` bundle of a network without batch normalization (empty arrays, never read)."""
    e0 = np.empty(0, F32)
    return e0, e0, np.empty((0, 0), F32), e0, e0
