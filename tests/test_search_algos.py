"""sep-CMA-ES, CEM and OpenAI-ES (issue 19): each against its reference, run through the search family.

- sep-CMA-ES: pycma's own ``CMAEvolutionStrategy`` with ``CMA_diagonal=True``, made here with the same options
  and the same random source, told the fitness values the family computed: candidates, means and step sizes
  exactly equal; and the same run as ``cmaes --cma-diagonal``.
- CEM: CEM-RL's ``sepCEM`` (apourchot/CEM-RL ``ES.py``) written here as a plain NumPy loop, its
  ``np.random.randn`` the seed's ``cem`` generator: candidates and means exactly equal when the reference sums
  over the elites in order, as the strategy does; equal to float rounding (1e-12) with its literal BLAS ``@``.
- OpenAI-ES: openai/evolution-strategies-starter's master loop (``es.py``) and ``Adam`` (``optimizers.py``)
  written here as a plain NumPy loop (float64; the reference's float32 is deviation 55): exactly equal with
  the sum over pairs in order, to float rounding with ``np.dot``.
- their parts: mirrored pairs, centred ranks, elite weights, the added noise's decay, weight decay;
- their settings' ranges (one-line errors) and the shared ``--generations``/``--popsize`` options.

The contract (counts, batching, determinism, checkpoint through a file) is tests/test_contract.py's, which
covers these three by their registration.  Tiny runs: :class:`~acvsdps.testing.FixedLengthEnv`, 5x5.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from acvsdps.algos.cem.backend import CEMStrategy, elite_weights
from acvsdps.algos.cem.settings import CEMSettings
from acvsdps.algos.openaies.backend import OpenAIESStrategy, compute_centered_ranks
from acvsdps.algos.openaies.settings import OpenAIESSettings
from acvsdps.config import make_spec
from acvsdps.core import registry
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.core.registry import get_backend
from acvsdps.envs import env_dims
from acvsdps.numerics.nets import Controller
from acvsdps.testing import FixedLengthEnv

LENGTH = 10


def _backend(spec):
    return get_backend(spec.algo)(spec, lambda n: FixedLengthEnv(n, length=LENGTH))


def _x0(spec, seed: int) -> np.ndarray:
    """A seed's initial mean as the family makes it (a fresh controller from the seed's ``init`` stream)."""
    ctrl = Controller(spec.hidden, spec.settings.activation, spec.settings.actor_output, *env_dims(spec.env))
    return ctrl.init_vector(rngs.torch_generator(seed, "init")).double().numpy()


def _run(spec):
    """Run a backend to its end; per generation and seed: the candidates its strategy asked, their fitness
    (from the logged records), and the strategy's mean and step size after ``tell``."""
    be = _backend(spec)
    asked: list[dict[int, np.ndarray]] = []
    for b, st in enumerate(be.strategies):
        def spy(ask=st.ask, b=b):
            X = np.array(ask())
            if not asked or b in asked[-1]:
                asked.append({})
            asked[-1][b] = X
            return X

        st.ask = spy
    fit, means, sigmas, records = [], [], [], []
    for ev in be.run():
        records += ev.records
        tr = [r for r in ev.records if r["phase"] == "train"]
        fit.append({b: np.array([r["fitness"] for r in tr if r["seed"] == s]) for b, s in enumerate(be.seeds)})
        means.append({b: np.array(st.mean) for b, st in enumerate(be.strategies)})
        sigmas.append({b: float(st.sigma) for b, st in enumerate(be.strategies)})
    assert len(asked) == len(fit) == spec.settings.generations
    return asked, fit, means, sigmas, records


# -- sep-CMA-ES ----------------------------------------------------------------------------------------
def test_sepcmaes_is_pycmas_own_separable_run_on_the_same_seed():
    import cma

    spec = make_spec("sepcmaes", seeds="0-1", generations=4)
    asked, fit, means, sigmas, _ = _run(spec)
    for b, seed in enumerate(spec.seeds):
        g = rngs.generator(seed, "cmaes")
        opts = {"popsize": 15, "CMA_diagonal": True, "randn": lambda *shape, g=g: g.standard_normal(shape), "seed": float("nan"),
                "verbose": -9, "verb_log": 0, "verb_disp": 0, "maxiter": float("inf")}  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            es = cma.CMAEvolutionStrategy(_x0(spec, seed), 0.5, opts)
            for gen in range(spec.settings.generations):
                X = es.ask()
                np.testing.assert_array_equal(np.asarray(X), asked[gen][b])
                assert len(fit[gen][b]) == 15 and np.isfinite(fit[gen][b]).all()
                es.tell(X, fit[gen][b].tolist())
                np.testing.assert_array_equal(es.mean, means[gen][b])
                assert es.sigma == sigmas[gen][b]
        assert sigmas[-1][b] != 0.5 and not np.array_equal(means[-1][b], _x0(spec, seed))  # it moved


def test_sepcmaes_is_cmaes_with_the_diagonal_option_and_uses_the_separable_learning_rates():
    sep = make_spec("sepcmaes", seeds="0-1", generations=3)
    diag = make_spec("cmaes", seeds="0-1", generations=3, diagonal=True)
    full = make_spec("cmaes", seeds="0-1", generations=3)
    *_, rec_sep = _run(sep)
    *_, rec_diag = _run(diag)
    *_, rec_full = _run(full)
    plain = [[{k: v for k, v in r.items() if k != "wall_time_s"} for r in recs] for recs in (rec_sep, rec_diag, rec_full)]
    assert plain[0] == plain[1] and plain[0] != plain[2]
    es = _backend(sep).es[0]
    assert es.opts["CMA_diagonal"] is True and es.sp.c1_sep > es.sp.c1  # the sep rates (Ros & Hansen: larger for a diagonal model)
    assert sep.settings.fitness == "discounted" and all(r["fitness"] == -r["discounted_return"] for r in rec_sep)


# -- CEM -----------------------------------------------------------------------------------------------
class _RefSepCEM:
    """apourchot/CEM-RL ES.py class sepCEM (lines 438-529, commit 1a45822), ``np.random`` replaced by the seed's
    generator, scores given as fitness (lower is better: their ``scores *= -1`` of the returns), no print.
    ``paper``: the CEM-RL paper's variance update instead of line 517's (no ``1 / self.parents``)."""

    def __init__(self, num_params, mu_init, rng, sigma_init=1e-3, pop_size=256, damp=1e-3, damp_limit=1e-5, parents=None, antithetic=False,
                 dot=np.matmul, paper=False):  # fmt: skip
        self.num_params, self.rng, self.dot, self.paper = num_params, rng, dot, paper
        self.mu = np.array(mu_init)
        self.sigma = sigma_init
        self.damp = damp
        self.damp_limit = damp_limit
        self.tau = 0.95
        self.cov = self.sigma * np.ones(self.num_params)
        self.pop_size = pop_size
        self.antithetic = antithetic
        self.parents = pop_size // 2 if parents is None or parents <= 0 else parents
        self.weights = np.array([np.log((self.parents + 1) / i) for i in range(1, self.parents + 1)])
        self.weights /= self.weights.sum()

    def ask(self, pop_size):
        if self.antithetic and not pop_size % 2:
            epsilon_half = self.rng.standard_normal((pop_size // 2, self.num_params))
            epsilon = np.concatenate([epsilon_half, -epsilon_half])
        else:
            epsilon = self.rng.standard_normal((pop_size, self.num_params))
        return self.mu + epsilon * np.sqrt(self.cov)

    def tell(self, solutions, fitness):
        idx_sorted = np.argsort(np.array(fitness), kind="stable")
        old_mu = self.mu
        self.damp = self.damp * self.tau + (1 - self.tau) * self.damp_limit
        self.mu = self.dot(self.weights, solutions[idx_sorted[: self.parents]])
        z = solutions[idx_sorted[: self.parents]] - old_mu
        if self.paper:  # Pourchot & Sigaud 2019: Sigma = sum_i lambda_i (z_i - mu)(z_i - mu)^T + eps I, diagonal
            self.cov = self.dot(self.weights, z * z) + self.damp * np.ones(self.num_params)
        else:
            self.cov = 1 / self.parents * self.dot(self.weights, z * z) + self.damp * np.ones(self.num_params)


def _ordered_dot(w, rows):
    """``w @ rows`` summed row by row in order (as the strategies sum: no BLAS)."""
    out = w[0] * rows[0]
    for i in range(1, len(w)):
        out = out + w[i] * rows[i]
    return out


def _same(a, b, exact: bool):
    if exact:
        np.testing.assert_array_equal(a, b)
    else:  # BLAS's product rounds its own way (and the candidates follow the means)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("antithetic, update", [(True, "code"), (False, "code"), (True, "paper")])
def test_cem_is_cem_rls_sepcem_on_the_same_draws(antithetic, update):
    """Exactly equal to the reference with its sums over the elites in order; to float rounding with its literal ``@``.
    ``update=paper``: the reference with the paper's variance update (issue 32, part 5)."""
    spec = make_spec("cem", seeds="0-1", generations=4, sigma_init=0.05, antithetic=antithetic, update=update)  # a wider start: the fitness ranks differ
    asked, fit, means, sigmas, records = _run(spec)
    for b, seed in enumerate(spec.seeds):
        x0 = _x0(spec, seed)
        for dot, exact in ((_ordered_dot, True), (np.matmul, False)):
            ref = _RefSepCEM(len(x0), x0, rngs.generator(seed, "cem"), sigma_init=0.05, pop_size=10, parents=5, antithetic=antithetic, dot=dot,
                             paper=update == "paper")  # fmt: skip
            for gen in range(spec.settings.generations):
                X = ref.ask(10)
                _same(X, asked[gen][b], exact)
                ref.tell(X, fit[gen][b])
                _same(ref.mu, means[gen][b], exact)
                assert sigmas[gen][b] == pytest.approx(float(np.sqrt(np.mean(ref.cov))), rel=0 if exact else 1e-12)
        assert len(set(np.argsort(fit[g][b])[0] for g in range(4))) > 1 or antithetic  # the elites are not always the same rows
    assert spec.settings.fitness == "undiscounted" and all(r["fitness"] == 100.0 - r["episode_return"] for r in records)


def test_cem_paper_update_keeps_k_times_the_codes_variance_and_is_another_configuration():
    """The two variance updates on the same candidates: the paper's weighted part is exactly ``K`` times the code's
    (5 by default), so the code's variance collapses to about ``damp`` within a few generations while the paper's
    does not; ``update=code`` is the configuration CEM always was (its id unchanged), ``paper`` another one."""
    x0, fit_rng = np.zeros(6), np.random.default_rng(4)
    code, paper = (CEMStrategy(x0, rngs.generator(1, "cem"), CEMSettings(sigma_init=0.25, update=u)) for u in ("code", "paper"))
    X = code.ask()
    np.testing.assert_array_equal(X, paper.ask())
    f = fit_rng.standard_normal(10)
    code.tell(X, f), paper.tell(X, f)
    np.testing.assert_array_equal(code.mu, paper.mu)
    np.testing.assert_allclose(paper.cov - paper.damp, 5 * (code.cov - code.damp), rtol=1e-12)
    for _ in range(5):  # the code's variance shrinks towards damp; the paper's stays near the elites' spread
        for st in (code, paper):
            Y = st.ask()
            st.tell(Y, np.array([float(y @ y) for y in Y]))
    assert code.sigma < 0.05 < 0.1 < paper.sigma
    assert make_spec("cem").config_id() == make_spec("cem", update="code").config_id() != make_spec("cem", update="paper").config_id()


def test_cem_antithetic_pairs_are_mirrored_and_off_they_are_not():
    x0 = np.linspace(-1, 1, 7)
    for anti in (True, False):
        s = CEMSettings(popsize=6, sigma_init=0.3, antithetic=anti)
        st, copy = CEMStrategy(x0, rngs.generator(3, "cem"), s), rngs.generator(3, "cem")
        X = st.ask()
        eps = np.concatenate([h := copy.standard_normal((3, 7)), -h]) if anti else copy.standard_normal((6, 7))
        np.testing.assert_array_equal(X, x0 + eps * np.sqrt(0.3))  # the seed's generator, nothing else
        mirrored = np.allclose(X[:3] - x0, -(X[3:] - x0), rtol=0, atol=1e-15)
        assert mirrored == anti


def test_cem_elite_weights_and_the_added_noises_decay():
    for k in (1, 2, 5, 13):
        w = elite_weights(k)
        assert len(w) == k and abs(w.sum() - 1) < 1e-15 and (w > 0).all() and (np.diff(w) < 0).all()
        np.testing.assert_allclose(w, np.log((k + 1) / np.arange(1, k + 1)) / np.log((k + 1) / np.arange(1, k + 1)).sum(), rtol=1e-15)
    s = CEMSettings(popsize=10, elite_frac=0.3, damp=0.02, damp_limit=1e-4, damp_tau=0.8)
    st = CEMStrategy(np.zeros(4), rngs.generator(0, "cem"), s)
    assert st.parents == 3 and len(st.weights) == 3
    fit_rng = np.random.default_rng(9)
    for g in range(1, 6):
        X = st.ask()
        f = fit_rng.standard_normal(10)
        old = st.mu.copy()
        st.tell(X, f)
        damp_g = 1e-4 + (0.02 - 1e-4) * 0.8**g  # damp_limit + (damp - damp_limit) tau^g: decayed before each update
        assert st.damp == pytest.approx(damp_g, rel=1e-12)
        elite = X[np.argsort(f)[:3]]
        np.testing.assert_allclose(st.mu, st.weights @ elite, rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(st.cov - st.weights @ ((elite - old) ** 2) / 3, damp_g, rtol=1e-9)


# -- OpenAI-ES -----------------------------------------------------------------------------------------
def _ref_centered_ranks(x):
    """es.py:69-84, as written there (float32 ranks widened: deviation 55)."""
    ranks = np.empty(x.size, dtype=int)
    ranks[x.ravel().argsort()] = np.arange(x.size)
    y = ranks.reshape(x.shape).astype(np.float64)
    y /= x.size - 1
    y -= 0.5
    return y


class _RefAdam:
    """optimizers.py:4-49 (Optimizer.update and Adam), float64, on a plain vector."""

    def __init__(self, theta, stepsize, beta1=0.9, beta2=0.999, epsilon=1e-08):
        self.theta, self.stepsize, self.beta1, self.beta2, self.epsilon = np.array(theta), stepsize, beta1, beta2, epsilon
        self.m, self.v, self.t = np.zeros(len(theta)), np.zeros(len(theta)), 0

    def update(self, globalg):
        self.t += 1
        a = self.stepsize * np.sqrt(1 - self.beta2**self.t) / (1 - self.beta1**self.t)
        self.m = self.beta1 * self.m + (1 - self.beta1) * globalg
        self.v = self.beta2 * self.v + (1 - self.beta2) * (globalg * globalg)
        self.theta = self.theta + -a * self.m / (np.sqrt(self.v) + self.epsilon)


def test_openaies_is_the_reference_master_loop_on_the_same_draws():
    spec = make_spec("openaies", seeds="0-1", generations=4)
    asked, fit, means, sigmas, records = _run(spec)
    lam = _backend(spec).popsize
    assert lam == 16  # the even number at or above pycma's floor(4 + 3 ln 51) = 15
    for b, seed in enumerate(spec.seeds):
        for dot, exact in ((_ordered_dot, True), (np.dot, False)):  # exactly with the sum over pairs in order; to rounding with np.dot
            rng, opt = rngs.generator(seed, "openaies"), _RefAdam(_x0(spec, seed), 0.01)
            for gen in range(spec.settings.generations):
                noise = rng.standard_normal((lam // 2, opt.theta.size))  # a direction per pair (the noise table's rows)
                X = np.stack([x for v in 0.02 * noise for x in (opt.theta + v, opt.theta - v)])  # es.py:356-363
                _same(X, asked[gen][b], exact)
                returns_n2 = -fit[gen][b].reshape(-1, 2)  # es.py:367: [return of theta + v, of theta - v]
                proc = _ref_centered_ranks(returns_n2)  # es.py:234
                g = dot(proc[:, 0] - proc[:, 1], noise) / returns_n2.size  # es.py:242-247
                opt.update(-g + 0.005 * opt.theta)  # es.py:249
                _same(opt.theta, means[gen][b], exact)
                assert sigmas[gen][b] == 0.02
    assert spec.settings.fitness == "undiscounted" and all(r["fitness"] == 100.0 - r["episode_return"] for r in records)


def test_openaies_pairs_are_mirrored_and_centred_ranks_lie_in_half_an_interval():
    x0 = np.linspace(-1, 1, 5)
    st, copy = OpenAIESStrategy(x0, rngs.generator(1, "openaies"), OpenAIESSettings(), 8), rngs.generator(1, "openaies")
    X = st.ask()
    eps = copy.standard_normal((4, 5))
    np.testing.assert_array_equal(X[0::2], x0 + 0.02 * eps)
    np.testing.assert_array_equal(X[1::2], x0 - 0.02 * eps)
    for n in (2, 3, 10, 16):
        x = np.random.default_rng(n).standard_normal(n)
        r = compute_centered_ranks(x)
        assert r.min() == -0.5 and r.max() == 0.5 and abs(r.sum()) < 1e-12
        np.testing.assert_array_equal(np.argsort(r), np.argsort(x))  # the same order as the returns
        np.testing.assert_allclose(np.sort(r), np.linspace(-0.5, 0.5, n), rtol=0, atol=1e-15)  # evenly spaced


def test_openaies_weight_decay_is_added_to_the_gradient_adam_takes():
    x0 = np.linspace(-2, 3, 6)
    f = np.random.default_rng(4).standard_normal(8)
    m = {}
    for c in (0.0, 0.005, 0.1):
        st = OpenAIESStrategy(x0, rngs.generator(2, "openaies"), OpenAIESSettings(l2coeff=c), 8)
        st.tell(st.ask(), f)
        m[c] = st.m
    for c in (0.005, 0.1):  # Adam's first moment after one step: (1 - beta1) (-g + l2coeff theta)
        np.testing.assert_allclose(m[c] - m[0.0], 0.1 * c * x0, rtol=1e-12, atol=1e-17)


# -- settings and options ------------------------------------------------------------------------------
@pytest.mark.parametrize("algo,settings,says", [
    ("sepcmaes", {"popsize": 1}, "--popsize must be an integer >= 2"),
    ("sepcmaes", {"sigma0": -0.5}, "sigma0 must be a finite number > 0"),
    ("cem", {"popsize": 1}, "--popsize must be an integer >= 2"),
    ("cem", {"sigma_init": -1e-3}, "sigma_init must be a finite number > 0"),
    ("cem", {"elite_frac": 0.0}, "elite_frac must be a number in (0, 1]"),
    ("cem", {"elite_frac": 1.5}, "elite_frac must be a number in (0, 1]"),
    ("cem", {"elite_frac": 0.05}, "elite_frac must be at least 1 / popsize (0.1;"),
    ("cem", {"popsize": 11}, "--popsize must be even with antithetic sampling"),
    ("cem", {"damp": -1.0}, "damp must be a finite number >= 0"),
    ("cem", {"damp_tau": 1.5}, "damp_tau must be a number in [0, 1]"),
    ("cem", {"update": "formula"}, "update must be code or paper"),
    ("openaies", {"popsize": 7}, "--popsize must be an even integer >= 2"),
    ("openaies", {"popsize": 0}, "--popsize must be an even integer >= 2"),
    ("openaies", {"noise_stdev": -0.02}, "noise_stdev must be a finite number > 0"),
    ("openaies", {"stepsize": 0.0}, "stepsize must be a finite number > 0"),
    ("openaies", {"l2coeff": -1.0}, "l2coeff must be a finite number >= 0"),
    ("openaies", {"generations": 0}, "--generations must be a positive integer"),
])  # fmt: skip
def test_bad_settings_are_refused_in_one_line(algo, settings, says):
    with pytest.raises(ConfigError) as e:
        make_spec(algo, **settings)
    assert str(e.value).startswith(says) and "\n" not in str(e.value)


def test_good_edges_are_accepted():
    assert make_spec("cem", popsize=11, antithetic=False).settings.popsize == 11
    assert make_spec("cem", elite_frac=1.0).settings.elite_frac == 1.0
    assert make_spec("cem", popsize=100, elite_frac=0.29).settings.elite_frac == 0.29
    from acvsdps.algos.cem.settings import elites

    assert elites(make_spec("cem", popsize=100, elite_frac=0.29).settings) == 29 and elites(CEMSettings()) == 5
    assert make_spec("openaies", popsize=2, l2coeff=0.0).settings.popsize == 2
    assert make_spec("sepcmaes", popsize=2).settings.popsize == 2


def test_the_generations_and_popsize_options_are_shared_with_cmaes():
    for option in ("--generations", "--popsize"):
        (flag, owners), = [(f, o) for f, o in registry.flags("train") if f.option == option]
        assert {"cmaes", "sepcmaes", "cem", "openaies"} <= {a.name for a in owners}
    for algo in ("sepcmaes", "cem", "openaies"):
        entry = registry.get(algo)
        assert entry.paper_phase == "eval" and entry.budget_flag and entry.default_budget is None
        assert make_spec(algo).settings.generations == 200 and make_spec(algo, generations=7).settings.generations == 7
        assert make_spec(algo, protocol="original").settings.activation == "softplus"
    assert make_spec("sepcmaes", protocol="original").settings.fitness == "undiscounted"


