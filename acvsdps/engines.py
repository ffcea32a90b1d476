"""Engines: the numeric kernels behind the backends, one interface, two implementations.

``numba`` (default, CPU)
    compiled per-learner kernels (:mod:`acvsdps.kernels`): one call runs all the updates of a step for
    every learner; noise-free episodes on the paper's car run entirely in compiled code.
``torch`` (CPU or ``--device cuda``)
    batched torch tensors with a leading learner dimension and hand-written gradients; for large seed
    batches (hundreds of learners) on a GPU.

The algorithms (:mod:`acvsdps.algos.ddpg.backend`, :mod:`acvsdps.algos.cmaes.backend`) own the logic — noise,
replay rule, minibatch indices, accounting, records — and call only what is here for arithmetic:
``act``, ``store``, ``update`` and noise-free ``episodes``.  Both engines hold the networks in the same
flat ``[learners, parameters]`` float32 layout (:func:`acvsdps.nets.views`) and are checked against the
same plain ``torch.nn`` + autograd reference (``tests/test_ddpg.py``).  They round differently (the
numba engine sums in a fixed eight-lane order and uses a rational ``tanh``), so a seed's numbers are
reproducible within an engine, not across engines; both are deterministic and batching-invariant.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from . import kernels as K
from .config import ConfigError
from .env import BatchedEnv, MountainCar
from .nets import Controller, Critic, affine, contract, fixed_sum, flatten, sigmoid, views
from .rollout import SATURATION, rollout


#: The flat ``[L, P]`` networks every DDPG engine holds (current and target actor and critic).
NETWORKS = ("actor_theta", "critic_theta", "actor_target", "critic_target")
#: Everything of a DDPG engine's learner state but the replay buffer and the Adam step count:
#: the networks and the Adam moments (first m, second v) of actor and critic.
STATE = NETWORKS + ("m_a", "v_a", "m_c", "v_c")

Policy = Callable[[np.ndarray], np.ndarray]
"""Noise-free actions ``[n]`` (``[n, act_dim]`` with several actions; float64) for observations
``[n, obs_dim]``, one parameter set per row."""


def row_width(actor: Controller) -> int:
    """Floats per replay row: ``s (obs_dim) | a (act_dim) | r | s' (obs_dim) | goal`` (7 on the mountain car)."""
    return 2 * actor.n_in + actor.n_out + 2


def check_device(device: str) -> None:
    """Raise :class:`ConfigError` (one line) if ``device`` cannot run here."""
    if device == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda: torch sees no CUDA device here (use --device cpu)")


class flush_denormals:
    """Within the block, float32 subnormals are flushed to zero on this thread (x86 FTZ and DAZ, through
    ``torch.set_flush_denormal``), as TensorFlow's CPU threads do by default - so as the 2016 code ran.

    Without it, parameters and Adam moments that decay geometrically towards zero (first-layer units a
    relu has switched off, whose second-layer weights see only the L2 penalty) linger as subnormals,
    and every operation on a subnormal costs about a hundred cycles: measured, DDPG x1 5x5 slowed from
    about 20 to 60 us per learner-step over 80,000 steps with 5-8 % of its state subnormal.
    """

    def __enter__(self):
        torch.set_flush_denormal(True)

    def __exit__(self, *exc):
        torch.set_flush_denormal(False)
        return False


_FTZ = flush_denormals()


def _codes(activation: str, output: str) -> tuple[int, int]:
    return (K.RELU if activation == "relu" else K.SOFTPLUS), (K.OUT_TANH if output == "tanh" else K.OUT_LINEAR)


# -- noise-free policies and episodes (both algorithms) -------------------------------------------
class NumbaPolicy:
    """``n`` controllers as compiled code; ``theta`` in the internal flat layout, float32 ``[n, P]``."""

    def __init__(self, controller: Controller, theta: np.ndarray):
        self.controller = controller
        self.theta = np.ascontiguousarray(theta, dtype=np.float32)
        self.h1, self.h2 = controller.hidden
        self.act, self.out = _codes(controller.activation, controller.output)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        c = self.controller
        obs = np.ascontiguousarray(np.asarray(obs, dtype=np.float64).reshape(len(self.theta), c.n_in))
        y = K.policy_actions(self.theta, obs, self.h1, self.h2, self.act, self.out, c.n_out)
        return y[:, 0] if c.n_out == 1 else y


class TorchPolicy:
    def __init__(self, controller: Controller, params: list[torch.Tensor]):
        self.controller, self.params = controller, params

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.from_numpy(np.ascontiguousarray(obs)).to(torch.float32).to(self.params[0].device).unsqueeze(1)
            y = self.controller(self.params, x)[:, 0, :]
            return (y[:, 0] if self.controller.n_out == 1 else y).to(torch.float64).cpu().numpy()


def make_policy(engine: str, controller: Controller, vecs: np.ndarray, device: str = "cpu") -> Policy:
    """A policy for ``vecs [n, P]`` (flat vectors, nn.Linear layout: CMA-ES candidates, saved actors)."""
    params = controller.from_vectors(vecs)
    if engine == "numba":
        return NumbaPolicy(controller, flatten(params).numpy())
    return TorchPolicy(controller, [p.to(device) for p in params])


def episodes(policy: Policy, env: BatchedEnv, positions: np.ndarray | None, gamma: float) -> dict[str, np.ndarray]:
    """One noise-free episode per row (:func:`acvsdps.rollout.rollout`).

    On the paper's car with a compiled policy the whole episode runs in compiled code
    (:func:`acvsdps.kernels.mc_rollout`, equal bit for bit to the step-by-step loop: tested).
    """
    if isinstance(policy, NumbaPolicy) and type(env) is MountainCar:
        n = env.n
        p0 = np.full(n, env.start_positions(None, 1)[0]) if positions is None else np.asarray(positions, dtype=np.float64)
        length, ret, disc, goal, abs_sum, sat = K.mc_rollout(
            policy.theta, p0, policy.h1, policy.h2, policy.act, policy.out, gamma, env.max_steps, SATURATION
        )
        return {
            "length": length,
            "episode_return": ret,
            "discounted_return": disc,
            "reached_goal": goal,
            "action_abs_mean": abs_sum / np.maximum(length, 1),
            "saturated_frac": sat / np.maximum(length, 1),
        }
    return rollout(policy, env, positions, gamma)


# -- DDPG kernels ------------------------------------------------------------------------------------
class NumbaDDPG:
    """DDPG state as numpy arrays, updated by :func:`acvsdps.kernels.ddpg_update`."""

    name = "numba"

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic_theta: torch.Tensor, capacity: int):
        self.s, self.actor, self.critic = settings, actor, critic
        self.actor_theta = actor_theta.numpy().copy()
        self.critic_theta = critic_theta.numpy().copy()
        self.actor_target = self.actor_theta.copy()
        self.critic_target = self.critic_theta.copy()
        self.m_a, self.v_a = np.zeros_like(self.actor_theta), np.zeros_like(self.actor_theta)
        self.m_c, self.v_c = np.zeros_like(self.critic_theta), np.zeros_like(self.critic_theta)
        L = self.actor_theta.shape[0]
        self.buffer = np.zeros((L, capacity, row_width(actor)), dtype=np.float32)
        self.steps = 0  # Adam steps taken (the same for every learner)
        self._rows = np.arange(L)
        self._tensors: dict[str, torch.Tensor] | None = None
        self.policy = NumbaPolicy(actor, self.actor_theta)  # shares memory: always the current actor
        s = settings
        self._cfg = (
            *actor.hidden, *critic.hidden, *_codes(s.activation, s.actor_output),
            s.inverting_gradients, float(s.invert_bounds[0]), float(s.invert_bounds[1]), s.terminal_mask,
            s.gamma, s.tau, s.critic_l2, s.actor_lr, s.critic_lr, s.adam_betas[0], s.adam_betas[1], s.adam_eps,
            actor.n_in, actor.n_out,
        )  # fmt: skip

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, slot] = rows

    def update(self, idx: np.ndarray, n_updates: int, buffer: np.ndarray | None = None) -> None:
        """``n_updates`` full updates per learner; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]``."""
        buf = self.buffer if buffer is None else buffer
        with _FTZ:
            K.ddpg_update(self.actor_theta, self.critic_theta, self.actor_target, self.critic_target, self.m_a, self.v_a,
                          self.m_c, self.v_c, self.steps, n_updates, buf, np.ascontiguousarray(idx, dtype=np.int64), *self._cfg)  # fmt: skip
        self.steps += n_updates

    def set_steps(self, steps: int) -> None:
        self.steps = int(steps)

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in STATE}

    def tensors(self) -> dict[str, torch.Tensor]:
        """The networks as torch tensors ``[L, P]`` sharing the arrays' memory (updated in place, so made once)."""
        if self._tensors is None:
            self._tensors = {k: torch.from_numpy(getattr(self, k)) for k in NETWORKS}
        return self._tensors


def row_state(engine, b: int, filled: int) -> dict[str, np.ndarray]:
    """Learner ``b``'s networks, Adam moments and the first ``filled`` rows of its replay buffer (numpy copies)."""
    d = {k: _numpy(v[b]) for k, v in engine.state_arrays().items()}
    d["buffer"] = _numpy(engine.buffer[b, :filled])
    return d


def load_rows(engine, states: list[dict[str, np.ndarray]], steps: int) -> None:
    """Set every learner from :func:`row_state` dicts, in place (views and shared memory stay valid)."""
    for k, v in engine.state_arrays().items():
        _assign(v, np.stack([st[k] for st in states]))
    filled = states[0]["buffer"].shape[0]
    _assign(engine.buffer[:, :filled], np.stack([st["buffer"] for st in states]))
    engine.set_steps(steps)


def finite_rows(engine) -> np.ndarray:
    """``[L]`` bool: whether every network and Adam moment of each learner is finite (no NaN, no inf)."""
    ok = None
    for v in engine.state_arrays().values():
        row = (torch.isfinite(v).all(1).cpu().numpy() if isinstance(v, torch.Tensor) else np.isfinite(v).all(1))
        ok = row if ok is None else ok & row
    return ok


def _numpy(x) -> np.ndarray:
    return x.detach().cpu().numpy().copy() if isinstance(x, torch.Tensor) else np.array(x)


def _assign(dst, src: np.ndarray) -> None:
    if tuple(dst.shape) != src.shape:
        raise ValueError(f"state of shape {src.shape} for an array of shape {tuple(dst.shape)}")
    if isinstance(dst, torch.Tensor):
        dst.copy_(torch.from_numpy(src))
    else:
        dst[...] = src


class _TorchAdam:
    """Adam on one flat ``[L, P]`` tensor, elementwise, hence independent per learner (torch.optim.Adam's
    single-tensor arithmetic)::

        m <- b1 m + (1 - b1) g ;  v <- b2 v + (1 - b2) g^2
        theta <- theta - lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
    """

    def __init__(self, theta: torch.Tensor, lr: float, betas: tuple[float, float], eps: float):
        self.theta, self.lr, (self.b1, self.b2), self.eps = theta, lr, betas, eps
        self.m = torch.zeros_like(theta)
        self.v = torch.zeros_like(theta)
        self.t = 0

    def step(self, g: torch.Tensor) -> None:
        self.t += 1
        self.m.lerp_(g, 1.0 - self.b1)
        self.v.mul_(self.b2).addcmul_(g, g, value=1.0 - self.b2)
        bc1 = 1.0 - self.b1**self.t
        bc2_sqrt = (1.0 - self.b2**self.t) ** 0.5
        denom = (self.v.sqrt() / bc2_sqrt).add_(self.eps)
        self.theta.addcdiv_(self.m, denom, value=-self.lr / bc1)


def sample_sum(parts: list) -> torch.Tensor:
    """``sum_n`` over the samples of every per-sample gradient term at once.

    ``parts`` are ``[L, N, k]`` terms in the flat parameter layout's order, or ``(x, dz)`` pairs that
    stand for the outer products ``x[l, n, i] dz[l, n, j]`` (``[L, N, i * j]``, row-major: a
    ``[fan_in, fan_out]`` weight).  All are written, samples outermost, into one ``[N, L, P]`` buffer,
    summed by one :func:`fixed_sum` over ``N``: the same order for every parameter, whatever the batch."""
    pairs = [p if isinstance(p, tuple) else (p, None) for p in parts]
    L, N = pairs[0][0].shape[:2]
    widths = [x.shape[2] * (1 if dz is None else dz.shape[2]) for x, dz in pairs]
    buf = torch.empty((N, L, sum(widths)), dtype=pairs[0][0].dtype, device=pairs[0][0].device)
    for (x, dz), dst in zip(pairs, buf.split(widths, 2)):
        if dz is None:
            dst.copy_(x.transpose(0, 1))
        else:
            torch.mul(x.transpose(0, 1).unsqueeze(-1), dz.transpose(0, 1).unsqueeze(2), out=dst.view(N, L, x.shape[2], dz.shape[2]))
    return fixed_sum(buf, 0)


def _d_relu(z: torch.Tensor) -> torch.Tensor:
    return (z > 0).to(z.dtype)


_ACT_GRAD = {"relu": _d_relu, "softplus": sigmoid, "tanh": lambda z: 1.0 - torch.tanh(z) ** 2}


class TorchDDPG:
    """DDPG state as torch tensors on ``device``, updated by batched tensor ops with hand-written gradients."""

    name = "torch"

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic_theta: torch.Tensor, capacity: int, device: str = "cpu"):
        self.s, self.actor, self.critic, self.device = settings, actor, critic, torch.device(device)
        s = settings
        self.actor_theta = actor_theta.to(self.device).clone()
        self.critic_theta = critic_theta.to(self.device).clone()
        self.actor_target = self.actor_theta.clone()
        self.critic_target = self.critic_theta.clone()
        self.actor_opt = _TorchAdam(self.actor_theta, s.actor_lr, s.adam_betas, s.adam_eps)
        self.critic_opt = _TorchAdam(self.critic_theta, s.critic_lr, s.adam_betas, s.adam_eps)
        self._d_act = _ACT_GRAD[s.activation]
        # per-layer views, made once: every update writes these flat tensors in place, so the views stay valid
        self.actor_v = views(self.actor_theta, actor.shapes)
        self.critic_v = views(self.critic_theta, critic.shapes)
        self._actor_tv = views(self.actor_target, actor.shapes)
        self._critic_tv = views(self.critic_target, critic.shapes)
        L = self.actor_theta.shape[0]
        self.buffer = torch.zeros((L, capacity, row_width(actor)), dtype=torch.float32, device=self.device)
        self._rows = torch.arange(L, device=self.device)
        self.policy = TorchPolicy(actor, self.actor_v)

    @property
    def steps(self) -> int:
        return self.critic_opt.t

    def set_steps(self, steps: int) -> None:
        self.actor_opt.t = self.critic_opt.t = int(steps)

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def state_arrays(self) -> dict[str, torch.Tensor]:
        return {**self.tensors(), "m_a": self.actor_opt.m, "v_a": self.actor_opt.v, "m_c": self.critic_opt.m, "v_c": self.critic_opt.v}

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, torch.from_numpy(slot).to(self.device)] = torch.from_numpy(rows).to(torch.float32).to(self.device)

    def update(self, idx: np.ndarray, n_updates: int, buffer: torch.Tensor | None = None) -> None:
        buf = self.buffer if buffer is None else torch.as_tensor(buffer).to(self.device)
        idx_t = torch.from_numpy(np.ascontiguousarray(idx)).to(self.device)
        N = idx_t.shape[1] // n_updates
        with _FTZ:
            for k in range(n_updates):
                self._update(buf[self._rows[:, None], idx_t[:, k * N : (k + 1) * N]])

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: getattr(self, k) for k in NETWORKS}

    def _update(self, batch: torch.Tensor) -> None:
        """Critic step, actor step through the updated critic, both soft target updates (spec §3)."""
        c = self.s
        ds, da = self.actor.n_in, self.actor.n_out
        s, a, r = batch[..., 0:ds], batch[..., ds : ds + da], batch[..., ds + da : ds + da + 1]
        s2, d = batch[..., ds + da + 1 : 2 * ds + da + 1], batch[..., 2 * ds + da + 1 : 2 * ds + da + 2]
        N = s.shape[1]
        actor, critic = self.actor, self.critic
        act1, d_act1 = critic.act1, self._d_act
        # target: y = r + gamma Q'(s', mu'(s'))   (times (1 - goal) only with the terminal mask)
        q_next = critic(self._critic_tv, s2, actor(self._actor_tv, s2))
        if c.terminal_mask:
            q_next = q_next * (1.0 - d)
        y = r + c.gamma * q_next

        # critic: L = mean_N (Q(s,a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        W1, b1, W2, Wa, b2, W3, b3 = self.critic_v
        z1 = affine(s, W1, b1)
        h1 = act1(z1)
        h2 = torch.tanh(affine(h1, W2, b2) + contract(a, Wa))
        q = affine(h2, W3, b3)
        dq = (q - y) * (2.0 / N)  # dL/dq   [L, N, 1]
        dz2 = (dq * W3.transpose(1, 2)) * (1.0 - h2 * h2)  # [L, N, c2]  (outer product as a broadcast)
        dz1 = contract(dz2, W2.transpose(1, 2)) * d_act1(z1)  # [L, N, c1]
        # per-sample terms of dW1, db1, dW2, dWa, db2, dW3, db3 (the critic's flat layout), summed over N
        g = sample_sum([(s, dz1), dz1, (h1, dz2), (a, dz2), dz2, h2 * dq, dq])
        gv = views(g, critic.shapes)  # plus the L2 term's gradient on W2 and b2 (spec §3)
        gv[2] += (2.0 * c.critic_l2) * W2
        gv[4] += (2.0 * c.critic_l2) * b2
        self.critic_opt.step(g)

        # actor: ascend mean_N Q(s, mu(s)) through the updated critic (deterministic policy gradient)
        A1, c1, A2, c2, A3, c3 = self.actor_v
        x1 = affine(s, A1, c1)
        g1 = actor.act1(x1)
        g2 = torch.tanh(affine(g1, A2, c2))
        x3 = affine(g2, A3, c3)
        a_pi = actor.out(x3)
        W1, b1, W2, Wa, b2, W3, b3 = self.critic_v
        h2 = torch.tanh(affine(act1(affine(s, W1, b1)), W2, b2) + contract(a_pi, Wa))
        dq_da = contract(1.0 - h2 * h2, (W3.transpose(1, 2) * Wa).transpose(1, 2))  # dQ/da_j = sum_k (1 - h2_k^2) W3_k Wa_jk  [L, N, da]
        if c.inverting_gradients:
            # Hausknecht & Stone: scale dQ/da by the room left towards the bound it pushes to
            lo, hi = c.invert_bounds
            dq_da = torch.where(dq_da > 0, dq_da * (hi - a_pi) / (hi - lo), dq_da * (a_pi - lo) / (hi - lo))
        dx3 = dq_da * (-1.0 / N)  # d(-mean Q)/da
        if c.actor_output == "tanh":
            dx3 = dx3 * (1.0 - a_pi * a_pi)
        dx2 = contract(dx3, A3.transpose(1, 2)) * (1.0 - g2 * g2)
        dx1 = contract(dx2, A2.transpose(1, 2)) * self._d_act(x1)
        # per-sample terms of dA1, dc1, dA2, dc2, dA3, dc3 (the actor's flat layout), summed over N
        g = sample_sum([(s, dx1), dx1, (g1, dx2), dx2, (g2, dx3), dx3])
        self.actor_opt.step(g)
        # theta' <- (1 - tau) theta' + tau theta, for both targets
        self.actor_target.lerp_(self.actor_theta, c.tau)
        self.critic_target.lerp_(self.critic_theta, c.tau)


def make_ddpg_kernels(engine: str, device: str, settings, actor, critic, actor_theta, critic_theta, capacity):
    if engine == "numba":
        return NumbaDDPG(settings, actor, critic, actor_theta, critic_theta, capacity)
    return TorchDDPG(settings, actor, critic, actor_theta, critic_theta, capacity, device)
