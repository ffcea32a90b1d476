"""TD3's update as a numba kernel composed of :mod:`acvsdps.numerics.blocks` (gather, forward, critic step, policy
gradient, Adam, Polyak), in its conventions: one learner at a time, float32, a fixed summation order (a learner's numbers
depend neither on the learners beside it nor on the CPU's vector width): the update's arithmetic written once for speed."""

from __future__ import annotations

import numpy as np
from numba import njit

from acvsdps.numerics.blocks import BN_OFF, T_IN, T_OUT, T_ROW, batch_scratch, critic_grad, dpg_grad, forward, gather, no_norm, scratch
from acvsdps.numerics.kernels import F32, ONE, ZERO, adam, polyak


@njit(cache=True, error_model="numpy")
def td3_update(
    actor, critic1, critic2, actor_t, critic1_t, critic2_t, m_a, v_a, m_c1, v_c1, m_c2, v_c2, t0, n_updates, buffer, idx, noise,
    Ta, Tc, terminal_mask, gamma, tau, lr_a, lr_c, beta1, beta2, eps, policy_noise, noise_clip, policy_delay,
):  # fmt: skip
    """``n_updates`` TD3 updates (the update of :mod:`acvsdps.algos.td3.backend`) for every learner ``l``, the k-th
    being its update ``u = t0 + k + 1`` (``total_it``: the critics' Adam step ``u``, the actor's ``u // policy_delay``
    when ``u % policy_delay == 0``).  ``Ta``, ``Tc``: the actor's and each critic's tables
    (:func:`acvsdps.numerics.blocks.table`).  Update ``k`` of learner ``l`` takes the minibatch
    ``buffer[l, idx[l, kN:(k+1)N]]`` (rows ``s | a | r | s' | d``) and the normals ``noise[l, k N da : (k+1) N da]``
    (sample ``n``, action ``j`` at ``(k N + n) da + j``: ``torch.randn_like(action)``'s layout)."""
    L = actor.shape[0]
    N = idx.shape[1] // n_updates
    ds, da = Ta[0, T_IN], Ta[Ta.shape[0] - 1, T_OUT]
    f = F32
    S, S2, W, V = batch_scratch(ds, da, N, 4, 3)
    A, A2, API, DA = W[0], W[1], W[2], W[3]  # the minibatch's actions, a', mu(s), dQ1/da
    R, Dn, Y = V[0], V[1], V[2]  # rewards, done flags, targets
    Za, Ha, Da = scratch(Ta, N)
    Zc, Hc, Dc = scratch(Tc, N)
    e0, e1 = np.empty(0, f), np.empty((0, 0), f)  # no batch normalization
    none = no_norm()
    gc = np.empty(critic1.shape[1], f)
    ga = np.empty(actor.shape[1], f)
    fgamma, ftau = f(gamma), f(tau)
    b1c, fb2, b2c, feps = f(1.0 - beta1), f(beta2), f(1.0 - beta2), f(eps)
    two_over_n, m_one_over_n = f(2.0 / N), f(-1.0 / N)
    fpn, fclip = f(policy_noise), f(noise_clip)
    qa, qc = Ta[Ta.shape[0] - 1, T_ROW], Tc[Tc.shape[0] - 1, T_ROW]
    na, nc = Ta.shape[0], Tc.shape[0]

    for l in range(L):
        th_a, th_c1, th_c2, ta, tc1, tc2 = actor[l], critic1[l], critic2[l], actor_t[l], critic1_t[l], critic2_t[l]
        buf = buffer[l]
        for k in range(n_updates):
            u = t0 + k + 1  # the learner's total_it
            lr_ct = f(lr_c / (1.0 - beta1**u))
            bc2_sqrt = f((1.0 - beta2**u) ** 0.5)
            gather(buf, idx, l, k, N, S, A, R, Dn, S2)
            # target policy smoothing: a' = clip(mu'(s') + clip(policy_noise eps, -c, c), -1, 1)
            forward(ta, Ta, S2, S2, Za, Ha, N, na, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            base = k * N * da
            for j in range(da):
                for n in range(N):
                    e = min(max(fpn * noise[l, base + n * da + j], -fclip), fclip)
                    A2[j, n] = min(max(Ha[qa + j, n] + e, -ONE), ONE)
            # clipped double-Q target y = r + gamma (1 - d) min(Q1', Q2')
            forward(tc1, Tc, S2, A2, Zc, Hc, N, nc, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            for n in range(N):
                Y[n] = Hc[qc, n]
            forward(tc2, Tc, S2, A2, Zc, Hc, N, nc, e0, e0, e1, e0, BN_OFF, ZERO, ZERO)
            for n in range(N):
                qn = min(Y[n], Hc[qc, n])
                if terminal_mask:
                    qn = qn * (ONE - Dn[n])
                Y[n] = R[n] + fgamma * qn
            # both critics, each on its own MSE (the sum's gradient splits: their parameters are disjoint)
            for th_c, m_c, v_c in ((th_c1, m_c1[l], v_c1[l]), (th_c2, m_c2[l], v_c2[l])):
                critic_grad(th_c, Tc, S, A, Y, Zc, Hc, Dc, gc, N, two_over_n, ZERO, none, BN_OFF, ZERO, ZERO)
                adam(th_c, gc, m_c, v_c, lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
            if u % policy_delay != 0:
                continue
            # delayed actor step: ascend Q1(s, mu(s)) through the updated critic 1, Adam step u // policy_delay
            ta_step = u // policy_delay
            lr_at = f(lr_a / (1.0 - beta1**ta_step))
            bc2a_sqrt = f((1.0 - beta2**ta_step) ** 0.5)
            dpg_grad(th_a, Ta, th_c1, Tc, S, Za, Ha, Da, Zc, Hc, Dc, API, DA, ga, N, False, -ONE, ONE, m_one_over_n, none, none, BN_OFF, ZERO, ZERO)
            adam(th_a, ga, m_a[l], v_a[l], lr_at, b1c, fb2, b2c, bc2a_sqrt, feps)
            # the soft target updates, only on the delayed updates (TD3.py:148-152)
            polyak(tc1, th_c1, ftau)
            polyak(tc2, th_c2, ftau)
            polyak(ta, th_a, ftau)
