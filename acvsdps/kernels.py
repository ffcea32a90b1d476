"""Compiled numeric kernels (numba): the DDPG update, acting, and noise-free rollouts on the paper's car.

Only arithmetic lives here.  The algorithm's logic (noise, replay rule, accounting, records) stays in
:mod:`acvsdps.algos.ddpg.backend` / :mod:`acvsdps.algos.cmaes.backend` and is shared by every engine; an engine
differs only in these kernels (the ``torch`` engine keeps torch tensors and runs anywhere torch does,
a GPU included).

Conventions
-----------
* One learner (a seed, or a CMA-ES candidate) is one row of a flat float32 parameter array, in the
  *internal* layout of :func:`acvsdps.nets.views` (weights ``[fan_in, fan_out]`` row-major, one block
  after another): actor ``W1, b1, W2, b2, W3, b3``; critic ``W1, b1, W2, Wa, b2, W3, b3``.
* Activations are held ``[features, samples]``: samples innermost, so elementwise loops over the
  minibatch vectorise.  Gradient sums over the minibatch go through :func:`_dot` / :func:`_rowsum`
  (except ``dWa``, summed sample after sample), eight fixed partial sums
  combined in a fixed order: vectorisable without ``fastmath`` and with a result that does not depend
  on the CPU's vector width (no reassociation is left to the compiler, and no FMA contraction).
* Each learner is computed on its own with the same code, so a seed's numbers never depend on which
  seeds run beside it (the contract ``tests/test_backends.py`` checks bit for bit).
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

from . import env as E

F32 = np.float32
RELU, SOFTPLUS = 0, 1  # hidden-layer-1 activation codes
OUT_TANH, OUT_LINEAR = 0, 1  # actor output codes

_ONE = F32(1.0)
_ZERO = F32(0.0)

# Eigen's generic_fast_tanh_float: tanh(x) = x P(x^2) / Q(x^2) on [-c, c], +-1 (to float32) beyond
_T_CLAMP = F32(7.90531110763549805)
_T_TINY = F32(0.0004)
_A1, _A3, _A5, _A7 = F32(4.89352455891786e-03), F32(6.37261928875436e-04), F32(1.48572235717979e-05), F32(5.12229709037114e-08)
_A9, _A11, _A13 = F32(-8.60467152213735e-11), F32(2.00018790482477e-13), F32(-2.76076847742355e-16)
_B0, _B2, _B4, _B6 = F32(4.89352518554385e-03), F32(2.26843463243900e-03), F32(1.18534705686654e-04), F32(1.19825839466702e-06)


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
def _softplus(z):
    # log(1 + e^z), linear above 20 (as torch's softplus)
    return z if z > F32(20.0) else F32(math.log1p(math.exp(min(z, F32(20.0)))))


@njit(cache=True, inline="always", error_model="numpy")
def _sigmoid(z):
    return _ONE / (_ONE + F32(math.exp(-z)))


@njit(cache=True, inline="always", error_model="numpy")
def _dot(X, i, Y, j, N):
    """sum_n X[i, n] Y[j, n] as eight fixed partial sums, combined in a fixed order."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = _ZERO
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
def _rowsum(X, i, N):
    """sum_n X[i, n], same fixed order as :func:`_dot`."""
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = _ZERO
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
def _dense(theta, ow, ob, X, n_in, n_out, Z, N):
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
def _act_rows(Z, H, rows, N, kind):
    """H = act1(Z) on the first ``rows`` rows (relu or softplus)."""
    if kind == RELU:
        for j in range(rows):
            for n in range(N):
                z = Z[j, n]
                H[j, n] = z if z > _ZERO else _ZERO
    else:
        for j in range(rows):
            for n in range(N):
                H[j, n] = _softplus(Z[j, n])


@njit(cache=True, inline="always", error_model="numpy")
def _tanh_rows(Z, H, rows, N):
    for j in range(rows):
        for n in range(N):
            H[j, n] = tanh32(Z[j, n])


@njit(cache=True, inline="always", error_model="numpy")
def _back_act_rows(DH, Z, rows, N, kind):
    """DH *= act1'(Z) in place (relu: [z > 0]; softplus: sigmoid(z))."""
    if kind == RELU:
        for j in range(rows):
            for n in range(N):
                if not Z[j, n] > _ZERO:
                    DH[j, n] = _ZERO
    else:
        for j in range(rows):
            for n in range(N):
                DH[j, n] = DH[j, n] * _sigmoid(Z[j, n])


@njit(cache=True, inline="always", error_model="numpy")
def _back_dense(theta, ow, DZ, n_in, n_out, DX, N):
    """DX[i, n] = sum_j W[i, j] DZ[j, n]."""
    for i in range(n_in):
        for n in range(N):
            DX[i, n] = _ZERO
        for j in range(n_out):
            w = theta[ow + i * n_out + j]
            for n in range(N):
                DX[i, n] += w * DZ[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def _grad_dense(g, ow, ob, X, DZ, n_in, n_out, N):
    """dW[i, j] = sum_n X[i, n] DZ[j, n];  db[j] = sum_n DZ[j, n]."""
    for i in range(n_in):
        for j in range(n_out):
            g[ow + i * n_out + j] = _dot(X, i, DZ, j, N)
    for j in range(n_out):
        g[ob + j] = _rowsum(DZ, j, N)


@njit(cache=True, inline="always", error_model="numpy")
def _adam(theta, g, m, v, lr_t, b1c, b2, b2c, bc2_sqrt, eps):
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
def _lerp(target, theta, tau):
    """theta' <- theta' + tau (theta - theta')   (torch's lerp with weight tau < 0.5)."""
    for p in range(target.shape[0]):
        target[p] = target[p] + tau * (theta[p] - target[p])


@njit(cache=True, inline="always", error_model="numpy")
def _actor_forward(th, S, X1, G1, X2, G2, X3, A, h1, h2, N, act_kind, out_kind, ds, da):
    """Actor on states S [ds, N] -> actions A [da, N]: pre-activations and activations kept for the backward pass."""
    oW1 = 0
    ob1 = ds * h1
    oW2 = ob1 + h1
    ob2 = oW2 + h1 * h2
    oW3 = ob2 + h2
    ob3 = oW3 + h2 * da
    _dense(th, oW1, ob1, S, ds, h1, X1, N)
    _act_rows(X1, G1, h1, N, act_kind)
    _dense(th, oW2, ob2, G1, h1, h2, X2, N)
    _tanh_rows(X2, G2, h2, N)
    _dense(th, oW3, ob3, G2, h2, da, X3, N)
    for j in range(da):
        for n in range(N):
            A[j, n] = tanh32(X3[j, n]) if out_kind == OUT_TANH else X3[j, n]


@njit(cache=True, inline="always", error_model="numpy")
def _critic_hidden(th, S, Avec, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da):
    """Critic up to its second hidden layer: H2 = tanh(W2^T act1(W1^T s + b1) + Wa^T a + b2); S [ds, N], Avec [da, N]."""
    oW1 = 0
    ob1 = ds * c1
    oW2 = ob1 + c1
    oWa = oW2 + c1 * c2
    _dense(th, oW1, ob1, S, ds, c1, Z1, N)
    _act_rows(Z1, H1, c1, N, act_kind)
    _dense(th, oW2, oWa + da * c2, H1, c1, c2, Z2, N)
    for j in range(da):  # the action joins layer 2, one action dimension after another
        for k in range(c2):
            wa = th[oWa + j * c2 + k]
            for n in range(N):
                Z2[k, n] += wa * Avec[j, n]
    _tanh_rows(Z2, H2, c2, N)


@njit(cache=True, inline="always", error_model="numpy")
def _critic_out(th, H2, Q, c1, c2, N, ds, da):
    oW3 = ds * c1 + c1 + c1 * c2 + da * c2 + c2
    ob3 = oW3 + c2
    b = th[ob3]
    for n in range(N):
        Q[n] = b
    for k in range(c2):
        w = th[oW3 + k]
        for n in range(N):
            Q[n] += w * H2[k, n]


@njit(cache=True, error_model="numpy")
def ddpg_update(
    actor, critic, actor_t, critic_t, m_a, v_a, m_c, v_c, t0, n_updates, buffer, idx,
    h1, h2, c1, c2, act_kind, out_kind, invert, inv_lo, inv_hi, terminal_mask,
    gamma, tau, l2, lr_a, lr_c, beta1, beta2, eps, ds, da,
):  # fmt: skip
    """``n_updates`` full DDPG updates (spec §3) for every learner ``l``, the k-th with Adam step ``t0 + k + 1``.

    States have ``ds`` dimensions and actions ``da`` (2 and 1 on the mountain car); a replay row is
    ``s (ds) | a (da) | r | s' (ds) | goal``.  Update ``k`` of learner ``l`` uses the minibatch ``buffer[l, idx[l, kN:(k+1)N]]``
    (``N = idx.shape[1] // n_updates``; the indices are drawn by the algorithm), then

        y      = r + gamma Q'(s', mu'(s'))                  (times 1 - goal with the terminal mask)
        critic : Adam on  mean_N (Q(s,a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        actor  : Adam on -mean_N Q(s, mu(s)) through the updated critic (inverting gradients optional)
        targets: theta' <- theta' + tau (theta - theta')
    """
    L = actor.shape[0]
    N = idx.shape[1] // n_updates
    f = F32
    S = np.empty((ds, N), f)
    S2 = np.empty((ds, N), f)
    A = np.empty((da, N), f)
    R = np.empty(N, f)
    D = np.empty(N, f)
    X1 = np.empty((h1, N), f)
    G1 = np.empty((h1, N), f)
    X2 = np.empty((h2, N), f)
    G2 = np.empty((h2, N), f)
    X3 = np.empty((da, N), f)
    API = np.empty((da, N), f)
    Z1 = np.empty((c1, N), f)
    H1 = np.empty((c1, N), f)
    Z2 = np.empty((c2, N), f)
    H2 = np.empty((c2, N), f)
    Q = np.empty(N, f)
    Y = np.empty(N, f)
    DQ = np.empty((1, N), f)
    DZ2 = np.empty((c2, N), f)
    DZ1 = np.empty((c1, N), f)
    DX3 = np.empty((da, N), f)
    DX2 = np.empty((h2, N), f)
    DX1 = np.empty((h1, N), f)
    gc = np.empty(critic.shape[1], f)
    ga = np.empty(actor.shape[1], f)
    fgamma, ftau, fl2x2 = f(gamma), f(tau), f(2.0 * l2)
    b1c, fb2, b2c, feps = f(1.0 - beta1), f(beta2), f(1.0 - beta2), f(eps)
    two_over_n, m_one_over_n = f(2.0 / N), f(-1.0 / N)
    lo, hi, span = f(inv_lo), f(inv_hi), f(inv_hi - inv_lo)
    # critic offsets (internal layout)
    cW2 = (ds + 1) * c1
    cWa = cW2 + c1 * c2
    cb2 = cWa + da * c2
    cW3 = cb2 + c2
    cb3 = cW3 + c2
    # actor offsets
    aW2 = (ds + 1) * h1
    ab2 = aW2 + h1 * h2
    aW3 = ab2 + h2
    ab3 = aW3 + h2 * da
    # replay row columns: s | a | r | s' | goal
    cR, cS2, cD = ds + da, ds + da + 1, 2 * ds + da + 1

    for l in range(L):
        th_a, th_c, ta, tc = actor[l], critic[l], actor_t[l], critic_t[l]
        buf = buffer[l]
        for k in range(n_updates):
            t = t0 + k + 1
            lr_ct = f(lr_c / (1.0 - beta1**t))
            lr_at = f(lr_a / (1.0 - beta1**t))
            bc2_sqrt = f((1.0 - beta2**t) ** 0.5)
            for n in range(N):  # gather the minibatch, samples innermost
                i = idx[l, k * N + n]
                for q in range(ds):
                    S[q, n] = buf[i, q]
                    S2[q, n] = buf[i, cS2 + q]
                for j in range(da):
                    A[j, n] = buf[i, ds + j]
                R[n] = buf[i, cR]
                D[n] = buf[i, cD]
            # target y = r + gamma Q'(s', mu'(s'))
            _actor_forward(ta, S2, X1, G1, X2, G2, X3, API, h1, h2, N, act_kind, out_kind, ds, da)
            _critic_hidden(tc, S2, API, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da)
            _critic_out(tc, H2, Y, c1, c2, N, ds, da)
            for n in range(N):
                qn = Y[n] * (_ONE - D[n]) if terminal_mask else Y[n]
                Y[n] = R[n] + fgamma * qn
            # critic step
            _critic_hidden(th_c, S, A, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da)
            _critic_out(th_c, H2, Q, c1, c2, N, ds, da)
            for n in range(N):
                DQ[0, n] = (Q[n] - Y[n]) * two_over_n  # dL/dq
            for kk in range(c2):
                w3 = th_c[cW3 + kk]
                for n in range(N):
                    h = H2[kk, n]
                    DZ2[kk, n] = (DQ[0, n] * w3) * (_ONE - h * h)
            _back_dense(th_c, cW2, DZ2, c1, c2, DZ1, N)
            _back_act_rows(DZ1, Z1, c1, N, act_kind)
            _grad_dense(gc, 0, ds * c1, S, DZ1, ds, c1, N)
            _grad_dense(gc, cW2, cb2, H1, DZ2, c1, c2, N)
            for j in range(da):  # dWa, summed sample after sample
                for kk in range(c2):
                    s = _ZERO
                    for n in range(N):
                        s += A[j, n] * DZ2[kk, n]
                    gc[cWa + j * c2 + kk] = s
            for kk in range(c2):  # the L2 term on W2 and b2 only
                gc[cb2 + kk] += fl2x2 * th_c[cb2 + kk]
            for p in range(cW2, cWa):
                gc[p] += fl2x2 * th_c[p]
            _grad_dense(gc, cW3, cb3, H2, DQ, c2, 1, N)
            _adam(th_c, gc, m_c[l], v_c[l], lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
            # actor step: ascend Q(s, mu(s)) through the updated critic
            _actor_forward(th_a, S, X1, G1, X2, G2, X3, API, h1, h2, N, act_kind, out_kind, ds, da)
            _critic_hidden(th_c, S, API, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da)
            for j in range(da):
                for n in range(N):
                    DX3[j, n] = _ZERO
                for kk in range(c2):
                    w = th_c[cW3 + kk] * th_c[cWa + j * c2 + kk]
                    for n in range(N):
                        h = H2[kk, n]
                        DX3[j, n] += (_ONE - h * h) * w  # dQ/da_j
                for n in range(N):
                    dqa = DX3[j, n]
                    a_jn = API[j, n]
                    if invert:  # Hausknecht & Stone: scale by the room left towards the bound it pushes to
                        dqa = dqa * (hi - a_jn) / span if dqa > _ZERO else dqa * (a_jn - lo) / span
                    dx = dqa * m_one_over_n
                    if out_kind == OUT_TANH:
                        dx = dx * (_ONE - a_jn * a_jn)
                    DX3[j, n] = dx
            for kk in range(h2):
                for n in range(N):
                    g = G2[kk, n]
                    d = DX3[0, n] * th_a[aW3 + kk * da]  # the first action's term alone: one action is as before
                    for j in range(1, da):
                        d += DX3[j, n] * th_a[aW3 + kk * da + j]
                    DX2[kk, n] = d * (_ONE - g * g)
            _back_dense(th_a, aW2, DX2, h1, h2, DX1, N)
            _back_act_rows(DX1, X1, h1, N, act_kind)
            _grad_dense(ga, 0, ds * h1, S, DX1, ds, h1, N)
            _grad_dense(ga, aW2, ab2, G1, DX2, h1, h2, N)
            _grad_dense(ga, aW3, ab3, G2, DX3, h2, da, N)
            _adam(th_a, ga, m_a[l], v_a[l], lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
            _lerp(ta, th_a, ftau)
            _lerp(tc, th_c, ftau)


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
            buf[j] = z if z > _ZERO else _ZERO
        else:
            buf[j] = _softplus(z)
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


@njit(cache=True, inline="always", error_model="numpy")
def mc_dynamics(p, v, a):
    """One transition of the paper's mountain car (spec §1) for one row: returns (p', v', goal)."""
    f = min(max(a, -1.0), 1.0)  # clipping for the dynamics only
    v = min(max(v + E.POWER * f - E.GRAVITY * math.cos(3.0 * p), -E.MAX_SPEED), E.MAX_SPEED)
    p = p + v  # uses the new velocity
    if p <= E.PAPER_LEFT_WALL:  # inelastic whatever the sign of v
        p = E.PAPER_LEFT_WALL
        v = 0.0
    return p, v, p >= E.GOAL_POSITION


@njit(cache=True, error_model="numpy")
def mc_step_rows(p, v, a, goal):
    """:func:`mc_dynamics` on every row, in place (``p, v`` float64 ``[n]``; ``goal`` bool ``[n]``)."""
    for r in range(p.shape[0]):
        p[r], v[r], goal[r] = mc_dynamics(p[r], v[r], a[r])


@njit(cache=True, error_model="numpy")
def mc_rollout(theta, p0, h1, h2, act_kind, out_kind, gamma, max_steps, saturation):
    """One noise-free episode per actor on the paper's car from position ``p0[r]`` (v = 0), to its end.

    Exactly :func:`acvsdps.rollout.rollout` with :func:`policy_actions` on :class:`acvsdps.env.MountainCar`
    (tested bit for bit), without a Python iteration per step.  Returns ``length, episode_return,
    discounted_return, reached_goal, abs_action_sum, saturated_count``.
    """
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
            x[0], x[1] = F32(p + E.PAPER_OBS_SHIFT), F32(v * E.PAPER_OBS_VSCALE)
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
    """Compile (or load from the on-disk cache) every kernel once, on tiny inputs."""
    f = np.float32
    for act in (RELU, SOFTPLUS):
        for out in (OUT_TANH, OUT_LINEAR):
            a = np.zeros((1, 51), f)
            c = np.zeros((1, 2 * 20 + 20 + 200 + 10 + 10 + 10 + 1), f)
            buf = np.zeros((1, 4, 7), f)
            ddpg_update(a, c, a.copy(), c.copy(), a.copy(), a.copy(), c.copy(), c.copy(), 0, 1, buf, np.zeros((1, 8), np.int64),
                        5, 5, 20, 10, act, out, act == SOFTPLUS, -1.2, 1.2, False, 0.99, 0.001, 0.0064, 0.01, 0.005,
                        0.9, 0.999, 1e-8, 2, 1)  # fmt: skip
            policy_actions(a, np.zeros((1, 2)), 5, 5, act, out, 1)
            mc_rollout(a, np.full(1, -0.5), 5, 5, act, out, 0.99, 2, 0.99)
