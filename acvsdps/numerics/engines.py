"""Engines: the numeric kernels behind the backends, one interface, two implementations.

``numba`` (default, CPU)
    compiled per-learner kernels (:mod:`acvsdps.numerics.kernels`): one call runs all the updates of a step for
    every learner; noise-free episodes on the paper's car run entirely in compiled code.
``torch`` (CPU or ``--device cuda``)
    batched torch tensors with a leading learner dimension, each update written with autograd (the algorithm's
    readable form); for large seed batches (hundreds of learners) on a GPU.

The algorithms (:mod:`acvsdps.algos.ddpg.backend`, :mod:`acvsdps.algos.cmaes.backend`) own the logic — noise,
replay rule, minibatch indices, accounting, records — and call only what is here for arithmetic:
``act``, ``store``, ``update`` and noise-free ``episodes``.  Both engines hold the networks in the same
flat ``[learners, parameters]`` float32 layout (:func:`acvsdps.numerics.nets.views`); the tests check the numba
kernels against the torch engine's autograd updates.  They round differently (the numba engine sums in a fixed
eight-lane order and uses a rational ``tanh``; the torch engine's updates are batched matrix products), so a seed's
numbers are reproducible within an engine, not across engines (what each guarantees alone or batched:
``docs/design.md``, "The torch engine").
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from acvsdps.core import controller as C
from acvsdps.core.errors import ConfigError
from acvsdps.envs.mountaincar import BatchedEnv, MountainCar
from acvsdps.numerics import kernels as K
from acvsdps.numerics.nets import Controller, FlatController, flatten, views
from acvsdps.numerics.rollout import SATURATION, rollout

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


FTZ = flush_denormals()


# -- noise-free policies and episodes (both algorithms) -------------------------------------------
class NumbaPolicy:
    """``n`` controllers as compiled code; ``theta`` in the internal flat layout, float32 ``[n, P]``."""

    def __init__(self, controller: Controller, theta: np.ndarray):
        self.controller = controller
        self.theta = np.ascontiguousarray(theta, dtype=np.float32)
        self.table = controller.table()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        c = self.controller
        obs = np.ascontiguousarray(np.asarray(obs, dtype=np.float64).reshape(len(self.theta), c.n_in))
        y = K.policy_actions(self.theta, obs, self.table)
        return y[:, 0] if c.n_out == 1 else y


class TorchPolicy:
    def __init__(self, controller: Controller, params: list[torch.Tensor]):
        self.controller, self.params = controller, params

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.from_numpy(np.ascontiguousarray(obs)).to(torch.float32).to(self.params[0].device).unsqueeze(1)
            y = self.controller(self.params, x)[:, 0, :]
            return (y[:, 0] if self.controller.n_out == 1 else y).to(torch.float64).cpu().numpy()


class FlatPolicy:
    """``n`` linear controllers or open-loop DMPs acting as the analysis draws them: the one
    :func:`acvsdps.core.controller.policy` (float64, fixed-order sums, the engines' tanh32), each row one
    controller with one observation per step.  A DMP counts the calls (one per step), so one policy serves one
    batch of episodes that start together, as :func:`acvsdps.numerics.rollout.rollout` runs them."""

    def __init__(self, controller: FlatController, vecs: np.ndarray):
        self.controller = c = controller
        vecs = np.asarray(vecs, dtype=np.float64)
        self.n = len(vecs)
        self.act = C.policy(vecs, C.describe(c.kind, (), c.basis, c.steps), c.activation, c.output, c.n_in, c.n_out)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        c = self.controller
        y = self.act(np.asarray(obs, dtype=np.float64).reshape(self.n, 1, c.n_in))
        return y[:, 0] if c.n_out == 1 else y[:, 0, :]


def make_policy(engine: str, controller: Controller | FlatController, vecs: np.ndarray, device: str = "cpu") -> Policy:
    """A policy for ``vecs [n, P]`` (flat vectors, nn.Linear layout: CMA-ES candidates, saved actors).  The
    linear and DMP controllers act in NumPy whatever the engine (a few operations per step)."""
    if controller.kind != "mlp":
        return FlatPolicy(controller, vecs)
    params = controller.from_vectors(vecs)
    if engine == "numba":
        return NumbaPolicy(controller, flatten(params).numpy())
    return TorchPolicy(controller, [p.to(device) for p in params])


def test_episodes(engine: str, controller: Controller, vecs: np.ndarray, env: BatchedEnv, k: int, gamma: float, device: str = "cpu") -> dict[str, np.ndarray]:
    """The ``k`` test episodes (``eval_episodes``) of each controller of ``vecs [n, P]``, noise-free, from the
    fixed starts (:meth:`acvsdps.envs.mountaincar.BatchedEnv.test_starts`) on ``env`` (``n * k`` rows);
    episode ``i * k + j`` is controller ``i``'s from start ``j``.  Both families' tests."""
    policy = make_policy(engine, controller, np.repeat(vecs, k, axis=0), device)
    return episodes(policy, env, np.tile(env.test_starts(k), len(vecs)), gamma)


def episodes(policy: Policy, env: BatchedEnv, positions: np.ndarray | None, gamma: float, obs_stats: bool = False,
             transitions: bool = False) -> dict[str, np.ndarray]:
    """One noise-free episode per row (:func:`acvsdps.numerics.rollout.rollout`).

    On the paper's car with a compiled policy the whole episode runs in compiled code
    (:func:`acvsdps.numerics.kernels.mc_rollout`, equal bit for bit to the step-by-step loop: tested).

    ``obs_stats``: also ``obs_sum`` and ``obs_sq`` ``[n, obs_dim]`` float64, each row's sum of the
    observations its policy acted on (``length`` of them: the reset's and every later one but the last,
    as ARS's ``Filter`` sees them) and of their squares, added in time order on every path (compiled or
    not, bit for bit the same); the other outputs are the same whether asked or not.

    ``transitions``: also ``transitions`` ``[sum(length), width]`` float32, every step of every episode as a replay
    row ``s | a | r | s' | goal`` (:func:`row_width`; DDPG's row, the action the noise-free one sent), episode after
    episode in row order and each in time order (row ``i``'s ``length[i]`` rows after rows ``0 .. i-1``'s): the
    critic of CMA-ES's critic ranking learns from them (``critic_runs``, :mod:`acvsdps.algos.critic_rank`).  They
    are recorded on the step-by-step path (:func:`acvsdps.numerics.rollout.rollout`, equal bit for bit to the
    compiled one); the other outputs are the same whether asked or not.
    """
    if transitions:
        if obs_stats:
            raise ValueError("obs_stats and transitions are not asked together")
        rec = _Recorded(policy, env)
        out = rollout(rec, rec.env, positions, gamma)
        return {**out, "transitions": rec.rows(out["length"])}
    if isinstance(policy, NumbaPolicy) and type(env) is MountainCar:
        n = env.n
        p0 = np.full(n, env.start_positions(None, 1)[0]) if positions is None else np.asarray(positions, dtype=np.float64)
        s1, s2 = (np.zeros((n, 2)), np.zeros((n, 2))) if obs_stats else (np.zeros((0, 2)), np.zeros((0, 2)))
        length, ret, disc, goal, abs_sum, sat = K.mc_rollout(policy.theta, p0, policy.table, gamma, env.max_steps, SATURATION, s1, s2)
        out = {
            "length": length,
            "episode_return": ret,
            "discounted_return": disc,
            "reached_goal": goal,
            "action_abs_mean": abs_sum / np.maximum(length, 1),
            "saturated_frac": sat / np.maximum(length, 1),
        }
        return {**out, "obs_sum": s1, "obs_sq": s2} if obs_stats else out
    if not obs_stats:
        return rollout(policy, env, positions, gamma)
    seen = _Visited(policy, env)
    out = rollout(seen, seen.env, positions, gamma)
    return {**out, "obs_sum": seen.sum, "obs_sq": seen.sq}


class _Visited:
    """A policy and its environment watched through one rollout: the sums of the observations each row's
    policy acted on while its episode ran (float64, one add per step in time order), and of their squares."""

    def __init__(self, policy: Policy, env: BatchedEnv):
        self.policy = policy
        self.env = _Watched(env, self)
        self.alive = np.ones(env.n, dtype=bool)
        self.sum: np.ndarray | None = None
        self.sq: np.ndarray | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float64)
        if self.sum is None:
            self.sum, self.sq = np.zeros(o.shape), np.zeros(o.shape)
        a = self.alive
        self.sum[a] += o[a]
        self.sq[a] += o[a] * o[a]
        return self.policy(obs)

    def stepped(self, obs, r, term, trunc) -> None:
        self.alive &= ~(term | trunc)


class _Recorded:
    """A policy and its environment watched through one rollout: each step of each row whose episode still runs,
    as a replay row ``s | a | r | s' | goal`` (float32, as a replay buffer stores it)."""

    def __init__(self, policy: Policy, env: BatchedEnv):
        self.policy = policy
        self.env = _Watched(env, self)
        self.n = env.n
        self.steps: list[np.ndarray] = []
        self._sa: tuple[np.ndarray, np.ndarray] | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = self.policy(obs)
        self._sa = (np.asarray(obs, dtype=np.float64).reshape(self.n, -1), np.asarray(a, dtype=np.float64).reshape(self.n, -1))
        return a

    def stepped(self, obs, r, term, trunc) -> None:
        s, a = self._sa
        o2 = np.asarray(obs, dtype=np.float64).reshape(self.n, -1)
        g = np.asarray(term, dtype=np.float64)[:, None]
        self.steps.append(np.concatenate([s, a, np.asarray(r, dtype=np.float64)[:, None], o2, g], axis=1).astype(np.float32))

    def rows(self, length: np.ndarray) -> np.ndarray:
        """Each row's first ``length[i]`` steps (its episode), row after row."""
        steps = np.stack(self.steps)  # [T, n, width]
        return np.ascontiguousarray(np.concatenate([steps[: int(length[i]), i] for i in range(self.n)]))


class _Watched:
    """``env`` as it is, its ``step`` telling :class:`_Visited` which rows' episodes ended (as ``rollout`` decides)."""

    def __init__(self, env: BatchedEnv, seen: _Visited):
        self._env, self._seen = env, seen

    def __getattr__(self, name):
        return getattr(self._env, name)

    def step(self, action):
        obs, r, term, trunc = self._env.step(action)
        self._seen.stepped(obs, r, term, trunc)
        return obs, r, term, trunc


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


class TorchAdam:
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


class TorchSGD:
    """Plain SGD on one flat ``[L, P]`` tensor, ``theta <- theta - lr g`` (torch.optim.SGD without momentum,
    dampening, weight decay or Nesterov: its ``param.add_(grad, alpha=-lr)``), with :class:`TorchAdam`'s state
    (moments ``m``, ``v``: zeros, never read, so that the state and the checkpoints have one layout; the step
    count ``t``, the engine's update count)."""

    def __init__(self, theta: torch.Tensor, lr: float):
        self.theta, self.lr = theta, lr
        self.m = torch.zeros_like(theta)
        self.v = torch.zeros_like(theta)
        self.t = 0

    def step(self, g: torch.Tensor) -> None:
        self.t += 1
        self.theta.add_(g, alpha=-self.lr)


class NumbaLearners:
    """What the numba engine's learners of every off-policy algorithm share: numpy arrays ``[L, ...]``, ``policy`` (a
    :class:`NumbaPolicy` on the current actor), ``buffer`` ``[L, capacity, row_width]``, ``steps`` (the update count),
    the arrays named by the class's ``STATE`` (every one checkpointed) and ``NETWORKS`` (the flat networks)."""

    name = "numba"
    NETWORKS: tuple[str, ...] = ()
    STATE: tuple[str, ...] = ()
    #: The update's kernel (a ``staticmethod``), called by :meth:`update`, and the random draws it takes after the
    #: minibatch indices (the keywords of :meth:`update`, in the kernel's order): for each, the dtype the kernel reads
    #: it in and how many values it reads per minibatch sample and action dimension (TD3's target noise 1, SAC's
    #: normals 2: ``[L, n_updates * k * N * act_dim]``).
    KERNEL: Callable | None = None
    DRAWS: dict[str, tuple[type, int]] = {}

    def update(self, idx: np.ndarray, n_updates: int, buffer: np.ndarray | None = None, **draws: np.ndarray) -> None:
        """``n_updates`` updates per learner in one call of :attr:`KERNEL`: ``KERNEL(*STATE, steps, n_updates, buffer,
        idx, *DRAWS, *_cfg)``; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]`` (the engine's buffer unless given).
        The shapes are checked first (:meth:`checked`)."""
        buf = self.buffer if buffer is None else buffer
        idx, extra = self.checked(idx, n_updates, draws)
        with FTZ:
            self.KERNEL(*(getattr(self, k) for k in self.STATE), self.steps, n_updates, buf, idx, *extra, *self._cfg)
        self.steps += n_updates

    def checked(self, idx: np.ndarray, n_updates: int, draws: dict[str, np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        """The minibatch indices ``[L, n_updates * N]`` (int64) and the :attr:`DRAWS` (each ``[L, n_updates * k * N *
        act_dim]``, in the kernel's order and dtype) of a kernel's call, their shapes checked: a kernel reads its arrays
        unchecked, and a short draw would be read past its end.  A wrong shape is one ``ValueError``."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        L = self.actor_theta.shape[0]
        if n_updates < 1 or idx.ndim != 2 or idx.shape[0] != L or idx.shape[1] % n_updates or idx.shape[1] == 0:
            raise ValueError(f"minibatch indices of shape {idx.shape} for {n_updates} updates of {L} learners: [L, n_updates * N] wanted")
        if set(draws) != set(self.DRAWS):
            raise ValueError(f"{type(self).__name__}'s update takes the draws {sorted(self.DRAWS)}, got {sorted(draws)}")
        N = idx.shape[1] // n_updates
        extra = [np.ascontiguousarray(draws[k], dtype=dtype) for k, (dtype, _) in self.DRAWS.items()]
        for (k, (_, per)), x in zip(self.DRAWS.items(), extra):
            want = (L, n_updates * per * N * self.actor.n_out)
            if x.shape != want:
                raise ValueError(f"{k} of shape {x.shape} for {n_updates} updates of {N} samples: [{want[0]}, {want[1]}] wanted")
        return idx, extra

    def hold(self, settings, actor: Controller, critic, capacity: int, nets: dict[str, torch.Tensor], targets: tuple[str, ...]) -> None:
        """The state every numba learner starts with (as :meth:`TorchLearners.hold`): the settings and networks' shapes,
        each flat network of ``nets`` (``name_theta``, a float32 copy of its ``[L, P]`` initial values), a copy of each
        named in ``targets`` as its target (``name_target``), an empty replay buffer of ``capacity`` rows, no update
        done, and the policy on the actor's memory."""
        self.s, self.actor, self.critic = settings, actor, critic
        for name, theta in nets.items():
            setattr(self, f"{name}_theta", theta.numpy().astype(np.float32, copy=True))
        for name in targets:
            setattr(self, f"{name}_target", getattr(self, f"{name}_theta").copy())
        L = self.actor_theta.shape[0]
        self.buffer = np.zeros((L, capacity, row_width(actor)), dtype=np.float32)
        self.steps = 0  # updates done (the same for every learner)
        self._rows = np.arange(L)
        self._tensors: dict[str, torch.Tensor] | None = None
        self.policy = NumbaPolicy(actor, self.actor_theta)  # shares memory: always the current actor

    def moments(self, **names: str) -> None:
        """For each ``key=name``, the Adam moments ``m_<key>``, ``v_<key>`` (zeros) of the array ``name_theta`` (or ``name``);
        the learner's ``STATE`` is its ``NETWORKS`` and these moments, in this order."""
        self.STATE = self.NETWORKS + tuple(f"{m}_{key}" for key in names for m in "mv")
        for key, name in names.items():
            theta = getattr(self, f"{name}_theta", None)
            theta = getattr(self, name) if theta is None else theta
            setattr(self, f"m_{key}", np.zeros_like(theta))
            setattr(self, f"v_{key}", np.zeros_like(theta))

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, slot] = rows  # _rows: arange(L), made once

    def set_steps(self, steps: int) -> None:
        self.steps = int(steps)

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self.STATE}

    def tensors(self) -> dict[str, torch.Tensor]:
        """The networks as torch tensors ``[L, P]`` sharing the arrays' memory (updated in place, so made once)."""
        if getattr(self, "_tensors", None) is None:
            self._tensors = {k: torch.from_numpy(getattr(self, k)) for k in self.NETWORKS}
        return self._tensors


class TorchLearners:
    """What the torch engine's learners of every off-policy algorithm share: torch tensors ``[L, ...]`` on ``device``,
    ``policy`` (a :class:`TorchPolicy` on the current actor), ``buffer`` ``[L, capacity, row_width]`` and the flat
    networks the class's ``NETWORKS`` names."""

    name = "torch"
    NETWORKS: tuple[str, ...] = ()

    def hold(self, settings, actor: Controller, critic, device: str, capacity: int, nets: dict[str, torch.Tensor], targets: tuple[str, ...]) -> None:
        """The state every torch learner starts with: the settings and networks' shapes, each flat network of ``nets``
        (``name_theta``: its ``[L, P]`` initial values) on ``device``, a copy of each named in ``targets`` as its target
        (``name_target``), an empty replay buffer of ``capacity`` rows, and the policy on the actor's memory."""
        self.s, self.actor, self.critic, self.device = settings, actor, critic, torch.device(device)
        for name, theta in nets.items():
            setattr(self, f"{name}_theta", theta.to(self.device).clone())
        for name in targets:
            setattr(self, f"{name}_target", getattr(self, f"{name}_theta").clone())
        L = self.actor_theta.shape[0]
        self.buffer = torch.zeros((L, capacity, row_width(actor)), dtype=torch.float32, device=self.device)
        self._rows = torch.arange(L, device=self.device)
        self.policy = TorchPolicy(actor, views(self.actor_theta, actor.shapes))  # shares memory: always the current actor

    def optimisers(self, **rates: tuple[str, float]) -> None:
        """For each ``key=(name, lr)``, the optimiser (:func:`optimiser`, at rate ``lr``) of the tensor ``name_theta``
        (or ``name``) as ``name_opt``; its moments are ``m_<key>`` and ``v_<key>`` in the state."""
        self.opts = {}
        for key, (name, lr) in rates.items():
            theta = getattr(self, f"{name}_theta", None)
            self.opts[key] = opt = optimiser(self.s, getattr(self, name) if theta is None else theta, lr)
            setattr(self, f"{name}_opt", opt)

    @property
    def steps(self) -> int:
        """The updates done: the count of the optimiser that stepped most (the critics', which step on every update)."""
        return max(opt.t for opt in self.opts.values())

    def set_steps(self, steps: int) -> None:
        for opt in self.opts.values():
            opt.t = int(steps)

    def state_arrays(self) -> dict[str, torch.Tensor]:
        out = dict(self.tensors())
        for key, opt in self.opts.items():
            out[f"m_{key}"], out[f"v_{key}"] = opt.m, opt.v
        return out

    def update(self, idx: np.ndarray, n_updates: int, buffer: torch.Tensor | None = None, **draws: np.ndarray) -> None:
        """``n_updates`` updates, the class's ``train(batch, **draws_k)`` on each minibatch in turn (:func:`minibatches`);
        update ``k``'s draws are the ``k``-th of ``n_updates`` equal parts of each draw's rows ``[L, n_updates X]``, as float32
        ``[L, X]``."""
        parts = {k: torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32)).to(self.device).view(len(idx), n_updates, -1) for k, v in draws.items()}
        with FTZ:
            for k, batch in enumerate(minibatches(self, idx, n_updates, buffer)):
                self.train(batch, **{name: d[:, k] for name, d in parts.items()})

    def td_target(self, s2: torch.Tensor, r: torch.Tensor, goal: torch.Tensor, actor_norm=None, critic_norm=None) -> torch.Tensor:
        """DDPG's target ``y = r + gamma Q'(s', mu'(s'))`` (times ``1 - goal`` with the terminal mask) through the target
        actor and critic (``actor_target``, ``critic_target``; their batch normalizations, in inference mode, when
        given), without gradient: the numba engine's :func:`acvsdps.numerics.blocks.td_target`."""
        c, actor, critic = self.s, self.actor, self.critic
        with torch.no_grad():
            a2 = actor(views(self.actor_target, actor.shapes), s2, GEMM, actor_norm)
            q_next = critic(views(self.critic_target, critic.shapes), s2, a2, GEMM, critic_norm)
            return r + c.gamma * (q_next * (1.0 - goal) if c.terminal_mask else q_next)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, torch.from_numpy(slot).to(self.device)] = torch.from_numpy(rows).to(torch.float32).to(self.device)

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: getattr(self, k) for k in self.NETWORKS}


#: The products of the torch engine's updates: batched matrix products (:func:`acvsdps.numerics.nets.gemm`)
GEMM = "gemm"


def optimiser(settings, theta: torch.Tensor, lr: float) -> TorchAdam | TorchSGD:
    """The optimiser of the flat ``[L, P]`` tensor ``theta``: Adam with the settings' betas and eps, or plain SGD
    with ``optimizer=sgd``."""
    if getattr(settings, "optimizer", "adam") == "sgd":
        return TorchSGD(theta, lr)
    return TorchAdam(theta, lr, settings.adam_betas, settings.adam_eps)


def minibatches(engine, idx: np.ndarray, n_updates: int, buffer=None):
    """The ``n_updates`` minibatches ``[L, N, width]`` of a torch engine's call, in order: minibatch ``k`` of learner
    ``l`` is ``buffer[l, idx[l, kN:(k+1)N]]`` (``buffer``: the engine's replay buffer unless given)."""
    buf = engine.buffer if buffer is None else torch.as_tensor(buffer).to(engine.device)
    idx_t = torch.from_numpy(np.ascontiguousarray(idx)).to(engine.device)
    N = idx_t.shape[1] // n_updates
    rows = engine._rows[:, None]  # arange(L), made once by the engine
    for k in range(n_updates):
        yield buf[rows, idx_t[:, k * N : (k + 1) * N]]


def split_rows(batch: torch.Tensor, ds: int, da: int) -> tuple[torch.Tensor, ...]:
    """A minibatch of replay rows ``[L, N, width]`` as ``s [L, N, ds], a [L, N, da], r, s2, goal`` (``r``, ``goal``:
    ``[L, N, 1]``; :func:`row_width`)."""
    return torch.split(batch, [ds, da, 1, ds, 1], dim=-1)


def gradient(output: torch.Tensor, wrt: torch.Tensor, **kw) -> torch.Tensor:
    """``d output / d wrt`` (``torch.autograd.grad`` of one tensor; ``grad_outputs``, ``retain_graph`` passed on)."""
    return torch.autograd.grad(output, wrt, **kw)[0]


def polyak_(target: torch.Tensor, theta: torch.Tensor, tau: float) -> None:
    """theta' <- (1 - tau) theta' + tau theta in place (torch's lerp, elementwise: the numba engine's :func:`acvsdps.numerics.kernels.polyak`)."""
    target.lerp_(theta, tau)
