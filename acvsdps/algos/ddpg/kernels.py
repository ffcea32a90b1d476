"""DDPG's update as a numba kernel (spec §3), composed of the building blocks of :mod:`acvsdps.numerics.kernels`
(dense forward and backward, the critic's layers, the fixed-order sums, Adam or SGD, Polyak averaging,
the rational tanh): the algorithm's arithmetic, written once for the numba engine; :func:`ddpg_bn_update`, the
same update with batch normalization (``batch_norm=true``, of the normalisation's building blocks there too).

The conventions are those of :mod:`acvsdps.numerics.kernels`: one learner at a time, samples innermost,
activations ``[features, samples]``, float32, a fixed summation order (so a learner's numbers do not
depend on the learners beside it, nor on the CPU's vector width).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from acvsdps.numerics.kernels import (
    F32,
    ONE,
    OUT_LINEAR,
    OUT_TANH,
    RELU,
    SOFTPLUS,
    ZERO,
    actor_forward,
    actor_forward_bn,
    adam,
    back_act_rows,
    back_dense,
    bn_back,
    critic_hidden,  # fmt: skip
    critic_hidden_bn,
    critic_out,
    fold_bn_actor,
    grad_dense,
    polyak,
    sgd,
)


@njit(cache=True, error_model="numpy")
def ddpg_update(
    actor, critic, actor_t, critic_t, m_a, v_a, m_c, v_c, t0, n_updates, buffer, idx,
    h1, h2, c1, c2, act_kind, out_kind, invert, inv_lo, inv_hi, terminal_mask,
    gamma, tau, l2, lr_a, lr_c, beta1, beta2, eps, use_sgd, update_actor, ds, da,
):  # fmt: skip
    """``n_updates`` full DDPG updates (spec §3) for every learner ``l``, the k-th with Adam step ``t0 + k + 1``
    (``use_sgd``: plain SGD steps ``theta -= lr grad`` instead, the moments untouched: ``optimizer=sgd``;
    ``update_actor`` false: the critic's step and its target's only, the actor left to a gradient-free search,
    ``actor_update=cem``, :mod:`acvsdps.algos.ddpg.actor_search`).

    States have ``ds`` dimensions and actions ``da`` (2 and 1 on the mountain car); a replay row is
    ``s (ds) | a (da) | r | s' (ds) | goal``.  Update ``k`` of learner ``l`` uses the minibatch ``buffer[l, idx[l, kN:(k+1)N]]``
    (``N = idx.shape[1] // n_updates``; the indices are drawn by the algorithm), then

        y      = r + gamma Q'(s', mu'(s'))                  (times 1 - goal with the terminal mask)
        critic : Adam (or SGD) on  mean_N (Q(s,a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        actor  : Adam (or SGD) on -mean_N Q(s, mu(s)) through the updated critic (inverting gradients optional)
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
    flr_c, flr_a = f(lr_c), f(lr_a)  # SGD's step sizes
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
            actor_forward(ta, S2, X1, G1, X2, G2, X3, API, h1, h2, N, act_kind, out_kind, ds, da)
            critic_hidden(tc, S2, API, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da)
            critic_out(tc, H2, Y, c1, c2, N, ds, da)
            for n in range(N):
                qn = Y[n] * (ONE - D[n]) if terminal_mask else Y[n]
                Y[n] = R[n] + fgamma * qn
            # critic step
            critic_hidden(th_c, S, A, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da)
            critic_out(th_c, H2, Q, c1, c2, N, ds, da)
            for n in range(N):
                DQ[0, n] = (Q[n] - Y[n]) * two_over_n  # dL/dq
            for kk in range(c2):
                w3 = th_c[cW3 + kk]
                for n in range(N):
                    h = H2[kk, n]
                    DZ2[kk, n] = (DQ[0, n] * w3) * (ONE - h * h)
            back_dense(th_c, cW2, DZ2, c1, c2, DZ1, N)
            back_act_rows(DZ1, Z1, c1, N, act_kind)
            grad_dense(gc, 0, ds * c1, S, DZ1, ds, c1, N)
            grad_dense(gc, cW2, cb2, H1, DZ2, c1, c2, N)
            for j in range(da):  # dWa, summed sample after sample
                for kk in range(c2):
                    s = ZERO
                    for n in range(N):
                        s += A[j, n] * DZ2[kk, n]
                    gc[cWa + j * c2 + kk] = s
            for kk in range(c2):  # the L2 term on W2 and b2 only
                gc[cb2 + kk] += fl2x2 * th_c[cb2 + kk]
            for p in range(cW2, cWa):
                gc[p] += fl2x2 * th_c[p]
            grad_dense(gc, cW3, cb3, H2, DQ, c2, 1, N)
            if use_sgd:
                sgd(th_c, gc, flr_c)
            else:
                adam(th_c, gc, m_c[l], v_c[l], lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
            polyak(tc, th_c, ftau)  # (the actor step below reads the updated critic, not its target: the order of the two soft updates is free)
            if update_actor:
                # actor step: ascend Q(s, mu(s)) through the updated critic
                actor_forward(th_a, S, X1, G1, X2, G2, X3, API, h1, h2, N, act_kind, out_kind, ds, da)
                critic_hidden(th_c, S, API, Z1, H1, Z2, H2, c1, c2, N, act_kind, ds, da)
                for j in range(da):
                    for n in range(N):
                        DX3[j, n] = ZERO
                    for kk in range(c2):
                        w = th_c[cW3 + kk] * th_c[cWa + j * c2 + kk]
                        for n in range(N):
                            h = H2[kk, n]
                            DX3[j, n] += (ONE - h * h) * w  # dQ/da_j
                    for n in range(N):
                        dqa = DX3[j, n]
                        a_jn = API[j, n]
                        if invert:  # Hausknecht & Stone: scale by the room left towards the bound it pushes to
                            dqa = dqa * (hi - a_jn) / span if dqa > ZERO else dqa * (a_jn - lo) / span
                        dx = dqa * m_one_over_n
                        if out_kind == OUT_TANH:
                            dx = dx * (ONE - a_jn * a_jn)
                        DX3[j, n] = dx
                for kk in range(h2):
                    for n in range(N):
                        g = G2[kk, n]
                        d = DX3[0, n] * th_a[aW3 + kk * da]  # the first action's term alone: one action is as before
                        for j in range(1, da):
                            d += DX3[j, n] * th_a[aW3 + kk * da + j]
                        DX2[kk, n] = d * (ONE - g * g)
                back_dense(th_a, aW2, DX2, h1, h2, DX1, N)
                back_act_rows(DX1, X1, h1, N, act_kind)
                grad_dense(ga, 0, ds * h1, S, DX1, ds, h1, N)
                grad_dense(ga, aW2, ab2, G1, DX2, h1, h2, N)
                grad_dense(ga, aW3, ab3, G2, DX3, h2, da, N)
                if use_sgd:
                    sgd(th_a, ga, flr_a)
                else:
                    adam(th_a, ga, m_a[l], v_a[l], lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
                polyak(ta, th_a, ftau)


@njit(cache=True, error_model="numpy")
def ddpg_bn_update(
    actor, critic, actor_t, critic_t, m_a, v_a, m_c, v_c, bn_a, bn_c, bn_at, bn_ct, st_a, st_c, st_at, st_ct, mb_a, vb_a, mb_c, vb_c,
    t0, n_updates, buffer, idx, h1, h2, c1, c2, act_kind, out_kind, invert, inv_lo, inv_hi, terminal_mask,
    gamma, tau, l2, lr_a, lr_c, beta1, beta2, eps, use_sgd, ds, da, bn_eps, bn_momentum,
):  # fmt: skip
    """:func:`ddpg_update` with batch normalization (``batch_norm=true``, Lillicrap et al. 2016 section 7, as rllab's
    DDPG): the actor normalised on its state input and before each hidden nonlinearity, the critic on its state
    input and before its first nonlinearity (every layer before the action joins); see
    :func:`acvsdps.numerics.kernels.actor_forward_bn`, :func:`acvsdps.numerics.kernels.critic_hidden_bn`.

    Per learner ``l`` the normalisation's gammas and betas ``bn_a[l]``, ``bn_c[l]`` (``[gamma | beta]``, learnt by
    the network's optimiser, not penalised by ``l2``), their Adam moments ``mb_*``, ``vb_*``, the running statistics
    ``st_a[l]``, ``st_c[l]`` (``[mean | var]``), and the targets' copies of both (``bn_at``, ``bn_ct``, ``st_at``,
    ``st_ct``).  The normalised layers' biases stay zero (their gradient is written 0), and so do the betas of the
    state input's normalisation (the next layer's normalisation cancels any shift of its input: their gradient is
    zero but for rounding, which Adam would scale up to steps of about the learning rate).  Update ``k``:

        y      = r + gamma Q'(s', mu'(s'))                 targets in inference mode (their running statistics)
        critic : the loss of :func:`ddpg_update`, the critic in training mode (the minibatch's statistics; its
                 running statistics move once)
        actor  : -mean_N Q(s, mu(s)), the actor in training mode (its running statistics move once), through the
                 updated critic in inference mode
        targets: theta' <- theta' + tau (theta - theta') for the weights, the gammas and betas, and the running
                 statistics (rllab's soft update of every value of the network)
    """
    L = actor.shape[0]
    N = idx.shape[1] // n_updates
    f = F32
    Ua, Uc = ds + h1 + h2, ds + c1
    S = np.empty((ds, N), f)
    S2 = np.empty((ds, N), f)
    A = np.empty((da, N), f)
    R = np.empty(N, f)
    D = np.empty(N, f)
    U0 = np.empty((ds, N), f)
    DU0 = np.empty((ds, N), f)
    XH0a = np.empty((ds, N), f)
    XH0c = np.empty((ds, N), f)
    X1 = np.empty((h1, N), f)
    XH1a = np.empty((h1, N), f)
    Y1a = np.empty((h1, N), f)
    G1 = np.empty((h1, N), f)
    X2 = np.empty((h2, N), f)
    XH2a = np.empty((h2, N), f)
    Y2a = np.empty((h2, N), f)
    G2 = np.empty((h2, N), f)
    X3 = np.empty((da, N), f)
    API = np.empty((da, N), f)
    Z1 = np.empty((c1, N), f)
    XH1c = np.empty((c1, N), f)
    Y1c = np.empty((c1, N), f)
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
    INVa = np.empty(Ua, f)
    INVc = np.empty(Uc, f)
    gc = np.empty(critic.shape[1], f)
    ga = np.empty(actor.shape[1], f)
    gbc = np.empty(2 * Uc, f)
    gba = np.empty(2 * Ua, f)
    fgamma, ftau, fl2x2 = f(gamma), f(tau), f(2.0 * l2)
    b1c, fb2, b2c, feps = f(1.0 - beta1), f(beta2), f(1.0 - beta2), f(eps)
    fbn_eps, fbn_m = f(bn_eps), f(bn_momentum)
    two_over_n, m_one_over_n = f(2.0 / N), f(-1.0 / N)
    flr_c, flr_a = f(lr_c), f(lr_a)  # SGD's step sizes
    lo, hi, span = f(inv_lo), f(inv_hi), f(inv_hi - inv_lo)
    # critic offsets (internal layout)
    cb1 = ds * c1
    cW2 = (ds + 1) * c1
    cWa = cW2 + c1 * c2
    cb2 = cWa + da * c2
    cW3 = cb2 + c2
    cb3 = cW3 + c2
    # actor offsets
    ab1 = ds * h1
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
            # target y = r + gamma Q'(s', mu'(s')), both targets in inference mode
            actor_forward_bn(ta, bn_at[l], st_at[l], S2, U0, XH0a, X1, XH1a, Y1a, G1, X2, XH2a, Y2a, G2, X3, API, INVa, h1, h2, N,
                             act_kind, out_kind, ds, da, False, fbn_eps, fbn_m)  # fmt: skip
            critic_hidden_bn(tc, bn_ct[l], st_ct[l], S2, API, U0, XH0c, Z1, XH1c, Y1c, H1, Z2, H2, INVc, c1, c2, N, act_kind, ds, da,
                             False, fbn_eps, fbn_m)  # fmt: skip
            critic_out(tc, H2, Y, c1, c2, N, ds, da)
            for n in range(N):
                qn = Y[n] * (ONE - D[n]) if terminal_mask else Y[n]
                Y[n] = R[n] + fgamma * qn
            # critic step, the critic in training mode
            critic_hidden_bn(th_c, bn_c[l], st_c[l], S, A, U0, XH0c, Z1, XH1c, Y1c, H1, Z2, H2, INVc, c1, c2, N, act_kind, ds, da,
                             True, fbn_eps, fbn_m)  # fmt: skip
            critic_out(th_c, H2, Q, c1, c2, N, ds, da)
            for n in range(N):
                DQ[0, n] = (Q[n] - Y[n]) * two_over_n  # dL/dq
            for kk in range(c2):
                w3 = th_c[cW3 + kk]
                for n in range(N):
                    h = H2[kk, n]
                    DZ2[kk, n] = (DQ[0, n] * w3) * (ONE - h * h)
            back_dense(th_c, cW2, DZ2, c1, c2, DZ1, N)  # dL/dH1
            back_act_rows(DZ1, Y1c, c1, N, act_kind)  # dL/dY1 (the normalised pre-activation)
            bn_back(DZ1, XH1c, INVc, c1, N, bn_c[l], gbc, ds, Uc, DZ1, True)  # dL/dZ1, and layer 1's dgamma, dbeta
            grad_dense(gc, 0, cb1, U0, DZ1, ds, c1, N)
            for j in range(c1):  # b1 is held at zero (beta replaces it)
                gc[cb1 + j] = ZERO
            back_dense(th_c, 0, DZ1, ds, c1, DU0, N)  # dL/d(normalised state)
            bn_back(DU0, XH0c, INVc, ds, N, bn_c[l], gbc, 0, Uc, DU0, False)  # the input's dgamma
            for q in range(ds):  # the input's beta is held at zero: layer 1's normalisation removes any shift (its gradient is 0 but for rounding)
                gbc[Uc + q] = ZERO
            grad_dense(gc, cW2, cb2, H1, DZ2, c1, c2, N)
            for j in range(da):  # dWa, summed sample after sample
                for kk in range(c2):
                    s = ZERO
                    for n in range(N):
                        s += A[j, n] * DZ2[kk, n]
                    gc[cWa + j * c2 + kk] = s
            for kk in range(c2):  # the L2 term on W2 and b2 only
                gc[cb2 + kk] += fl2x2 * th_c[cb2 + kk]
            for p in range(cW2, cWa):
                gc[p] += fl2x2 * th_c[p]
            grad_dense(gc, cW3, cb3, H2, DQ, c2, 1, N)
            if use_sgd:
                sgd(th_c, gc, flr_c)
                sgd(bn_c[l], gbc, flr_c)
            else:
                adam(th_c, gc, m_c[l], v_c[l], lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
                adam(bn_c[l], gbc, mb_c[l], vb_c[l], lr_ct, b1c, fb2, b2c, bc2_sqrt, feps)
            polyak(tc, th_c, ftau)
            polyak(bn_ct[l], bn_c[l], ftau)
            polyak(st_ct[l], st_c[l], ftau)
            # actor step: the actor in training mode, through the updated critic in inference mode
            actor_forward_bn(th_a, bn_a[l], st_a[l], S, U0, XH0a, X1, XH1a, Y1a, G1, X2, XH2a, Y2a, G2, X3, API, INVa, h1, h2, N,
                             act_kind, out_kind, ds, da, True, fbn_eps, fbn_m)  # fmt: skip
            critic_hidden_bn(th_c, bn_c[l], st_c[l], S, API, DU0, XH0c, Z1, XH1c, Y1c, H1, Z2, H2, INVc, c1, c2, N, act_kind, ds, da,
                             False, fbn_eps, fbn_m)  # fmt: skip  (DU0 as scratch: U0 holds the actor's normalised state)
            for j in range(da):
                for n in range(N):
                    DX3[j, n] = ZERO
                for kk in range(c2):
                    w = th_c[cW3 + kk] * th_c[cWa + j * c2 + kk]
                    for n in range(N):
                        h = H2[kk, n]
                        DX3[j, n] += (ONE - h * h) * w  # dQ/da_j
                for n in range(N):
                    dqa = DX3[j, n]
                    a_jn = API[j, n]
                    if invert:  # Hausknecht & Stone: scale by the room left towards the bound it pushes to
                        dqa = dqa * (hi - a_jn) / span if dqa > ZERO else dqa * (a_jn - lo) / span
                    dx = dqa * m_one_over_n
                    if out_kind == OUT_TANH:
                        dx = dx * (ONE - a_jn * a_jn)
                    DX3[j, n] = dx
            for kk in range(h2):
                for n in range(N):
                    g = G2[kk, n]
                    d = DX3[0, n] * th_a[aW3 + kk * da]
                    for j in range(1, da):
                        d += DX3[j, n] * th_a[aW3 + kk * da + j]
                    DX2[kk, n] = d * (ONE - g * g)  # d/dY2
            bn_back(DX2, XH2a, INVa, h2, N, bn_a[l], gba, ds + h1, Ua, DX2, True)  # d/dX2
            back_dense(th_a, aW2, DX2, h1, h2, DX1, N)
            back_act_rows(DX1, Y1a, h1, N, act_kind)  # d/dY1
            bn_back(DX1, XH1a, INVa, h1, N, bn_a[l], gba, ds, Ua, DX1, True)  # d/dX1
            grad_dense(ga, 0, ab1, U0, DX1, ds, h1, N)
            grad_dense(ga, aW2, ab2, G1, DX2, h1, h2, N)
            grad_dense(ga, aW3, ab3, G2, DX3, h2, da, N)
            for j in range(h1):  # b1 and b2 are held at zero
                ga[ab1 + j] = ZERO
            for j in range(h2):
                ga[ab2 + j] = ZERO
            back_dense(th_a, 0, DX1, ds, h1, DU0, N)
            bn_back(DU0, XH0a, INVa, ds, N, bn_a[l], gba, 0, Ua, DU0, False)
            for q in range(ds):  # the input's beta held at zero, as the critic's
                gba[Ua + q] = ZERO
            if use_sgd:
                sgd(th_a, ga, flr_a)
                sgd(bn_a[l], gba, flr_a)
            else:
                adam(th_a, ga, m_a[l], v_a[l], lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
                adam(bn_a[l], gba, mb_a[l], vb_a[l], lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
            polyak(ta, th_a, ftau)
            polyak(bn_at[l], bn_a[l], ftau)
            polyak(st_at[l], st_a[l], ftau)


def warm_up() -> None:
    """Compile (or load from the on-disk cache) DDPG's update once per activation and output, on tiny inputs (one
    compilation serves both optimisers: ``use_sgd`` is a runtime flag), ``actor_update=cem``'s scoring kernel, and
    ``batch_norm=true``'s update and folding."""
    f = np.float32
    for act in (RELU, SOFTPLUS):
        for out in (OUT_TANH, OUT_LINEAR):
            a = np.zeros((1, 51), f)
            c = np.zeros((1, 2 * 20 + 20 + 200 + 10 + 10 + 10 + 1), f)
            buf = np.zeros((1, 4, 7), f)
            ddpg_update(a, c, a.copy(), c.copy(), a.copy(), a.copy(), c.copy(), c.copy(), 0, 1, buf, np.zeros((1, 8), np.int64),
                        5, 5, 20, 10, act, out, act == SOFTPLUS, -1.2, 1.2, False, 0.99, 0.001, 0.0064, 0.01, 0.005,
                        0.9, 0.999, 1e-8, False, True, 2, 1)  # fmt: skip
            from acvsdps.algos.ddpg.actor_search import critic_objective  # actor_update=cem's scoring of the candidates

            critic_objective(np.zeros((1, 2, 51), f), c, buf, np.zeros((1, 8), np.int64), 5, 5, 20, 10, act, out, 2, 1)
            ba, bc = np.ones((1, 24), f), np.ones((1, 44), f)  # batch_norm=true: its update and its folded actor
            ddpg_bn_update(a, c, a.copy(), c.copy(), a.copy(), a.copy(), c.copy(), c.copy(), ba, bc, ba.copy(), bc.copy(), ba.copy(), bc.copy(),
                           ba.copy(), bc.copy(), ba.copy(), ba.copy(), bc.copy(), bc.copy(), 0, 1, buf, np.zeros((1, 8), np.int64),
                           5, 5, 20, 10, act, out, act == SOFTPLUS, -1.2, 1.2, False, 0.99, 0.001, 0.0064, 0.01, 0.005,
                           0.9, 0.999, 1e-8, False, 2, 1, 1e-5, 0.1)  # fmt: skip
    fold_bn_actor(np.zeros((1, 51), f), np.ones((1, 24), f), np.ones((1, 24), f), np.zeros((1, 51), f), 5, 5, 2, 1, 1e-5)
