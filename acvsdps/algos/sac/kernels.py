"""SAC's update and its policy's sample as numba kernels, composed of the building blocks of
:mod:`acvsdps.numerics.kernels` (dense forward and backward, the controller, the critic's layers, the
fixed-order sums, Adam, Polyak averaging, the rational tanh, softplus), plus the per-element pieces of
a tanh-squashed Gaussian written here (the clipped log-std, ``exp``, the log-density with the tanh correction).

The conventions are those of :mod:`acvsdps.numerics.kernels`: one learner at a time, samples innermost,
activations ``[features, samples]``, float32, a fixed summation order (so a learner's numbers do not
depend on the learners beside it, nor on the CPU's vector width).

The policy (one trunk, two heads, as Stable-Baselines3's ``sac/policies.py`` Actor and softlearning's
Gaussian policy): the controller preset with a linear output gives the mean ``m(s)``; a linear log-std
head from its second hidden layer gives ``l(s)``, clipped to ``[lo, hi]``; ``u = m + exp(l) eps``,
``a = tanh(u)``, and

    log pi(a|s) = sum_j [ -eps_j^2 / 2 - l_j - log(2 pi) / 2 - 2 (log 2 - u_j - softplus(-2 u_j)) ]

(the Gaussian's log-density at ``u``, whose standardised value is ``eps``, less ``log(1 - tanh(u)^2)`` in
the numerically stable form of TensorFlow Probability's Tanh bijector, which softlearning's policies use).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from acvsdps.numerics.blocks import (
    BN_OFF,
    T_ACT,
    T_B,
    T_IN,
    T_OUT,
    T_ROW,
    T_W,
    action_grad,
    back_act,
    back_dense,
    backward,
    batch_scratch,
    critic_grad,
    dense,
    forward,
    gather,
    grad_dense,
    no_norm,
    scratch,
)  # fmt: skip
from acvsdps.numerics.kernels import F32, ONE, ZERO, adam, policy_row, polyak, rowsum, softplus, tanh32

HALF = F32(0.5)
TWO = F32(2.0)
LOG2 = F32(math.log(2.0))
HALF_LOG_2PI = F32(0.5 * math.log(2.0 * math.pi))


@njit(cache=True, inline="always", error_model="numpy")
def clip(x, lo, hi):
    """``x`` clipped to ``[lo, hi]`` (torch.clamp)."""
    return min(max(x, lo), hi)


@njit(cache=True, inline="always", error_model="numpy")
def exp32(x):
    """float32 ``e^x`` (through the double-precision exp, rounded once: deterministic on every CPU)."""
    return F32(math.exp(x))


@njit(cache=True, inline="always", error_model="numpy")
def log_tanh_jacobian(u):
    """``log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))``, stable for any ``u`` (TFP's Tanh bijector)."""
    return TWO * (LOG2 - u - softplus(-TWO * u))


@njit(cache=True, inline="always", error_model="numpy")
def squashed_sample(M, LSR, EPS, LS, SIG, U, A, LOGP, da, N, lo, hi):
    """From the mean ``M [da, N]`` and the raw log-std ``LSR [da, N]``: the clipped log-std ``LS``, ``SIG = exp(LS)``,
    ``U = M + SIG EPS``, the action ``A = tanh(U)`` and ``LOGP [N]`` = log pi(A|s) (the module's formula, summed
    over the action dimensions in order)."""
    for n in range(N):
        LOGP[n] = ZERO
    for j in range(da):
        for n in range(N):
            ls = clip(LSR[j, n], lo, hi)
            sig = exp32(ls)
            e = EPS[j, n]
            u = M[j, n] + sig * e
            LS[j, n] = ls
            SIG[j, n] = sig
            U[j, n] = u
            A[j, n] = tanh32(u)
            LOGP[n] += ((-HALF * e * e - ls) - HALF_LOG_2PI) - log_tanh_jacobian(u)


@njit(cache=True, error_model="numpy")
def policy_grad(th_a, th_h, Ta, S, Za, Ha, Da, Q1, Q2, DQA1, DQA2, API, LSR, SIG, E1, DM, DLS, ga, gh, alpha, h, rh, N, lo, hi):
    """The gradients ``ga`` (the controller) and ``gh`` (the log-std head on its last hidden layer, rows ``rh..rh+h``)
    of the policy's loss ``mean_N (alpha log pi(a|s) - min(Q1, Q2)(s, a))`` at the reparameterised ``a = API``, from the
    critics' values ``Q1``, ``Q2 [N]`` and action gradients ``DQA1``, ``DQA2`` there (the forward pass ``Za``, ``Ha``)."""
    out, da = Ta.shape[0] - 1, DM.shape[0]
    inv_n, m_inv_n = F32(1.0 / N), F32(-1.0 / N)
    a_over_n = alpha * inv_n
    for j in range(da):
        for n in range(N):
            dqa = DQA1[j, n] if Q1[n] <= Q2[n] else DQA2[j, n]  # the smaller critic's (torch.min: the first on a tie)
            a_jn = API[j, n]
            # d/du of -Q/N through a = tanh(u), and of alpha logp / N: d logp/du = 2 tanh(u)
            du = (dqa * m_inv_n) * (ONE - a_jn * a_jn) + a_over_n * (TWO * a_jn)
            DM[j, n] = du
            lsr = LSR[j, n]
            # d/dl: through u = m + e^l eps, and logp's -l; zero where the clip holds it
            DLS[j, n] = (du * SIG[j, n] * E1[j, n] - a_over_n) if (lsr >= lo and lsr <= hi) else ZERO
    # the two heads' gradients, then back into the trunk's last hidden layer through both
    grad_dense(ga, Ta[out, T_W], Ta[out, T_B], Ha, rh, DM, 0, h, da, N)
    grad_dense(gh, 0, h * da, Ha, rh, DLS, 0, h, da, N)
    back_dense(th_a, Ta[out, T_W], DM, 0, h, da, Da, rh, N, False)
    back_dense(th_h, 0, DLS, 0, h, da, Da, rh, N, True)
    back_act(Da, Za, Ha, rh, h, N, Ta[out - 1, T_ACT])
    backward(th_a, Ta, S, S, Za, Ha, Da, ga, N, out - 1, np.empty(0, F32), np.empty((0, 0), F32), np.empty(0, F32), np.empty(0, F32), False)


@njit(cache=True, error_model="numpy")
def sac_update(
    actor, head, critic, critic_t, log_alpha, m_a, v_a, m_h, v_h, m_c, v_c, m_al, v_al, t0, n_updates, buffer, idx, eps,
    Ta, Tc, terminal_mask, gamma, tau, target_every, lr_a, lr_c, lr_al, beta1, beta2, adam_eps, ls_lo, ls_hi, target_entropy,
):  # fmt: skip
    """``n_updates`` SAC updates for every learner ``l``, the k-th with Adam step ``t0 + k + 1`` (every optimiser),
    in the order of Stable-Baselines3 2.9.2 ``sac/sac.py`` ``SAC.train`` (lines 229-296).

    ``actor [L, P]``: the controller (internal layout, table ``Ta`` with a linear output: the pre-squash mean);
    ``head [L, h da + da]``: the log-std head on its last hidden layer (``W [h, da]``, ``b [da]``); ``critic``,
    ``critic_t [L, 2 Pc]``: critic 1 then critic 2 (each of table ``Tc``); ``log_alpha [L, 1]``.  Update ``k`` of
    learner ``l`` uses the minibatch ``buffer[l, idx[l, kN:(k+1)N]]`` and the ``2 N da`` standard normals
    ``eps[l, 2kNda : 2(k+1)Nda]``: the first ``N da`` for ``a ~ pi(s)`` (sample ``n``, dimension ``j`` at ``n da + j``),
    the next for ``a' ~ pi(s')``.  Then, with ``alpha = exp(log_alpha)`` before this update's temperature step
    (SB3 line 238)::

        temperature: Adam on -mean_N log_alpha (log pi(a|s) + target_entropy)              (lines 240-252)
        y      = r + gamma (1 - done) (min_i Q_i'(s', a') - alpha log pi(a'|s'))          (lines 254-263)
        critics: Adam on 0.5 sum_i mean_N (Q_i(s, a_buffer) - y)^2                       (lines 267-277)
        policy : Adam on mean_N (alpha log pi(a|s) - min_i Q_i(s, a)), a reparameterised,
                 through the critics as they are after their step                         (lines 282-290)
        targets: theta_i' <- theta_i' + tau (theta_i - theta_i') after update t when (t - 1) % target_every == 0
    """
    L = actor.shape[0]
    N = idx.shape[1] // n_updates
    Pc = critic.shape[1] // 2
    out = Ta.shape[0] - 1
    ds, da, h = Ta[0, T_IN], Ta[out, T_OUT], Ta[out, T_IN]
    rh, qa, qc, nc = Ta[out - 1, T_ROW] if out > 0 else 0, Ta[out, T_ROW], Tc[Tc.shape[0] - 1, T_ROW], Tc.shape[0]
    f = F32
    S, S2, W, V = batch_scratch(ds, da, N, 19, 6)
    A, E1, E2 = W[0], W[1], W[2]  # the minibatch's actions; the eps of a ~ pi(s) and of a' ~ pi(s')
    M, LSR, LS, SIG, U, API = W[3], W[4], W[5], W[6], W[7], W[8]  # the policy at s: mean, log std (raw, clipped), std, u, a
    Mn, LSRn, LSn, SIGn, Un, An = W[9], W[10], W[11], W[12], W[13], W[14]  # the same at s' (the target)
    DQA1, DQA2, DM, DLS = W[15], W[16], W[17], W[18]  # dQ_i/da; the policy loss's gradients in its mean and log std
    R, Dn, Y, Q1, LOGP, LOGPn = V[0], V[1], V[2], V[3], V[4], V[5]  # rewards, done flags, targets, Q1, log pi(a|s), log pi(a'|s')
    Za, Ha, Da = scratch(Ta, N)  # the policy at s (kept for its backward pass)
    Zn, Hn, _ = scratch(Ta, N)  # the policy at s' (the target)
    Zc, Hc, Dc = scratch(Tc, N)
    TMP = np.empty((1, N), f)
    e0, e1 = np.empty(0, f), np.empty((0, 0), f)  # no batch normalization
    none = no_norm()
    gc = np.empty(critic.shape[1], f)
    ga = np.empty(actor.shape[1], f)
    gh, gal = np.empty(head.shape[1], f), np.empty(1, f)
    fgamma, ftau, fte = f(gamma), f(tau), f(target_entropy)
    lo, hi = f(ls_lo), f(ls_hi)
    b1c, fb2, b2c, feps = f(1.0 - beta1), f(beta2), f(1.0 - beta2), f(adam_eps)
    inv_n = f(1.0 / N)
    fN = f(N)
    twoNda = 2 * N * da

    for l in range(L):
        th_a, th_h, th_c, tc = actor[l], head[l], critic[l], critic_t[l]
        th_c1, th_c2, tc1, tc2 = th_c[:Pc], th_c[Pc:], tc[:Pc], tc[Pc:]
        gc1, gc2 = gc[:Pc], gc[Pc:]
        buf = buffer[l]
        for k in range(n_updates):
            t = t0 + k + 1
            bc1 = 1.0 - beta1**t
            lr_at, lr_ct, lr_alt = f(lr_a / bc1), f(lr_c / bc1), f(lr_al / bc1)
            bc2_sqrt = f((1.0 - beta2**t) ** 0.5)
            gather(buf, idx, l, k, N, S, A, R, Dn, S2)
            for n in range(N):  # the update's normals, samples innermost
                for j in range(da):
                    E1[j, n] = f(eps[l, k * twoNda + n * da + j])
                    E2[j, n] = f(eps[l, k * twoNda + N * da + n * da + j])
            # a ~ pi(s) and its log-probability (SB3 line 230)
            policy_sample(th_a, th_h, Ta, S, Za, Ha, M, LSR, E1, LS, SIG, U, API, LOGP, h, rh, qa, N, lo, hi)
            alpha = f(math.exp(log_alpha[l, 0]))  # before this update's temperature step (line 238)
            # temperature: d/d log_alpha of -mean(log_alpha (logp + target_entropy)) = -mean(logp + target_entropy)
            for n in range(N):
                TMP[0, n] = LOGP[n] + fte
            gal[0] = -(rowsum(TMP, 0, N) / fN)
            adam(log_alpha[l], gal, m_al[l], v_al[l], lr_alt, b1c, fb2, b2c, bc2_sqrt, feps)
            # target: a' ~ pi(s'), y = r + gamma (1 - d) (min(Q1', Q2') - alpha log pi(a'|s'))
            policy_sample(th_a, th_h, Ta, S2, Zn, Hn, Mn, LSRn, E2, LSn, SIGn, Un, An, LOGPn, h, rh, qa, N, lo, hi)
            forward(tc1, Tc, S2, An, Zc, Hc, N, nc, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            for n in range(N):
                Q1[n] = Hc[qc, n]
            forward(tc2, Tc, S2, An, Zc, Hc, N, nc, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            for n in range(N):
                v = min(Q1[n], Hc[qc, n]) - alpha * LOGPn[n]
                if terminal_mask:
                    v = v * (ONE - Dn[n])
                Y[n] = R[n] + fgamma * v
            # critics: 0.5 sum_i mean (Q_i - y)^2, dL/dQ_i = (Q_i - y) / N; one Adam over both
            critic_grad(th_c1, Tc, S, A, Y, Zc, Hc, Dc, gc1, N, inv_n, ZERO, none, BN_OFF, ZERO, ZERO)
            critic_grad(th_c2, Tc, S, A, Y, Zc, Hc, Dc, gc2, N, inv_n, ZERO, none, BN_OFF, ZERO, ZERO)
            adam(th_c, gc, m_c[l], v_c[l], lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
            # policy: mean(alpha logp(a|s) - min(Q1, Q2)(s, a)) through the updated critics
            forward(th_c1, Tc, S, API, Zc, Hc, N, nc, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            for n in range(N):
                Q1[n] = Hc[qc, n]
            action_grad(th_c1, Tc, Zc, Hc, Dc, DQA1, N)
            forward(th_c2, Tc, S, API, Zc, Hc, N, nc, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            action_grad(th_c2, Tc, Zc, Hc, Dc, DQA2, N)
            policy_grad(th_a, th_h, Ta, S, Za, Ha, Da, Q1, Hc[qc], DQA1, DQA2, API, LSR, SIG, E1, DM, DLS, ga, gh, alpha, h, rh, N, lo, hi)
            adam(th_a, ga, m_a[l], v_a[l], lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
            adam(th_h, gh, m_h[l], v_h[l], lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
            if (t - 1) % target_every == 0:  # softlearning sac.py: iteration % target_update_interval == 0
                polyak(tc, th_c, ftau)


@njit(cache=True, inline="always", error_model="numpy")
def policy_sample(th_a, th_h, Ta, S, Z, H, M, LSR, E, LS, SIG, U, A, LOGP, h, rh, qa, N, lo, hi):
    """The policy at the states ``S``: the controller's forward pass (``Z``, ``H`` kept), its mean ``M``, the log-std
    head on its last hidden layer (rows ``rh..rh+h``), and :func:`squashed_sample`'s action ``A`` and ``LOGP``."""
    da = M.shape[0]
    forward(th_a, Ta, S, S, Z, H, N, Ta.shape[0], np.empty(0, F32), np.empty(0, F32), np.empty((0, 0), F32), np.empty(0, F32), BN_OFF, ZERO, ZERO)
    for j in range(da):
        for n in range(N):
            M[j, n] = H[qa + j, n]
    dense(th_h, 0, h * da, H, rh, h, da, LSR, 0, N)
    squashed_sample(M, LSR, E, LS, SIG, U, A, LOGP, da, N, lo, hi)


@njit(cache=True, error_model="numpy")
def sac_sample(actor, head, obs, eps, T, ls_lo, ls_hi):
    """The action sent ``[L, da]`` (float64) of each learner's policy for its observation ``obs [L, ds]`` and
    standard normals ``eps [L, da]``: ``tanh(m(s) + exp(clip(l(s))) eps)``.  The mean is the controller's output
    (table ``T``, a linear output) computed exactly as :func:`acvsdps.numerics.kernels.policy_actions` computes it,
    so ``eps = 0`` gives the noise-free action bit for bit."""
    L, ds = obs.shape
    out_l = T.shape[0] - 1
    da, h, rh = T[out_l, T_OUT], T[out_l, T_IN], T[out_l - 1, T_ROW]
    out = np.empty((L, da))
    buf = np.empty(T[out_l, T_ROW] + da, F32)
    x = np.empty(ds, F32)
    y = np.empty(da, F32)
    lo, hi = F32(ls_lo), F32(ls_hi)
    for r in range(L):
        for i in range(ds):
            x[i] = F32(obs[r, i])
        policy_row(actor[r], x, T, buf, y)  # y: the mean; buf[rh:rh + h]: the last hidden layer
        th = head[r]
        for j in range(da):
            ls = th[h * da + j]
            for kk in range(h):
                ls += th[kk * da + j] * buf[rh + kk]
            out[r, j] = tanh32(y[j] + exp32(clip(ls, lo, hi)) * F32(eps[r, j]))
    return out
