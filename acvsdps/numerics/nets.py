"""Batched networks: a leading dimension of independent parameter sets, one forward pass for all.

Shapes: ``L`` independent learners (seeds, or CMA-ES candidates), ``N`` inputs each.

* controller (actor): ``2 -> h1 -> h2 -> 1`` (spec §2); hidden activations ``act1`` then tanh;
  output tanh (paper) or linear (original code).
* critic: ``state -> act1(20) -> [hidden, action] -> tanh(10) -> linear`` (spec §3); the action joins
  after the first hidden layer.

Weights are held as ``[L, fan_in, fan_out]``; a layer for all learners at once is a broadcast product and a
sum in a fixed order (:func:`fixed_sum`), so a learner's numbers never depend on the learners beside it.
The *flat parameter vector* (CMA-ES, saved final policies) uses ``torch.nn.Linear``'s layout,
``W1 [h1, 2], b1, W2 [h2, h1], b2, W3 [1, h2], b3`` flattened in that order (spec §2), so that
``torch.nn.utils.parameters_to_vector`` of the equivalent ``nn.Sequential`` gives the same vector.
That layout, the parameter counts and the critic's shapes are defined once, without torch, in
:mod:`acvsdps.core.controller` (which also has the NumPy forward pass the figures use).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from acvsdps.core import controller as C


def softplus(x: torch.Tensor) -> torch.Tensor:
    """log(1 + e^x) (linear above 20, as torch's softplus).  Written with exp/log1p because torch's
    fused softplus rounds a tensor's scalar tail differently from its vectorised part, which would
    make a learner's numbers depend on how many learners share the tensor."""
    return torch.where(x > 20.0, x, torch.log1p(torch.exp(x.clamp(max=20.0))))


def sigmoid(x: torch.Tensor) -> torch.Tensor:
    """1 / (1 + e^-x), the derivative of :func:`softplus` (same reason as there for not using torch's)."""
    return 1.0 / (1.0 + torch.exp(-x))


ACTIVATIONS = {"relu": torch.relu, "softplus": softplus, "tanh": torch.tanh, "linear": lambda x: x}

OUTPUT_INIT = 3e-4  # spec §2: the output layer is uniform in ±3e-4


def _uniform(gen: torch.Generator, shape: tuple[int, ...], bound: float) -> torch.Tensor:
    return (torch.rand(shape, generator=gen, dtype=torch.float64) * 2.0 - 1.0).mul_(bound).float()


def fixed_sum(x: torch.Tensor, dim: int, keepdim: bool = False) -> torch.Tensor:
    """``x.sum(dim)`` in an order fixed by ``x.shape[dim]`` alone, with elementwise adds only.

    Pairwise halving: ``n`` terms become ``n // 2`` sums ``x[k] + x[k + n // 2]``; an odd ``n`` sets its
    last term aside, and the terms set aside are added to the result at the end, last set aside first.
    No reduction kernel and no BLAS call is involved, and IEEE float addition is exact-rounded on every
    CPU and GPU, so one learner's sum never depends on the shape of the rest of the tensor (how many
    learners share it), the SIMD width, the BLAS, the number of threads or the device.  (torch's
    ``sum`` and ``bmm`` pick their blocking by the whole tensor's shape and the CPU: batched matrix
    products rounded differently for 4 learners than for 1 on an AVX2 CPU.)
    """
    dim = dim % x.ndim
    n = x.shape[dim]
    aside: list[torch.Tensor] = []
    while n > 4:
        h = n // 2
        parts = torch.split_with_sizes(x, [h, h, 1] if n % 2 else [h, h], dim)  # (one call: the ops are the cost here)
        if n % 2:
            aside.append(parts[2].select(dim, 0))
        x = parts[0] + parts[1]
        n = h
    t = x.unbind(dim)  # the last n <= 4 terms, by the same rule
    if n == 1:
        y = t[0]
    elif n == 2:
        y = t[0] + t[1]
    elif n == 3:
        y = (t[0] + t[1]) + t[2]
    else:
        y = (t[0] + t[2]) + (t[1] + t[3])
    for u in reversed(aside):
        y = y + u
    return y.unsqueeze(dim) if keepdim else y


def contract(x: torch.Tensor, W: torch.Tensor) -> torch.Tensor:
    """``x [L, N, i] @ W [L, i, o]`` as broadcast products and a :func:`fixed_sum` over ``i``: one
    learner's result does not depend on the others, the CPU or the device (a batched ``bmm`` does).

    The products are laid out ``[i, L, N, o]``, the summed index outermost, so that every add of the
    sum reads two contiguous halves (the speed of the sum is that of a copy)."""
    L, N, i = x.shape
    if i == 1:  # one term: the product itself
        return x * W
    prod = torch.empty((i, L, N, W.shape[-1]), dtype=x.dtype, device=x.device)
    torch.mul(x.permute(2, 0, 1).unsqueeze(-1), W.permute(1, 0, 2).unsqueeze(2), out=prod)
    return fixed_sum(prod, 0)


def affine(x: torch.Tensor, W: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``x [L, N, i] @ W [L, i, o] + b [L, 1, o]`` for every learner (:func:`contract`, then ``+ b``)."""
    return contract(x, W) + b


def gemm(x: torch.Tensor, W: torch.Tensor, b: torch.Tensor | None = None) -> torch.Tensor:
    """``x [L, N, i] @ W [L, i, o] (+ b [L, 1, o])`` as one batched matrix product (``torch.bmm``/``baddbmm``: the
    BLAS's or cuBLAS's GEMM), the torch engine's layers: fast at any size, its rounding the library's (what that does
    to a learner alone or batched: ``docs/design.md``, "The torch engine")."""
    return torch.bmm(x, W) if b is None else torch.baddbmm(b, x, W)


class Norm:
    """Batch normalization of one network on the torch engine (Ioffe & Szegedy 2015), for every learner: ``bn [L, 2U]``
    its ``[gamma | beta]`` and ``st [L, 2U]`` its running ``[mean | var]`` over its ``U`` normalised units (the input's,
    then each normalised layer's, in order: the numba engine's layout, :func:`acvsdps.numerics.kernels.table_units`).
    ``train``: the minibatch's mean and biased variance normalise, and the running statistics move in place towards
    its mean and unbiased variance (``r <- (1 - m) r + m x``); else the running statistics normalise.  ``layers``: how
    many of the network's first layers are normalised (its table's).  Each call is ``torch.nn.functional.batch_norm``
    (what ``torch.nn.BatchNorm1d`` runs, and its fused backward pass: the numba engine's formula) over the learners'
    units side by side as channels."""

    def __init__(self, bn: torch.Tensor, st: torch.Tensor, layers: int, train: bool, eps: float, momentum: float):
        self.bn, self.st, self.layers, self.train, self.eps, self.momentum = bn, st, int(layers), bool(train), eps, momentum
        self.U = st.shape[1] // 2

    def __call__(self, x: torch.Tensor, u0: int) -> torch.Tensor:
        """``x [L, N, w]`` (units ``u0..u0+w``) normalised."""
        L, N, w = x.shape
        U = self.U
        mean, var = self.st[:, u0 : u0 + w], self.st[:, U + u0 : U + u0 + w]
        rm, rv = mean.reshape(-1), var.reshape(-1)  # [L w] channels
        if self.train:  # contiguous copies for batch_norm to move in place, written back below
            rm, rv = rm.clone(), rv.clone()
        y = torch.nn.functional.batch_norm(x.transpose(0, 1).reshape(N, L * w), rm, rv, self.bn[:, u0 : u0 + w].reshape(-1),
                                           self.bn[:, U + u0 : U + u0 + w].reshape(-1), self.train, self.momentum, self.eps)  # fmt: skip
        if self.train:
            with torch.no_grad():
                mean.copy_(rm.view(L, w))
                var.copy_(rv.view(L, w))
        return y.view(N, L, w).transpose(0, 1)


def views(theta: torch.Tensor, shapes: list[tuple[int, int]]) -> list[torch.Tensor]:
    """Views ``[L, *shape]`` into a flat ``[L, P]`` parameter tensor, laid out one after another."""
    out, k = [], 0
    L = theta.shape[0]
    for shp in shapes:
        n = shp[0] * shp[1]
        out.append(theta[:, k : k + n].view(L, *shp))
        k += n
    assert k == theta.shape[1], (k, theta.shape)
    return out


def flatten(params: list[torch.Tensor]) -> torch.Tensor:
    """Inverse of :func:`views`: ``[L, P]`` from a list of ``[L, a, b]`` tensors."""
    L = params[0].shape[0]
    return torch.cat([p.detach().reshape(L, -1) for p in params], dim=1).contiguous()


class Controller:
    """The ``n_in -> h1 -> h2 -> ... -> n_out`` policy network (the paper's: two hidden layers), batched over ``L``
    parameter sets; hidden activations ``activation`` then ``later`` (:func:`acvsdps.core.controller.hidden_activations`).

    ``params`` is a list ``[W1, b1, W2, b2, W3, b3, ...]`` with ``W* [L, fan_in, fan_out]``, ``b* [L, 1, fan_out]``.
    """

    kind = "mlp"

    def __init__(self, hidden: tuple[int, ...], activation: str = "relu", output: str = "tanh", n_in: int = 2, n_out: int = 1,
                 later: str = "tanh"):  # fmt: skip
        self.hidden = tuple(int(h) for h in hidden)
        self.n_in, self.n_out = int(n_in), int(n_out)
        self.activation, self.output, self.later = activation, output, later
        self.act1 = ACTIVATIONS[activation]
        self.out = ACTIVATIONS[output]
        #: every layer's activation, the output's last
        self.acts = (*C.hidden_activations(activation, len(self.hidden), later), output)
        self.layer_shapes = C.layers(self.hidden, self.n_in, self.n_out)
        self.n_params = C.n_params(self.hidden, self.n_in, self.n_out)
        #: internal (batched) shapes of W1, b1, W2, b2, ... for :func:`views`
        self.shapes = [s for i, o in self.layer_shapes for s in ((i, o), (1, o))]

    def table(self, normalised: bool = False) -> np.ndarray:
        """The network's table for the numba engine (:func:`acvsdps.numerics.kernels.table`); ``normalised``: its
        hidden layers with batch normalization (and its input)."""
        from acvsdps.numerics.kernels import table

        return table(self.n_in, [o for _, o in self.layer_shapes], self.acts, normalised=len(self.hidden) if normalised else 0)

    def init(self, gens: list[torch.Generator]) -> list[torch.Tensor]:
        """Fresh parameters for each generator: each layer U(±1/sqrt(fan_in)), the output layer U(±3e-4)."""
        vecs = [self.init_vector(g) for g in gens]
        return self.from_vectors(torch.stack(vecs))

    def init_vector(self, gen: torch.Generator) -> torch.Tensor:
        """One freshly initialised flat vector, drawn in order W1, b1, W2, b2, ..."""
        parts = []
        for k, (i, o) in enumerate(self.layer_shapes):
            bound = OUTPUT_INIT if k == len(self.layer_shapes) - 1 else 1.0 / math.sqrt(i)
            parts.append(_uniform(gen, (o, i), bound).reshape(-1))
            parts.append(_uniform(gen, (o,), bound))
        return torch.cat(parts)

    def forward(self, params: list[torch.Tensor], x: torch.Tensor, products: str = "fixed", norm: Norm | None = None) -> torch.Tensor:
        """``x [L, N, n_in] -> action [L, N, n_out]``; ``products``: ``"fixed"``, every layer a fixed-order sum
        (:func:`affine`: a learner's numbers independent of the batch, the CPU and the device), or ``"gemm"``
        (:func:`gemm`: the torch engine's update); ``norm``: batch normalization of the input and of the hidden
        layers' pre-activations (the torch engine's ``batch_norm=true``)."""
        dense = gemm if products == "gemm" else affine
        return ACTIVATIONS[self.acts[-1]](dense(self.trunk(params, x, products, norm), params[-2], params[-1]))

    def trunk(self, params: list[torch.Tensor], x: torch.Tensor, products: str = "fixed", norm: Norm | None = None) -> torch.Tensor:
        """The last hidden layer's activations ``[L, N, h]`` (SAC's log-std head reads them); ``products``, ``norm`` as
        :meth:`forward`'s."""
        h, dense = (x if norm is None else norm(x, 0)), (gemm if products == "gemm" else affine)
        u = self.n_in
        for l, (W, b, act) in enumerate(zip(params[0:-2:2], params[1:-2:2], self.acts[:-1])):
            z = dense(h, W, b)
            if norm is not None and l < norm.layers:
                z, u = norm(z, u), u + z.shape[-1]
            h = ACTIVATIONS[act](z)
        return h

    __call__ = forward

    # -- flat vectors (nn.Linear layout) ---------------------------------------------------------
    def from_vectors(self, vecs: torch.Tensor | np.ndarray) -> list[torch.Tensor]:
        """``[L, n_params]`` flat vectors -> batched parameter list (float32)."""
        v = torch.as_tensor(vecs, dtype=torch.float32)
        if v.ndim == 1:
            v = v[None]
        L = v.shape[0]
        blocks = C.unpack(v, self.hidden, self.n_in, self.n_out)  # W [L, o, i], b [L, o] (nn.Linear layout)
        out = []
        for W, b in zip(blocks[0::2], blocks[1::2]):
            out += [W.transpose(1, 2).contiguous(), b.reshape(L, 1, -1).contiguous()]
        return out

    def to_vectors(self, params: list[torch.Tensor]) -> torch.Tensor:
        """Batched parameter list -> ``[L, n_params]`` flat vectors."""
        L = params[0].shape[0]
        parts = []
        for W, b in zip(params[0::2], params[1::2]):
            parts.append(W.detach().transpose(1, 2).reshape(L, -1))
            parts.append(b.detach().reshape(L, -1))
        return torch.cat(parts, dim=1)


    @property
    def first_out(self) -> int:
        """Outputs of the first layer (``W1 [h1, n_in] | b1`` open the flat vector: ARS V2 folds its state
        normalisation into them)."""
        return int(self.hidden[0])


class FlatController:
    """A controller of a direct search that is not the MLP (:data:`acvsdps.core.controller.KINDS`): its
    parameter count, its fresh vector and what acts for it (:func:`acvsdps.numerics.engines.make_policy`).

    ``linear``: ``out(W x + b)``, ``W [n_out, n_in]`` then ``b`` (the MLP's first-layer layout); ``dmp``: an
    open-loop DMP of ``basis`` Gaussians per action over ``steps`` environment steps, its output squashed by
    ``out`` (:func:`acvsdps.core.controller.dmp_trajectory`).  Both start, as the MLP's output layer does,
    from each parameter U(+-3e-4) (spec §2's output-layer initialisation: a controller that first acts
    almost nothing)."""

    def __init__(self, kind: str, activation: str = "relu", output: str = "tanh", n_in: int = 2, n_out: int = 1,
                 basis: int = 10, steps: int = 200):  # fmt: skip
        if kind not in ("linear", "dmp"):
            raise ValueError(f"FlatController is the linear or dmp controller, not {kind!r}")
        self.kind, self.activation, self.output = kind, activation, output
        self.n_in, self.n_out = int(n_in), int(n_out)
        self.basis, self.steps = int(basis), int(steps)
        self.hidden: tuple[int, ...] = ()
        self.n_params = C.kind_n_params(kind, (), self.n_in, self.n_out, self.basis)

    @property
    def first_out(self) -> int:
        """``W [n_out, n_in] | b`` open the linear controller's vector, as the MLP's first layer its."""
        if self.kind != "linear":
            raise ValueError("a DMP reads no observations: nothing to normalise")
        return self.n_out

    def init_vector(self, gen: torch.Generator) -> torch.Tensor:
        return _uniform(gen, (self.n_params,), OUTPUT_INIT)


def make_controller(kind: str, hidden: tuple[int, int], activation: str = "relu", output: str = "tanh", n_in: int = 2,
                    n_out: int = 1, basis: int = 10, steps: int = 200, later: str = "tanh") -> Controller | FlatController:  # fmt: skip
    """The controller of ``kind`` (:data:`acvsdps.core.controller.KINDS`): the MLP of ``hidden`` sizes (hidden
    activations ``activation`` then ``later``), or a :class:`FlatController`."""
    if kind == "mlp":
        return Controller(hidden, activation, output, n_in, n_out, later)
    return FlatController(kind, activation, output, n_in, n_out, basis, steps)


class Critic:
    """Q(s, a), batched over ``L`` learners: the paper's ``s -> act1(c1) -> tanh(W2 h1 + Wa a + b2) (c2) -> linear``
    (``action="hidden"``: the action joins the second layer), or ``Q(concat(s, a))`` (``action="input"``), with any
    number of hidden layers (activations ``activation`` then ``later``).

    ``params``: the blocks of :func:`acvsdps.core.controller.critic_shapes` (the paper's ``[W1, b1, W2, Wa, b2, W3,
    b3]``).  The second layer's ``W2``/``b2`` are the weights the spec's L2 term penalises.
    """

    def __init__(self, hidden: tuple[int, ...] = (20, 10), activation: str = "relu", n_state: int = 2, n_action: int = 1,
                 action: str = "hidden", later: str = "tanh"):  # fmt: skip
        self.hidden = tuple(int(h) for h in hidden)
        self.activation, self.later, self.action = activation, later, action
        self.act1 = ACTIVATIONS[activation]
        self.n_state, self.n_action = n_state, n_action
        self.join = C.CRITIC_ACTIONS[action]  # the affine layer the action joins
        self.acts = (*C.hidden_activations(activation, len(self.hidden), later), "linear")
        #: internal shapes of its blocks for :func:`views`
        self.shapes = C.critic_shapes(self.hidden, n_state, n_action, action)
        self.n_params = C.critic_n_params(self.hidden, n_state, n_action, action)

    def table(self, normalised: bool = False) -> np.ndarray:
        """The critic's table for the numba engine (:func:`acvsdps.numerics.kernels.table`); ``normalised``: batch
        normalization on its input and on every layer before the action joins."""
        from acvsdps.numerics.kernels import table

        return table(self.n_state, (*self.hidden, 1), self.acts, self.n_action, self.join, normalised=self.join if normalised else 0)

    def init(self, gens: list[torch.Generator]) -> list[torch.Tensor]:
        """U(±1/sqrt(fan_in)) per layer (the layer the action joins: fan_in counts the action), the output layer
        U(±3e-4); drawn per layer ``W [fan_out, fan_in]`` (the state's or the previous layer's inputs), then ``Wa
        [fan_out, a]`` when the action joins it, then ``b``."""
        sizes = [self.n_state, *self.hidden, 1]
        per = []
        for g in gens:
            blocks = []
            for l, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
                last = l == len(sizes) - 2
                bound = OUTPUT_INIT if last else 1.0 / math.sqrt(i + (self.n_action if l == self.join else 0))
                blocks.append(_uniform(g, (o, i), bound).T)
                if l == self.join:
                    blocks.append(_uniform(g, (o, self.n_action), bound).T)
                blocks.append(_uniform(g, (o,), bound)[None])
            per.append(blocks)
        return [torch.stack([p[k] for p in per]).contiguous() for k in range(len(per[0]))]

    def forward(self, params: list[torch.Tensor], s: torch.Tensor, a: torch.Tensor, products: str = "fixed", norm: Norm | None = None) -> torch.Tensor:
        """``s [L, N, n_state], a [L, N, n_action] -> Q [L, N, 1]``; ``products`` as :meth:`Controller.forward`'s;
        ``norm``: batch normalization of the state and of the layers before the action joins."""
        h, k, u = (s if norm is None else norm(s, 0)), 0, self.n_state
        dense, product = (gemm, gemm) if products == "gemm" else (affine, contract)
        for l, act in enumerate(self.acts):
            W = params[k]
            if l == self.join:
                z = dense(h, W, params[k + 2]) + product(a, params[k + 1])  # one action: a [L,N,1] * Wa [L,1,c]
                k += 3
            else:
                z = dense(h, W, params[k + 1])
                k += 2
            if norm is not None and l < norm.layers:
                z, u = norm(z, u), u + z.shape[-1]
            h = ACTIVATIONS[act](z)
        return h

    @property
    def penalised(self) -> tuple[int, int]:
        """The blocks (indices into :attr:`shapes`) of the second layer's ``W`` and ``b``, which the paper's L2 term
        penalises (not the action's weights ``Wa``)."""
        k = 2 if self.join != 0 else 3  # the first layer's blocks: W, b (and Wa when the action joins it)
        return k, k + (2 if self.join == 1 else 1)

    __call__ = forward
