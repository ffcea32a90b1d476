"""DDPG's update as a numba kernel (spec §3), composed of the building blocks of :mod:`acvsdps.numerics.blocks`
(the minibatch gather, a network's forward and backward passes, the critic's step, the deterministic policy
gradient, the optimiser's step, Polyak averaging): the algorithm's arithmetic, written once for speed (its
readable form is the torch engine's autograd update, which the tests check it against).  Batch normalization
(``batch_norm=true``) is the blocks' normalised mode, not another kernel.

The conventions are those of :mod:`acvsdps.numerics.blocks`: one learner at a time, samples innermost, float32, a
fixed summation order (a learner's numbers depend neither on the learners beside it nor on the CPU's vector width).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from acvsdps.numerics.blocks import BN_OFF, BN_TRAIN, T_IN, T_OUT, batch_scratch, critic_update, dpg_grad, gather, norm, optimiser_step, scratch, table
from acvsdps.numerics.kernels import F32, polyak


@njit(cache=True, error_model="numpy")
def ddpg_update(
    actor, critic, actor_t, critic_t, m_a, v_a, m_c, v_c, bn_a, bn_c, bn_at, bn_ct, st_a, st_c, st_at, st_ct, mb_a, vb_a, mb_c, vb_c,
    t0, n_updates, buffer, idx, Ta, Tc, invert, inv_lo, inv_hi, terminal_mask, gamma, tau, l2, lr_a, lr_c, beta1, beta2, eps,
    use_sgd, update_actor, bn_on, bn_eps, bn_momentum,
):  # fmt: skip
    """``n_updates`` full DDPG updates (spec §3) for every learner ``l``, the k-th with Adam step ``t0 + k + 1``
    (``use_sgd``: plain SGD steps ``theta -= lr grad`` instead, the moments untouched: ``optimizer=sgd``;
    ``update_actor`` false: the critic's step and its target's only, the actor left to a gradient-free search:
    ``actor_update=cem``, and CMA-ES's critic ranking).  ``Ta``, ``Tc``: the networks' tables
    (:func:`acvsdps.numerics.blocks.table`).

    A replay row is ``s (ds) | a (da) | r | s' (ds) | goal``.  Update ``k`` of learner ``l`` uses the minibatch
    ``buffer[l, idx[l, kN:(k+1)N]]`` (``N = idx.shape[1] // n_updates``; the indices are drawn by the algorithm), then

        y      = r + gamma Q'(s', mu'(s'))                  (times 1 - goal with the terminal mask)
        critic : Adam (or SGD) on  mean_N (Q(s,a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        actor  : Adam (or SGD) on -mean_N Q(s, mu(s)) through the updated critic (inverting gradients optional)
        targets: theta' <- theta' + tau (theta - theta')

    With ``bn_on`` (Lillicrap et al. 2016 section 7, as rllab's DDPG) the networks' tables say which layers are
    normalised (the actor's input and hidden layers, the critic's input and the layers before the action joins);
    per learner the gammas and betas ``bn_*[l]`` (``[gamma | beta]``, learnt by the network's optimiser, not
    penalised by ``l2``; moments ``mb_*``, ``vb_*``), the running statistics ``st_*[l]`` (``[mean | var]``) and the
    targets' copies of both.  The targets act in inference mode, the critic learns in training mode (its running
    statistics move once), the actor learns in training mode through the updated critic in inference mode, and the
    soft update moves the gammas, betas and running statistics too.  Without it those arrays are ``[L, 0]``.
    """
    L = actor.shape[0]
    N = idx.shape[1] // n_updates
    ds, da = Ta[0, T_IN], Ta[Ta.shape[0] - 1, T_OUT]
    f = F32
    S, S2, W, V = batch_scratch(ds, da, N, 3, 3)
    A, API, DA = W[0], W[1], W[2]  # the minibatch's actions, mu(s), dQ/da
    R, Dn, Y = V[0], V[1], V[2]  # rewards, goal flags, targets
    Za, Ha, Da = scratch(Ta, N)
    Zc, Hc, Dc = scratch(Tc, N)
    XHa, XHc = np.empty_like(Za), np.empty_like(Zc)
    INVa, INVc = np.empty(Za.shape[0], f), np.empty(Zc.shape[0], f)
    gc = np.empty(critic.shape[1], f)
    ga = np.empty(actor.shape[1], f)
    gbc = np.empty(bn_c.shape[1], f)
    gba = np.empty(bn_a.shape[1], f)
    b1c, fb2, b2c, feps, ftau = f(1.0 - beta1), f(beta2), f(1.0 - beta2), f(eps), f(tau)
    fbn_eps, fbn_m = f(bn_eps), f(bn_momentum)
    flr_a, m_one_over_n = f(lr_a), f(-1.0 / N)  # SGD's step size; d(-mean Q)/dQ
    lo, hi = f(inv_lo), f(inv_hi)
    train = BN_TRAIN if bn_on else BN_OFF  # the actor learns in training mode with batch normalization

    for l in range(L):
        th_a, th_c, ta, tc = actor[l], critic[l], actor_t[l], critic_t[l]
        ma, va, mc, vc = m_a[l], v_a[l], m_c[l], v_c[l]
        bna, sta, bnat, stat = bn_a[l], st_a[l], bn_at[l], st_at[l]
        # the batch-normalization bundles of the networks (empty arrays without it)
        nrm_a, nrm_c = norm(bna, sta, XHa, INVa, gba), norm(bn_c[l], st_c[l], XHc, INVc, gbc)
        nrm_at, nrm_ct = norm(bnat, stat, XHa, INVa, gba), norm(bn_ct[l], st_ct[l], XHc, INVc, gbc)
        moments_bc = (mb_c[l], vb_c[l])
        batch, tapes = (S, A, R, Dn, S2, Y), (Za, Ha, Zc, Hc, Dc, API)
        for k in range(n_updates):
            t = t0 + k + 1
            gather(buffer[l], idx, l, k, N, S, A, R, Dn, S2)
            # critic step, on y = r + gamma Q'(s', mu'(s')), and its target's soft update
            critic_update(th_c, tc, mc, vc, ta, Ta, Tc, t, batch, tapes, gc, N, terminal_mask, gamma, tau, l2, lr_c, beta1, beta2, eps, use_sgd,
                          nrm_c, moments_bc, nrm_ct, nrm_at, bn_on, fbn_eps, fbn_m)  # fmt: skip
            if update_actor:  # actor step: ascend Q(s, mu(s)) through the updated critic
                lr_at = f(lr_a / (1.0 - beta1**t))
                bc2_sqrt = f((1.0 - beta2**t) ** 0.5)
                dpg_grad(th_a, Ta, th_c, Tc, S, Za, Ha, Da, Zc, Hc, Dc, API, DA, ga, N, invert, lo, hi, m_one_over_n, nrm_a, nrm_c, train, fbn_eps,
                         fbn_m)  # fmt: skip
                optimiser_step(th_a, ga, ma, va, use_sgd, flr_a, lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
                polyak(ta, th_a, ftau)
                if bn_on:
                    optimiser_step(bna, gba, mb_a[l], vb_a[l], use_sgd, flr_a, lr_at, b1c, fb2, b2c, bc2_sqrt, feps)
                    polyak(bnat, bna, ftau)
                    polyak(stat, sta, ftau)


def warm_up() -> None:
    """Compile (or load from the on-disk cache) DDPG's update once (the activations, the networks' depths, batch
    normalization and the optimiser are runtime values: one compilation serves them all)."""
    f = np.float32
    Ta = table(2, (5, 5, 1), ("relu", "tanh", "tanh"))
    Tc = table(2, (20, 10, 1), ("relu", "tanh", "linear"), 1, 1)
    a, c = np.zeros((1, 51), f), np.zeros((1, 291), f)
    e = np.zeros((1, 0), f)
    ddpg_update(a, c, a.copy(), c.copy(), a.copy(), a.copy(), c.copy(), c.copy(), e, e, e, e, e, e, e, e, e, e, e, e, 0, 1,
                np.zeros((1, 4, 7), f), np.zeros((1, 8), np.int64), Ta, Tc, False, -1.0, 1.0, False, 0.99, 0.001, 0.0064, 0.01, 0.005,
                0.9, 0.999, 1e-8, False, True, False, 1e-5, 0.1)  # fmt: skip
