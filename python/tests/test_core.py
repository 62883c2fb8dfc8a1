"""The Python package against independent computations: finite differences, enumeration, the CLI."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dol
from dol.data import DataFolder

ROOT = Path(__file__).resolve().parents[2]
DOL = os.environ.get("DOL_BIN", str(ROOT / "target" / "release" / "dol"))

TINY = """
[experiment]
train_contexts = 30
val_contexts = 8
test_contexts = 12
fit_rollouts = 15
eval_rollouts = 20
fit_selections = 12
random_selections = 5
[train]
epochs = 2
"""


def small_family(seed=0, n=5, parts=3):
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 4, size=(n, parts))
    return dol.DecayFamily(counts, [0.5, 1.0]), rng


def test_exact_gradient_matches_finite_differences_and_enumeration():
    family, rng = small_family()
    p = family.n_params
    w_hat, w_true = rng.uniform(0.2, 1.5, p), rng.uniform(0.0, 1.0, p)
    sg = dol.SmoothedGreedy(0.3)
    value, grad = sg.expected_value(family, w_hat, w_true, 2)
    # The expectation by the distribution: Σ p(S) f(S, w_true).
    items, prob = sg.distribution(family, w_hat, 2)
    assert prob.sum() == pytest.approx(1.0, abs=1e-12)
    by_enumeration = sum(pr * family.value(list(s), w_true) for s, pr in zip(items, prob))
    assert value == pytest.approx(by_enumeration, rel=1e-12)
    # Central finite differences of the exact expectation.
    h = 1e-6
    fd = np.empty(p)
    for j in range(p):
        up, down = w_hat.copy(), w_hat.copy()
        up[j] += h
        down[j] -= h
        fd[j] = (sg.expected_value(family, up, w_true, 2)[0] - sg.expected_value(family, down, w_true, 2)[0]) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-8)


def test_dol_step_estimates_the_exact_gradient():
    family, rng = small_family(1)
    p = family.n_params
    w_hat, w_true = rng.uniform(0.2, 1.5, p), rng.uniform(0.0, 1.0, p)
    sg = dol.SmoothedGreedy(0.3)
    value, grad = sg.expected_value(family, w_hat, w_true, 2)
    # 64 independent rows of one instance, 500 samples each: the mean of 32,000 samples.
    rows = 64
    loss, g = sg.dol_step(family, np.tile(w_hat, (rows, 1)), 2, w_true=np.tile(w_true, (rows, 1)), samples=500, seed=3)
    assert -loss.mean() == pytest.approx(value, rel=0.01)
    estimate, se = -g.mean(axis=0), g.std(axis=0, ddof=1) / np.sqrt(rows)
    assert np.all(np.abs(estimate - grad) <= 5 * se + 1e-9), (estimate, grad, se)


def test_dol_step_is_deterministic_and_a_value_callback_equals_w_true():
    family, rng = small_family(2, n=8, parts=4)
    p = family.n_params
    w_hat, w_true = rng.uniform(0, 1, (6, p)), rng.uniform(0, 1, (6, p))
    sg = dol.SmoothedGreedy(0.2)
    a = sg.dol_step(family, w_hat, 3, w_true=w_true, samples=10, seed=7)
    b = sg.dol_step(family, w_hat, 3, w_true=w_true, samples=10, seed=7)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])

    def value(row, selections):
        return np.array([family.value(list(s), w_true[row]) for s in selections])

    c = sg.dol_step(family, w_hat, 3, value=value, samples=10, seed=7)
    np.testing.assert_allclose(c[0], a[0], rtol=1e-12)
    np.testing.assert_allclose(c[1], a[1], rtol=1e-9, atol=1e-12)


def test_maximisers_agree_and_respect_their_constraints():
    family, rng = small_family(3, n=12, parts=4)
    w = rng.uniform(0, 1, family.n_params)
    items, value = dol.greedy(family, 4, w=w)
    lazy = dol.greedy(family, 4, w=w, lazy=True)
    assert lazy[0] == items and lazy[1] == pytest.approx(value)
    assert value == pytest.approx(family.value(items, w))
    st, _ = dol.stochastic(family, 4, w=w, delta=0.05, seed=1)
    assert len(set(st)) == 4
    blocks = [list(range(0, 6)), list(range(6, 12))]
    chosen, _ = dol.greedy(family, w=w, blocks=blocks, capacities=[1, 2])
    assert sum(i < 6 for i in chosen) <= 1 and sum(i >= 6 for i in chosen) <= 2
    x = rng.uniform(0, 1, (10, 3))
    fb = dol.FeatureBased(x, "sqrt", weights=[1.0, 2.0, 0.5])
    sel = [0, 3]
    assert fb.value(sel) == pytest.approx(np.sqrt(x[sel].sum(axis=0)) @ [1.0, 2.0, 0.5])
    cov = dol.WeightedCoverage([[0, 1], [1, 2], [3]], [1.0, 2.0, 3.0, 4.0])
    assert cov.value([0, 1]) == pytest.approx(6.0)
    assert dol.greedy(cov, 1)[0] == [1]


@pytest.mark.parametrize(
    "call, argument",
    [
        (lambda f, sg: f.value([0, 1], np.ones(3)), "w"),
        (lambda f, sg: f.value([0, 1], np.full(6, np.nan)), "w"),
        (lambda f, sg: f.value([0, 9], np.ones(6)), "selection"),
        (lambda f, sg: f.value([1, 1], np.ones(6)), "selection"),
        (lambda f, sg: f.value([0], -np.ones(6)), "w"),
        (lambda f, sg: f.value(["a"], np.ones(6)), "selection"),
        (lambda f, sg: dol.greedy(f, 9, w=np.ones(6)), "k"),
        (lambda f, sg: dol.greedy(f, 2), "w"),
        (lambda f, sg: dol.SmoothedGreedy(0.0), "epsilon"),
        (lambda f, sg: dol.SmoothedGreedy(-1.0), "epsilon"),
        (lambda f, sg: dol.SmoothedGreedy(float("nan")), "epsilon"),
        (lambda f, sg: sg.dol_step(f, np.ones((2, 5)), 2, w_true=np.ones((2, 5))), "w_hat"),
        (lambda f, sg: sg.dol_step(f, np.ones(6), 2, w_true=np.ones(6)), "w_hat"),
        (lambda f, sg: sg.dol_step(f, np.ones((2, 6)), 6, w_true=np.ones((2, 6))), "k"),
        (lambda f, sg: sg.dol_step(f, np.ones((2, 6)), 2, w_true=np.ones((3, 6))), "w_true"),
        (lambda f, sg: sg.dol_step(f, np.ones((2, 6)), 2), "w_true"),
        (lambda f, sg: sg.dol_step(f, np.ones((2, 6)), 2, w_true=np.ones((2, 6)), samples=1), "samples"),
        (lambda f, sg: sg.dol_step(f, np.full((2, 6), np.inf), 2, w_true=np.ones((2, 6))), "w_hat"),
        (lambda f, sg: sg.dol_step(f, np.ones((2, 6)), 2, value=lambda b, s: [1.0]), "value"),
        (lambda f, sg: sg.sample(f, np.ones(6), 2, n=0), "n"),
        (lambda f, sg: dol.DecayFamily([[1.5, 2]]), "counts"),
        (lambda f, sg: dol.DecayFamily([[1, -2]]), "counts"),
        (lambda f, sg: dol.FeatureBased(np.ones((3, 2)), "cubic"), "concave"),
        (lambda f, sg: dol.World("[experiment]\nseeds = 0\n"), "config"),
        (lambda f, sg: dol.World(None, (10, 99)), "setting"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(call, argument):
    family = dol.DecayFamily(np.array([[1, 0, 2], [0, 3, 1], [2, 2, 0], [1, 1, 1], [0, 0, 3]]), [0.5, 1.0])
    with pytest.raises(ValueError, match="^" + re.escape(argument)):
        call(family, dol.SmoothedGreedy(0.1))


FAM = dol.DecayFamily(np.array([[1, 0, 2], [0, 1, 1], [2, 2, 0], [1, 1, 1], [0, 0, 3], [3, 0, 0]]))
W = np.random.default_rng(0).uniform(0, 1, (4, FAM.n_params))


@pytest.mark.parametrize(
    "call, argument",
    [
        # Integers: negative, too large, floats, strings, bools -- a ValueError naming them, not
        # an OverflowError or a TypeError.
        (lambda: dol.greedy(FAM, -1, w=W[0]), "k"),
        (lambda: dol.greedy(FAM, 2**70, w=W[0]), "k"),
        (lambda: dol.greedy(FAM, 2.0, w=W[0]), "k"),
        (lambda: dol.greedy(FAM, "2", w=W[0]), "k"),
        (lambda: dol.greedy(FAM, True, w=W[0]), "k"),
        (lambda: dol.stochastic(FAM, 2, w=W[0], seed=-1), "seed"),
        (lambda: dol.stochastic(FAM, 2, w=W[0], seed=2**64), "seed"),
        (lambda: dol.stochastic(FAM, 2, w=W[0], delta="x"), "delta"),
        (lambda: dol.SmoothedGreedy(0.1).dol_step(FAM, W, 3, w_true=W, samples=-5), "samples"),
        (lambda: dol.SmoothedGreedy(0.1).dol_step(FAM, W, 3, w_true=W, seed=-1), "seed"),
        (lambda: dol.SmoothedGreedy(0.1).dol_step(FAM, W, 3, w_true=W, samples=10**9), "samples"),
        (lambda: dol.SmoothedGreedy(0.1).dol_step(FAM, W, 3, value=5), "value"),
        (lambda: dol.SmoothedGreedy(0.1).sample(FAM, W[0], 3, n=10**9), "n"),
        (lambda: dol.World(setting=(-1, 3)), "setting"),
        (lambda: dol.World(setting="6,3"), "setting"),
        (lambda: dol.World(config=b"[experiment]"), "config"),
        (lambda: dol.World().contexts(-1), "seed"),
        (lambda: dol.greedy(FAM, w=W[0], blocks=[[-1]], capacities=[1]), "blocks[0]"),
        (lambda: dol.greedy(FAM, w=W[0], blocks=[[0, 1]], capacities=[-1]), "capacities[0]"),
        (lambda: dol.WeightedCoverage([[-1]], [1.0]), "covers[0]"),
        (lambda: dol.WeightedCoverage([[2**32]], [1.0]), "covers[0]"),
        (lambda: dol.WeightedCoverage("abc", [1.0]), "covers"),
        (lambda: dol.WeightedCoverage([[0.5]], [1.0]), "covers[0]"),
        (lambda: dol.WeightedCoverage([[0]], [1e308]), "weights"),
        (lambda: dol.SmoothedGreedy("x"), "epsilon"),
        (lambda: dol.SmoothedGreedy(0.1, 5), "regularizer"),
        (lambda: dol.SmoothedGreedy(0.1).expected_value("fam", W[0], W[0], 2), "family"),
        (lambda: dol.World().simulate("ctx", 5), "context"),
        (lambda: dol.split_offset(None), "split"),
        (lambda: dol.FeatureBased(np.ones((3, 2)), "geometric:2"), "concave"),
        (lambda: dol.FeatureBased(np.ones((3, 2)), 7), "concave"),
        # Finite inputs that once gave NaN, infinities or probabilities summing to 0.
        (lambda: dol.SmoothedGreedy(1e-320), "epsilon"),
        (lambda: dol.SmoothedGreedy(0.1).sample(FAM, np.full(9, 1e308), 3), "w"),
        (lambda: dol.SmoothedGreedy(0.1).dol_step(FAM, W, 3, w_true=np.full_like(W, 1e308)), "w_true"),
        (lambda: dol.SmoothedGreedy(0.1).dol_step(FAM, W, 3, value=lambda b, s: np.full(len(s), 1e308)), "value"),
        # Sizes beyond what fits in memory.
        (lambda: dol.fit_weights(np.random.rand(50, 200000), np.ones(50)), "features"),
        (lambda: dol.fit_weights(np.random.rand(5, 3), np.ones(5), ridge=-1), "ridge"),
    ],
)
def test_hostile_arguments_raise_value_error_naming_them(call, argument):
    # The argument's name first (with the entry's index for a list: `setting[0]:`).
    with pytest.raises(ValueError, match="^" + re.escape(argument) + r"(\[\d+\])*:"):
        call()


def test_another_worlds_rollouts_and_huge_simulations_are_refused():
    big = dol.World(config="[world.road]\ngrid_size = 30\nremoved_nodes = 0\n[world.partition]\nn_parts = 9", setting=(6, 3))
    small = dol.World(setting=(6, 3))
    r = big.simulate(big.contexts(0)[0][0], 20)
    with pytest.raises(ValueError, match="^rollouts:"):
        small.expected_recharged(r, [0, 1, 2])
    other = dol.World(setting=(10, 3))
    with pytest.raises(ValueError, match="^rollouts:"):
        other.expected_recharged(small.simulate(small.contexts(0)[0][0], 5), [0, 1, 2])
    # A smaller world's rollouts name only vertices this world has: still refused.
    tiny = dol.World(config="[world.road]\ngrid_size = 5\nremoved_nodes = 0\n[world.partition]\nn_parts = 3", setting=(6, 3))
    with pytest.raises(ValueError, match="^rollouts: these rollouts were simulated by a World of another"):
        small.expected_recharged(tiny.simulate(tiny.contexts(0)[0][0], 20), [0, 1, 2])
    assert small.expected_recharged(dol.World(setting=(6, 3)).simulate(small.contexts(0)[0][0], 5), [0, 1, 2]) >= 0
    many = dol.World(
        config="[experiment]\ntrain_contexts=1\nval_contexts=1\ntest_contexts=1\nfit_rollouts=1\neval_rollouts=1",
        setting=(10000, 3),
    )
    with pytest.raises(ValueError, match="^rollouts:"):
        many.simulate(many.contexts(0)[0][0], 100000)


def test_ctrl_c_interrupts_a_long_dol_step(tmp_path):
    # One step of about 5 s on 2 cores (4000 rows × 200 samples), interrupted after 0.5 s: it
    # must stop within a chunk of rows, not run to its end. The child says how long the step ran.
    # It sets Python's own Ctrl-C handler: a shell without job control starts background jobs
    # with SIGINT ignored, and Python then installs none (so a CI script run with `&` would
    # test nothing but that).
    script = tmp_path / "long_step.py"
    script.write_text(
        "import numpy as np, dol, signal, sys, time\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "rng = np.random.default_rng(0)\n"
        "fam = dol.DecayFamily(rng.integers(0, 4, (90, 30)))\n"
        "w = rng.uniform(0, 1, (4000, fam.n_params))\n"
        "print('ready', flush=True)\n"
        "start = time.monotonic()\n"
        "try:\n"
        "    dol.SmoothedGreedy(0.1).dol_step(fam, w, 10, w_true=w, samples=200)\n"
        "    print(f'finished after {time.monotonic() - start:.2f} s')\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted')\n"
    )
    proc = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.5)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert out.strip() == "interrupted", (out, err)
    assert time.monotonic() - sent < 5.0, "Ctrl-C took more than 5 s to interrupt"


def cli(*args: str) -> str:
    if not Path(DOL).is_file():
        pytest.skip(
            f"these tests compare Python with the dol binary, which is not at {DOL}: "
            "build it with `cargo build --release` (or point DOL_BIN at one)"
        )
    out = subprocess.run([DOL, *args], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    base = tmp_path_factory.mktemp("data")
    config = base / "tiny.toml"
    config.write_text(TINY)
    folder = base / "d"
    cli("generate", "--config", str(config), "--setting", "6,3", "--seed", "4", "--data", str(folder))
    cli("fit", "--data", str(folder))
    return config, folder


def test_python_draws_the_contexts_rollouts_and_fits_of_the_cli(data):
    config, folder = data
    world = dol.World(str(config), (6, 3))
    d = DataFolder(folder)
    np.testing.assert_array_equal(world.counts(), d.load("counts"))
    assert [list(v) for v in world.tour_vertices()] == [t["vertices"] for t in d.tours]
    train, val, test = world.contexts(4)
    for split, contexts in [("train", train), ("val", val), ("test", test)]:
        np.testing.assert_array_equal(np.array([c.features() for c in contexts]), d.load(f"{split}_z"))
    offset = dol.split_offset("test")
    eval_vertex = d.load("test_eval_landing_vertex")
    for i in [0, len(test) - 1]:
        r = world.simulate(test[i], eval_vertex.shape[1], 4, 2 * (offset + i) + 1)
        np.testing.assert_array_equal(r.landing_vertex(), eval_vertex[i])
    # The fit of `dol fit`, from the saved selections and values.
    family = world.family()
    sel, vals, w = d.load("train_selections"), d.load("train_values"), d.load("train_w")
    for i in [0, 7]:
        phi = np.array([family.features([t for t in s if t >= 0]) for s in sel[i]])
        mine, _ = dol.fit_weights(phi, vals[i], 0.01)
        np.testing.assert_allclose(mine, w[i], rtol=0, atol=1e-12)
    # Expected recharges: the simulator's table and the Python recomputation from the files.
    r = world.simulate(test[0], eval_vertex.shape[1], 4, 2 * offset + 1)
    assert world.expected_recharged(r, [0, 1, 2]) == pytest.approx(d.recharged(eval_vertex[0], [0, 1, 2]), abs=1e-12)


def test_a_model_trained_in_python_is_scored_the_same_by_the_cli(data, tmp_path):
    _, folder = data
    d = DataFolder(folder)
    z, w = d.load("train_z"), d.load("train_w")
    mean, sd = z.mean(axis=0), z.std(axis=0) + 1e-12
    design = np.hstack([(z - mean) / sd, np.ones((len(z), 1))])
    coef = np.linalg.solve(design.T @ design + 1.0 * np.eye(design.shape[1]), design.T @ w)
    zt = d.load("test_z")
    predicted = np.clip(np.hstack([(zt - mean) / sd, np.ones((len(zt), 1))]) @ coef, 0.0, None)
    path = tmp_path / "ridge_w.npy"
    np.save(path, predicted)
    picks = np.array([d.decide(row) for row in predicted], dtype=np.int64)
    np.save(tmp_path / "ridge_s.npy", picks)
    cli("evaluate", "--data", str(folder), "--weights", str(path), "--selections", str(tmp_path / "ridge_s.npy"))
    rows = {r["row"]: r["mean"] for r in json.loads((folder / "evaluation.json").read_text())}
    mine = d.score_weights(predicted).mean()
    assert rows["your weights: ridge_w.npy"] == pytest.approx(mine, abs=1e-12)
    assert rows["your selections: ridge_s.npy"] == pytest.approx(mine, abs=1e-12)
    # And the fitted true weights score as the CLI's own oracle row.
    assert d.score_weights(d.load("test_w")).mean() == pytest.approx(rows["oracle: greedy on fitted w"], abs=1e-12)


def test_generate_runs_on_the_shipped_example_network(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY)
    net = ROOT / "configs" / "example_network"
    folder = tmp_path / "town"
    cli("generate", "--config", str(config), "--nodes", str(net / "nodes.csv"), "--edges", str(net / "edges.csv"),
        "--depot", "100", "--data", str(folder))
    vertices = (folder / "vertices.csv").read_text().splitlines()
    assert len(vertices) - 1 == len((net / "nodes.csv").read_text().splitlines()) - 1
    cli("fit", "--data", str(folder))


def test_the_torch_layer_back_propagates_the_rust_gradient():
    torch = pytest.importorskip("torch")
    from dol.torch import dol_loss

    family, rng = small_family(4, n=8, parts=3)
    p = family.n_params
    w_true = rng.uniform(0, 1, (5, p))
    w_hat = torch.tensor(rng.uniform(0.1, 1, (5, p)), requires_grad=True)
    weights = torch.tensor(rng.uniform(0, 1, 5))
    (dol_loss(w_hat, family, 2, w_true=w_true, epsilon=0.2, seed=9) * weights).sum().backward()
    loss, grad = dol.SmoothedGreedy(0.2).dol_step(family, w_hat.detach().numpy(), 2, w_true=w_true, seed=9)
    np.testing.assert_allclose(w_hat.grad.numpy(), weights.numpy()[:, None] * grad, rtol=1e-12)


def test_a_data_folder_is_read_as_strictly_as_the_cli_reads_it(data, tmp_path):
    _, folder = data
    d = DataFolder(folder)
    n = d.load("test_eval_landing_vertex").shape[0]
    good = np.tile(np.arange(d.n_g), (n, 1))
    assert len(d.score_selections(good)) == n
    for bad in (-1, 99):
        sel = good.copy()
        sel[0, 0] = bad
        with pytest.raises(ValueError, match="^selections:"):
            d.score_selections(sel)
    dup = good.copy()
    dup[0, :] = 0
    with pytest.raises(ValueError, match="^selections:"):
        d.score_selections(dup)
    with pytest.raises(ValueError, match="^selections:"):
        d.score_selections(good[:, :1])
    # A tampered array is refused, naming it, as `dol evaluate` refuses it.
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    z = np.load(copy / "test_z.npy")
    z[0, 0] += 1.0
    np.save(copy / "test_z.npy", z)
    # The CLI's own checks, before anything is read: the edited array, named.
    with pytest.raises(ValueError, match="^path: .*test_z.npy was changed"):
        DataFolder(copy)
    with pytest.raises(ValueError, match="^path:"):
        DataFolder(tmp_path)
    # The config a world is built from is checked too: an edited config.toml (timed recharging
    # with a one-second wait) is refused, not scored as zero recharges.
    cfg = tmp_path / "cfg"
    shutil.copytree(folder, cfg)
    text = (cfg / "config.toml").read_text()
    (cfg / "config.toml").write_text(text.replace('"coverage"', '"timed"').replace("max_wait_s = 3600.0", "max_wait_s = 1.0"))
    for read in (DataFolder, dol.World.from_data_folder):
        with pytest.raises(ValueError, match="^path: .*config.toml was changed"):
            read(cfg)
    # A file written into the folder after the run is refused as the CLI refuses it.
    extra = tmp_path / "extra"
    shutil.copytree(folder, extra)
    (extra / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="^path: .*notes.txt"):
        DataFolder(extra)


def test_python_refuses_what_the_world_cannot_produce():
    fam = dol.DecayFamily(np.array([[1, 0, 2], [0, 1, 1], [2, 2, 0], [1, 1, 1], [0, 0, 3], [3, 0, 0]]))
    w = np.ones(9)
    with pytest.raises(ValueError, match="^epsilon: .*out of range"):
        dol.trainer_gradient("dol", fam, w, w, 3, epsilon=1e-320)
    with pytest.raises(ValueError, match="^sigma: .*out of range"):
        dol.trainer_gradient("pfyl", fam, w, w, 3, sigma=0.0)
    with pytest.raises(ValueError, match="1e308 is out of range"):
        dol.fit_weights(np.ones((5, 3)), np.full(5, 1e308))
    a, b = dol.World(setting=(15, 3)), dol.World(setting=(6, 3))
    with pytest.raises(ValueError, match="^context: not a context of this World"):
        b.simulate(a.contexts(0)[0][0], 5)
    r = b.simulate(b.contexts(0)[0][0], 5)
    with pytest.raises(ValueError, match="^selection: 10 tours, but this World has n_g = 3"):
        b.expected_recharged(r, list(range(10)))
    with pytest.raises(ValueError, match="^landing_vertex: holds no rollout"):
        b.recharged(np.zeros((0, 6), dtype=int), np.zeros((0, 6)), [0, 1, 2])
    with pytest.raises(ValueError, match="complex"):
        dol.DecayFamily(np.array([[1 + 1j, 0], [0, 1]]))
    with pytest.raises(ValueError, match="masked"):
        dol.DecayFamily(np.ma.masked_array([[1, 0], [0, 1]], mask=[[1, 0], [0, 0]]))
    # Seeds take the whole u64 range, and say the right one past it.
    assert len(dol.World().contexts(2**64 - 1)[0]) > 0
    with pytest.raises(ValueError, match=r"\[0, 18446744073709551615\]"):
        dol.World().contexts(2**64)


def test_exact_and_local_search_from_python_against_brute_force():
    import itertools

    rng = np.random.default_rng(5)
    for trial in range(20):
        covers = [list(np.flatnonzero(rng.random(8) < 0.4)) for _ in range(9)]
        weights = rng.uniform(0, 2, 8)
        cov = dol.WeightedCoverage(covers, weights)
        for k in (1, 2, 3):
            best = max(cov.value(list(s)) for s in itertools.combinations(range(9), k))
            exact, value = dol.maximize(cov, k)
            assert value == pytest.approx(best, abs=1e-12) and cov.value(exact) == pytest.approx(best)
            _, ls = dol.maximize(cov, k, how="local-search")
            _, gr = dol.maximize(cov, k, how="greedy")
            assert gr - 1e-12 <= ls <= best + 1e-12
    with pytest.raises(ValueError, match="^how:"):
        dol.maximize(cov, 2, how="best")


def test_world_from_file_and_from_toml_say_what_they_were_given(tmp_path):
    import pathlib
    text = "[world.road]\ngrid_size = 9\n[world.partition]\nn_parts = 5\n"
    path = tmp_path / "w.toml"
    path.write_text(text)
    a = dol.World.from_file(path, setting=(6, 3))                 # os.PathLike
    b = dol.World.from_file(str(path), setting=(6, 3))
    c = dol.World.from_toml(text, setting=(6, 3))
    d = dol.World(config=str(path), setting=(6, 3))
    za = [x.features() for x in a.contexts(0)[0]]
    for w in (b, c, d):
        assert w.n_vertices == a.n_vertices
        assert all(np.array_equal(x.features(), y) for x, y in zip((ctx for ctx in w.contexts(0)[0]), za))
    assert dol.World.from_toml("").n_vertices == dol.World().n_vertices
    # A missing file is named as one; text is never read as a path, nor a path as text.
    with pytest.raises(ValueError, match=r"^path: .*missing\.toml is not a file"):
        dol.World.from_file(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match=r"^text: TOML parse error"):
        dol.World.from_toml(str(path))
    with pytest.raises(ValueError, match=r"^path: 5 is not a path"):
        dol.World.from_file(5)
    with pytest.raises(ValueError, match=r"^setting: "):
        dol.World.from_toml(text, setting=(6, 99))


def test_a_world_on_an_openstreetmap_extract_is_the_clis(tmp_path):
    helsinki = ROOT / "configs" / "osm" / "helsinki.osm.pbf"
    w = dol.World.from_osm(helsinki, setting=(6, 3))
    assert w.n_vertices == 162
    # The same world through the config, as `dol generate --config` reads it.
    text = f'[world.road]\nosm = "{helsinki}"\n'
    c = dol.World.from_toml(text, setting=(6, 3))
    assert np.array_equal(c.vertex_xy(), w.vertex_xy())
    # A crop, the classes and the depot are the user's; bad ones name the argument.
    crop = dol.World.from_osm(helsinki, setting=(6, 3), bbox=(24.935, 60.164, 24.945, 60.172))
    assert crop.n_vertices < w.n_vertices
    with pytest.raises(ValueError, match=r"^config: .*helsinki.osm.pbf: road.depot_id = 5 is not a vertex"):
        dol.World.from_osm(helsinki, depot=5)
    with pytest.raises(ValueError, match=r"^bbox: 3 numbers"):
        dol.World.from_osm(helsinki, bbox=(1, 2, 3))
    with pytest.raises(ValueError, match=r"^config: .*no drivable way"):
        dol.World.from_osm(helsinki, highways=["bridleway"])
    with pytest.raises(ValueError, match=r"^path: .*missing.osm is not a file"):
        dol.World.from_osm(tmp_path / "missing.osm")


def test_the_timed_landing_family_is_the_simulators_value(tmp_path):
    text = '[world.recharge]\nmode = "timed"\nmax_wait_s = 1800.0\n'
    world = dol.World.from_toml(text, setting=(6, 3))
    ctx = world.contexts(0)[0][0]
    rollouts = world.simulate(ctx, 50, seed=3)
    horizon = 1.5 * float(np.max(rollouts.landing_time_s()))
    family, cuts = world.timed_landing_family(horizon)
    assert len(cuts) == world.n_vertices and all(c[0] == 0.0 and c[-1] == horizon for c in cuts)
    assert family.n_params == sum(len(c) - 1 for c in cuts)
    w = world.timed_landing_weights(rollouts, horizon)
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = sorted(rng.choice(world.n_tours, size=3, replace=False).tolist())
        assert abs(family.value(s, w) - world.expected_recharged(rollouts, s)) < 1e-12
    with pytest.raises(ValueError, match=r"^horizon_s: .*out of range"):
        world.timed_landing_family(-1.0)
    with pytest.raises(ValueError, match=r"^horizon_s: "):
        world.timed_landing_weights(rollouts, float("nan"))


def test_the_torch_layers_defaults_are_the_trainers():
    # Read without importing torch: the defaults of dol.torch.dol_loss against the bundled
    # experiment config's [train] table (which a Rust test keeps equal to TrainConfig's defaults).
    import ast
    import tomllib

    root = Path(__file__).resolve().parents[2]
    tree = ast.parse((root / "python" / "dol" / "torch.py").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "dol_loss")
    defaults = {a.arg: ast.literal_eval(d) for a, d in zip(fn.args.kwonlyargs, fn.args.kw_defaults) if d is not None}
    train = tomllib.loads((root / "configs" / "reproduce.toml").read_text())["train"]
    assert defaults["epsilon"] == train["epsilon"]
    assert defaults["samples"] == train["samples"]


@pytest.mark.parametrize("mode", ["coverage", "timed"])
def test_a_data_folder_scores_as_dol_evaluate_in_every_recharge_mode(tmp_path, mode):
    # Timed recharging with a short wait, so that it counts differently from coverage.
    config = tmp_path / "c.toml"
    extra = "\n[world.recharge]\nmode = \"timed\"\nmax_wait_s = 600.0\n" if mode == "timed" else ""
    config.write_text(TINY.replace("[experiment]\n", "[experiment]\nstructured = false\n") + extra)
    folder = tmp_path / "d"
    cli("generate", "--config", str(config), "--setting", "6,3", "--seed", "2", "--data", str(folder))
    cli("fit", "--data", str(folder))
    d = DataFolder(folder)
    n = d.load("test_z").shape[0]
    picks = np.array([[0, 1, 2], [3, 4, 5]] * (n // 2) + [[0, 1, 2]] * (n % 2), dtype=np.int64)
    np.save(tmp_path / "s.npy", picks)
    cli("evaluate", "--data", str(folder), "--selections", str(tmp_path / "s.npy"))
    rows = {r["row"]: r["mean"] for r in json.loads((folder / "evaluation.json").read_text())}
    assert rows["your selections: s.npy"] == pytest.approx(d.score_selections(picks).mean(), abs=1e-12)
    vertex, times = d.load("test_eval_landing_vertex"), d.load("test_eval_landing_time_s")
    covered = {v for t in [0, 1, 2] for v in d.tours[t]["vertices"]}
    coverage = float((np.isin(vertex[0], sorted(covered)) & (vertex[0] >= 0)).sum(axis=1).mean())
    scored = d.recharged(vertex[0], [0, 1, 2], times[0])
    if mode == "coverage":
        assert scored == pytest.approx(coverage, abs=1e-12)
        assert d.recharged(vertex[0], [0, 1, 2]) == scored
    else:
        assert scored < coverage  # a 10-minute wait misses some UGV passes
        with pytest.raises(ValueError, match="^landing_time_s: needed under timed recharging"):
            d.recharged(vertex[0], [0, 1, 2])
    with pytest.raises(ValueError, match="^landing_vertex: has 7 UAVs per rollout"):
        d.world.recharged(np.zeros((3, 7)), np.zeros((3, 7)), [0])
    with pytest.raises(ValueError, match="^landing_time_s: has shape"):
        d.world.recharged(vertex[0], times[0][:, :2], [0])
