"""The controller (spec §2) without torch: its flat parameter layout, its parameter count, the critic's
count, and a NumPy forward pass.

One copy of each: :mod:`acvsdps.numerics.nets` (the batched torch networks) takes its shapes and counts from
here, :mod:`acvsdps.config` its parameter counts, :mod:`acvsdps.analysis` (Fig. 1's policy map and
trajectory) the forward pass.  Nothing here imports torch, and nothing imports NumPy at module level,
so that :mod:`acvsdps.config` (imported by the CLI at start-up) can count parameters for free.

The controller is ``2 -> h1 -> h2 -> 1`` on the mountain car, ``n_in -> h1 -> h2 -> n_out`` on a task with
``n_in`` observations and ``n_out`` actions (:func:`acvsdps.envs.env_dims`; the size presets are the hidden sizes):
``act1(W1 x + b1) -> tanh(W2 h + b2) -> out(W3 h + b3)``,
``act1`` relu or softplus, ``out`` tanh (paper) or linear (original code).  Its *flat vector* (what
CMA-ES searches, what a run saves as ``final_params``/``best_params``) is ``torch.nn.Linear``'s layout,
each layer's weight ``[fan_out, fan_in]`` row-major and then its bias, layer after layer::

    W1 [h1, 2] | b1 [h1] | W2 [h2, h1] | b2 [h2] | W3 [1, h2] | b3 [1]

so ``torch.nn.utils.parameters_to_vector`` of the equivalent ``nn.Sequential`` gives the same vector.
(The engines hold the same numbers in an internal layout, each weight transposed to ``[fan_in,
fan_out]``: :class:`acvsdps.numerics.nets.Controller`'s ``shapes`` and :func:`acvsdps.numerics.nets.views`.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def names(depth: int) -> tuple[str, ...]:
    """Names of the flat vector's blocks, in order, for ``depth`` affine layers: ``W1, b1, W2, b2, ...``."""
    return tuple(f"{k}{l}" for l in range(1, depth + 1) for k in ("W", "b"))


#: Names of the paper's controller's blocks (two hidden layers), in order (see the module docstring).
NAMES = names(3)


def layers(hidden: Sequence[int], n_in: int = 2, n_out: int = 1) -> list[tuple[int, int]]:
    """``(fan_in, fan_out)`` of each layer: ``[(2, h1), (h1, h2), (h2, 1)]`` for the paper's two hidden layers
    (any number of hidden layers: one more pair each)."""
    sizes = [int(n_in), *(int(h) for h in hidden), int(n_out)]
    if len(sizes) < 3:
        raise ValueError("a controller has at least one hidden layer")
    return list(zip(sizes[:-1], sizes[1:]))


def layout(hidden: Sequence[int], n_in: int = 2, n_out: int = 1) -> list[tuple[str, tuple[int, ...], int]]:
    """The flat vector's blocks: ``(name, shape, offset)`` for W1, b1, W2, b2, ... (nn.Linear layout).

    5x5: ``W1 (5, 2) at 0, b1 (5,) at 10, W2 (5, 5) at 15, b2 (5,) at 40, W3 (1, 5) at 45, b3 (1,) at 50``."""
    out, k = [], 0
    shapes = layers(hidden, n_in, n_out)
    nm = names(len(shapes))
    for j, (i, o) in enumerate(shapes):
        for name, shape in ((nm[2 * j], (o, i)), (nm[2 * j + 1], (o,))):
            out.append((name, shape, k))
            k += math.prod(shape)
    return out


def n_params(hidden: Sequence[int], n_in: int = 2, n_out: int = 1) -> int:
    """Weights plus biases of the controller (spec §2): 5x5 -> 51, 20x10 -> 281."""
    return sum((i + 1) * o for i, o in layers(hidden, n_in, n_out))


#: Where the action joins a critic: ``hidden`` - its second layer, after the first hidden layer (the paper's and
#: Lillicrap et al.'s critic); ``input`` - with the state at its input, ``Q(concat(s, a))`` (Stable-Baselines3's
#: and rl-baselines3-zoo's ``ContinuousCritic``).  Their indices: the affine layer the action joins.
CRITIC_ACTIONS = {"hidden": 1, "input": 0}


def critic_shapes(hidden: Sequence[int] = (20, 10), n_state: int = 2, n_action: int = 1, action: str = "hidden") -> list[tuple[int, int]]:
    """The critic's blocks as the engines hold them, layer after layer ``W [fan_in, fan_out]``, then ``Wa [a,
    fan_out]`` when the action joins the layer, then ``b [1, fan_out]``: the paper's (the action joining the
    second layer) ``W1 [s, c1], b1 [1, c1], W2 [c1, c2], Wa [a, c2], b2 [1, c2], W3 [c2, 1], b3 [1, 1]``; with the
    action at the input ``W1 [s, c1], Wa [a, c1], b1 [1, c1], W2 [c1, c2], b2 [1, c2], W3 [c2, 1], b3 [1, 1]``
    (``nn.Linear(s + a, c1)``'s weight, the state's rows then the action's)."""
    join = CRITIC_ACTIONS[action]
    sizes = [int(n_state), *(int(h) for h in hidden), 1]
    if join >= len(sizes) - 2:
        raise ValueError(f"the action joins the critic's layer {join + 1}: it has {len(sizes) - 2} hidden layer(s)")
    out = []
    for l, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
        out.append((i, o))
        if l == join:
            out.append((int(n_action), o))
        out.append((1, o))
    return out


def critic_n_params(hidden: Sequence[int] = (20, 10), n_state: int = 2, n_action: int = 1, action: str = "hidden") -> int:
    """Weights plus biases of the critic: 20x10 -> 291 (either place of the action)."""
    return sum(a * b for a, b in critic_shapes(hidden, n_state, n_action, action))


def unpack(vecs: Any, hidden: Sequence[int], n_in: int = 2, n_out: int = 1) -> list[Any]:
    """Views of W1, b1, W2, b2, W3, b3 (nn.Linear shapes) into flat vectors ``[..., n_params]``.

    Works on NumPy arrays and torch tensors alike (slicing and ``reshape`` only); leading dimensions
    are kept (``[L, n_params]`` gives ``W1 [L, h1, 2]`` and so on).  Raises ``ValueError`` when the
    last dimension is not the controller's parameter count."""
    need = n_params(hidden, n_in, n_out)
    if vecs.shape[-1] != need:
        raise ValueError(f"parameter vector has {vecs.shape[-1]} entries, a {size_label(hidden)} controller needs {need}")
    lead = tuple(vecs.shape[:-1])
    return [vecs[..., k : k + math.prod(shape)].reshape(*lead, *shape) for _, shape, k in layout(hidden, n_in, n_out)]


def _activation(name: str):
    import numpy as np

    return {"relu": lambda x: np.maximum(x, 0.0), "softplus": lambda x: np.logaddexp(0.0, x), "tanh": np.tanh, "linear": lambda x: x}[name]


def size_label(hidden: Sequence[int]) -> str:
    """The hidden sizes as the size presets name them: ``5x5``, ``400x300``, ``64x64x64``."""
    return "x".join(str(int(h)) for h in hidden)


def hidden_activations(activation: str, depth: int, later: str = "tanh") -> tuple[str, ...]:
    """The activations of ``depth`` hidden layers: ``activation`` on the first, ``later`` on the others (the paper's
    controller and critic: relu or softplus, then tanh)."""
    return (activation, *([later] * (int(depth) - 1)))


def forward(params: Any, hidden: Sequence[int], obs: Any, activation: str = "relu", output: str = "tanh",
            n_in: int = 2, n_out: int = 1, later: str = "tanh") -> Any:
    """The controller in NumPy, float64: one flat vector ``params [n_params]`` and ``obs [N, n_in]`` ->
    actions ``[N]`` (``[N, n_out]`` when ``n_out > 1``).  ``act1(W1 x + b1) -> tanh(W2 h + b2) -> out(W3 h + b3)``
    (with more hidden layers, ``later`` after the first: :func:`hidden_activations`).

    Batched: ``params [L, n_params]`` (``L`` controllers) and ``obs [L, N, n_in]`` (each controller's own
    ``N`` observations) -> ``[L, N]`` (``[L, N, n_out]``); any leading dimensions of ``params`` work the same way.

    The engines compute in float32 (the numba one with a rational tanh); this agrees with them to
    float32 rounding (``tests/test_nets_config.py``)."""
    import numpy as np

    blocks = unpack(np.asarray(params, dtype=np.float64), hidden, n_in, n_out)
    acts = (*hidden_activations(activation, len(hidden), later), output)
    lead = blocks[0].shape[:-2]
    h = np.asarray(obs, dtype=np.float64).reshape(*lead, -1, n_in)
    for (W, b), act in zip(zip(blocks[0::2], blocks[1::2]), acts):
        h = _activation(act)(h @ np.swapaxes(W, -1, -2) + b[..., None, :])
    return h[..., 0] if n_out == 1 else h


# -- the other controllers of a direct search (issues 19, 20): a linear map and an open-loop DMP ----------
#: The controller kinds: ``mlp`` (the paper's network above), ``linear`` (``W x + b``, ARS's policy class)
#: and ``dmp`` (an open-loop Dynamic Movement Primitive, Ijspeert et al. 2013: its output is the action).
KINDS = ("mlp", "linear", "dmp")

#: The DMP's constants (Ijspeert et al. 2013, section 2.1, and their usual values): the transformation
#: system's gains alpha_z = 25, beta_z = alpha_z / 4 (critically damped), and the canonical system's decay,
#: chosen so that ``x`` falls from 1 to 0.01 over the movement's duration (``x(1) = exp(-alpha_x) = 0.01``).
DMP_ALPHA_Z = 25.0
DMP_BETA_Z = DMP_ALPHA_Z / 4.0
DMP_ALPHA_X = math.log(100.0)
#: The units of the DMP's weights: the forcing term is ``DMP_GAIN alpha_z beta_z f(x)``, so that weights of
#: about 1 move the output by about 1 (measured: the phase's decay and the system's lag leave about 0.14 of a
#: weight's value in the output) and a search's step size of about 1 (CMA-ES's 0.5) explores the whole range
#: of the action; ``docs/deviations.md``.
DMP_GAIN = 10.0


def linear_n_params(n_in: int = 2, n_out: int = 1) -> int:
    """``W [n_out, n_in]`` and ``b [n_out]``: 3 on the mountain car, 18 on Swimmer (8 observations, 2 actions)."""
    return int(n_out) * (int(n_in) + 1)


def dmp_n_params(basis: int, n_out: int = 1) -> int:
    """Per action: ``basis`` weights of the forcing term, then the goal ``g``: ``n_out * (basis + 1)``."""
    return int(n_out) * (int(basis) + 1)


def kind_n_params(kind: str, hidden: Sequence[int], n_in: int = 2, n_out: int = 1, basis: int = 10) -> int:
    """The parameter count of a controller of ``kind`` (:data:`KINDS`) on a task of ``n_in`` observations and
    ``n_out`` actions (``hidden`` is the MLP's, ``basis`` the DMP's)."""
    if kind == "mlp":
        return n_params(hidden, n_in, n_out)
    if kind == "linear":
        return linear_n_params(n_in, n_out)
    if kind == "dmp":
        return dmp_n_params(basis, n_out)
    raise ValueError(f"unknown controller {kind!r}: choose one of {', '.join(KINDS)}")


def kind_label(kind: str, hidden: Sequence[int], basis: int = 10) -> str:
    """The controller's name in the logs' ``size`` partition and the report: ``5x5`` (the MLP's hidden
    sizes), ``linear``, ``dmp10`` (a DMP of 10 basis functions)."""
    if kind == "mlp":
        return size_label(hidden)
    return "linear" if kind == "linear" else f"dmp{int(basis)}"


def _fixed_affine(W: Any, b: Any, x: Any) -> Any:
    """``b + sum_i W[..., :, i] x[..., i]`` added in the order i = 0, 1, ... with elementwise operations only
    (no BLAS, no reduction kernel), so that a row's result depends neither on the rows beside it nor on the
    CPU (as the numba engine's sums; :mod:`acvsdps.numerics.kernels`).  ``W [..., o, i]``, ``b [..., o]``,
    ``x [..., N, i]`` -> ``[..., N, o]``."""
    y = b[..., None, :] + 0.0 * x[..., :1]
    for i in range(x.shape[-1]):
        y = y + W[..., None, :, i] * x[..., i : i + 1]
    return y


#: Eigen's ``generic_fast_tanh_float`` (the numba engine's ``tanh32``, :mod:`acvsdps.numerics.kernels`, takes its
#: constants from here): ``tanh(x) = x P(x^2) / Q(x^2)`` on ``[-c, c]`` in float32, +-1 beyond, ``x`` itself below TINY.
TANH32_CLAMP = 7.90531110763549805
TANH32_TINY = 0.0004
TANH32_P = (-2.76076847742355e-16, 2.00018790482477e-13, -8.60467152213735e-11, 5.12229709037114e-08,
            1.48572235717979e-05, 6.37261928875436e-04, 4.89352455891786e-03)  # A13 .. A1, Horner's order
TANH32_Q = (1.19825839466702e-06, 1.18534705686654e-04, 2.26843463243900e-03, 4.89352518554385e-03)  # B6 .. B0


def tanh32(a: Any) -> Any:
    """The engines' float32 rational tanh in NumPy, elementwise: the same operations in the same order as
    :func:`acvsdps.numerics.kernels.tanh32`, each IEEE-rounded, so the same bits (tested)."""
    import numpy as np

    f = np.float32
    a = np.asarray(a, dtype=f)
    x = np.minimum(np.maximum(a, f(-TANH32_CLAMP)), f(TANH32_CLAMP))
    x2 = x * x
    p = x2 * f(TANH32_P[0]) + f(TANH32_P[1])
    for k in TANH32_P[2:]:
        p = p * x2 + f(k)
    p = x * p
    q = x2 * f(TANH32_Q[0]) + f(TANH32_Q[1])
    for k in TANH32_Q[2:]:
        q = q * x2 + f(k)
    return np.where(np.abs(a) < f(TANH32_TINY), x, p / q)


def squash(y: Any, output: str) -> Any:
    """The output's squashing: ``tanh`` as the engines compute it (float32, :func:`tanh32`: the same tanh as
    the MLP controller's) or ``linear``."""
    import numpy as np

    return y if output == "linear" else tanh32(y).astype(np.float64)


def linear_forward(params: Any, obs: Any, output: str = "tanh", n_in: int = 2, n_out: int = 1) -> Any:
    """The linear controller, ``out(W x + b)`` (``output`` tanh or linear), for ``params [...,
    n_out * (n_in + 1)]`` laid out ``W [n_out, n_in]`` row-major, then ``b`` (``torch.nn.Linear``'s layout, as
    the MLP's first layer), and ``obs [..., N, n_in]`` -> ``[..., N]`` (``[..., N, n_out]`` when ``n_out > 1``),
    as :func:`forward`.  float64 with fixed-order sums (:func:`_fixed_affine`); the engines use this very
    function (:class:`acvsdps.numerics.engines.FlatPolicy`, through :func:`policy`)."""
    import numpy as np

    p = np.asarray(params, dtype=np.float64)
    if p.shape[-1] != linear_n_params(n_in, n_out):
        raise ValueError(f"parameter vector has {p.shape[-1]} entries, a linear controller needs {linear_n_params(n_in, n_out)}")
    lead = p.shape[:-1]
    W = p[..., : n_in * n_out].reshape(*lead, n_out, n_in)
    b = p[..., n_in * n_out :]
    x = np.asarray(obs, dtype=np.float64).reshape(*lead, -1, n_in)
    y = squash(_fixed_affine(W, b, x), output)
    return y[..., 0] if n_out == 1 else y


def dmp_basis(basis: int) -> tuple[Any, Any]:
    """Centres ``c_i`` and widths ``h_i`` of the forcing term's ``basis`` Gaussians ``psi_i(x) =
    exp(-h_i (x - c_i)^2)`` in the phase ``x``: centres equally spaced in time, ``c_i = exp(-alpha_x i / (K -
    1))``, and each width set by the distance to the next centre, ``h_i = 1 / (c_{i+1} - c_i)^2`` (the last
    one's the previous distance), so neighbours cross near half their height (the usual placement, e.g.
    dmpbbo's and pydmps')."""
    import numpy as np

    K = int(basis)
    c = np.array([math.exp(-DMP_ALPHA_X * i / max(K - 1, 1)) for i in range(K)])
    d = np.abs(np.diff(c)) if K > 1 else np.array([1.0])
    d = np.append(d, d[-1])
    return c, 1.0 / d**2


class DMP:
    """``L`` open-loop DMPs advanced one environment step at a time, float64 (:func:`dmp_trajectory` says
    the equations).  ``params [..., n_out * (basis + 1)]``; :meth:`next` returns the output ``[..., n_out]``
    of the current step (before the squashing) and advances.  The engines act with it
    (:class:`acvsdps.numerics.engines.FlatPolicy`, through :func:`policy`) and the figures draw it: one implementation."""

    def __init__(self, params: Any, basis: int, steps: int, n_out: int = 1):
        import numpy as np

        K, n_out = int(basis), int(n_out)
        p = np.asarray(params, dtype=np.float64)
        if p.shape[-1] != dmp_n_params(K, n_out):
            raise ValueError(f"parameter vector has {p.shape[-1]} entries, a DMP of {K} basis functions needs {dmp_n_params(K, n_out)}")
        p = p.reshape(*p.shape[:-1], n_out, K + 1)
        self.w, self.g = p[..., :K], p[..., K]
        self.c, self.h = dmp_basis(K)
        self.ds = 1.0 / int(steps)
        self.y = np.zeros(self.g.shape)
        self.z = np.zeros(self.g.shape)
        self.x = 1.0

    def forcing(self) -> Any:
        """``f(x) = x sum_i psi_i(x) w_i / sum_i psi_i(x)``, the weights summed in order (no BLAS)."""
        psi = [math.exp(-h * (self.x - c) ** 2) for c, h in zip(self.c, self.h)]
        total = math.fsum(psi)
        f = 0.0 * self.g
        for i, q in enumerate(psi):
            f = f + self.w[..., i] * (q / total)
        return self.x * f

    def next(self) -> Any:
        y = self.y
        dz = DMP_ALPHA_Z * (DMP_BETA_Z * (self.g - self.y) - self.z) + (DMP_GAIN * DMP_ALPHA_Z * DMP_BETA_Z) * self.forcing()
        self.y = self.y + self.ds * self.z
        self.z = self.z + self.ds * dz
        self.x = self.x - self.ds * DMP_ALPHA_X * self.x
        return y


def dmp_trajectory(params: Any, basis: int, steps: int, length: int, n_out: int = 1, output: str = "linear") -> Any:
    """The DMP's actions at each of ``length`` environment steps: ``[..., length, n_out]`` (float64), for
    ``params [..., n_out * (basis + 1)]`` (per action: the weights ``w_1..w_K``, then the goal ``g``), squashed
    by ``output`` (tanh or linear: the action the controller sends).

    The movement lasts ``steps`` environment steps (``tau`` = that duration, time ``s = t / steps`` in [0, 1]);
    after it the phase goes on decaying and the output settles on its goal.  Per action, from ``y(0) = 0``,
    ``z(0) = 0``, ``x(0) = 1``, one explicit Euler step of ``ds = 1 / steps`` per environment step (the output at
    step ``t`` is ``y(t)``)::

        x' = -alpha_x x
        z' = alpha_z (beta_z (g - y) - z) + G alpha_z beta_z f(x),   f(x) = x sum_i psi_i(x) w_i / sum_i psi_i(x)
        y' = z

    The forcing term is scaled by ``G alpha_z beta_z`` (``G`` = :data:`DMP_GAIN`) so that weights of about 1
    move the output by about 1, the scale the searches' step sizes suit; Ijspeert et al. scale it by ``(g -
    y0)``, which is 0 here (the movement starts at the zero action; ``docs/deviations.md``)."""
    import numpy as np

    d = DMP(params, basis, steps, n_out)
    out = np.stack([d.next() for _ in range(int(length))], axis=-2)
    return squash(out, output)


def describe(kind: str, hidden: Sequence[int], basis: int = 10, steps: int = 200) -> tuple:
    """The controller as the analysis passes it around (its ``hidden``): the MLP's hidden sizes ``(h1, h2, ...)``,
    ``("linear",)`` or ``("dmp", basis, steps)``."""
    if kind == "mlp":
        return tuple(int(h) for h in hidden)
    return ("linear",) if kind == "linear" else ("dmp", int(basis), int(steps))


def described_n_params(desc: Sequence, n_in: int = 2, n_out: int = 1) -> int:
    """The parameter count of a controller :func:`describe` gave (:func:`kind_n_params` of its kind)."""
    kind = desc[0] if desc and isinstance(desc[0], str) else "mlp"
    return kind_n_params(kind, desc, n_in, n_out, basis=desc[1] if kind == "dmp" else 10)


def open_loop(desc: Sequence) -> bool:
    """Whether the controller reads no observation (a DMP): it has no map over the states to draw."""
    return bool(desc) and desc[0] == "dmp"


def policy(params: Any, desc: Sequence, activation: str = "relu", output: str = "tanh", n_in: int = 2, n_out: int = 1, later: str = "tanh"):
    """The controller as a function of the observations, float64, for one batch of episodes that start
    together: ``act(obs [..., N, n_in]) -> [..., N]`` (``[..., N, n_out]`` with several actions), one call per
    step from the episode's first (a DMP counts the calls: it is open-loop and ignores ``obs`` but for its
    shape).  ``params [..., P]`` as :func:`forward`; ``desc`` what :func:`describe` gave; ``later``: the MLP's
    hidden layers after the first."""
    import numpy as np

    if desc and desc[0] == "linear":
        return lambda obs: linear_forward(params, obs, output, n_in, n_out)
    if desc and desc[0] == "dmp":
        dmp = DMP(params, desc[1], desc[2], n_out)

        def act(obs: Any) -> Any:
            y = squash(dmp.next(), output)  # [..., n_out]
            x = np.asarray(obs)
            y = np.broadcast_to(y[..., None, :], (*y.shape[:-1], x.shape[-2], n_out)) if x.ndim >= 2 else y
            return y[..., 0] if n_out == 1 else y

        return act
    return lambda obs: forward(params, desc, obs, activation, output, n_in, n_out, later)
