"""Every family linear in its weights, one instance per row, the decision-focused losses and the
PyEPO model, each against an independent computation: exact enumeration, a single-family call,
the maximisers one row at a time, the simulator, the Rust trainers' own gradients."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import dol


def families(seed=0):
    """One family of each class over 6 items, and their numbers of parameters."""
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 4, size=(6, 3))
    covers = [sorted(rng.choice(7, size=rng.integers(1, 4), replace=False).tolist()) for _ in range(6)]
    x = rng.uniform(0, 2, size=(6, 4))
    return {
        "decay": dol.DecayFamily(counts, [0.5, 1.0]),
        "feature": dol.FeatureBased(x, "sqrt"),
        "coverage": dol.WeightedCoverage(covers, np.ones(7)),
        "landing": dol.CoverageFamily(covers, 7),
    }, rng


@pytest.mark.parametrize("kind", ["decay", "feature", "coverage", "landing"])
def test_dol_step_estimates_the_exact_gradient_on_every_family(kind):
    fams, rng = families(1)
    family = fams[kind]
    p = family.n_params
    w_hat, w_true = rng.uniform(0.2, 1.5, p), rng.uniform(0.0, 1.0, p)
    sg = dol.SmoothedGreedy(0.3)
    value, grad = sg.expected_value(family, w_hat, w_true, 2)
    rows = 64
    loss, g = sg.dol_step(family, np.tile(w_hat, (rows, 1)), 2, w_true=np.tile(w_true, (rows, 1)), samples=400, seed=5)
    assert -loss.mean() == pytest.approx(value, rel=0.02)
    estimate, se = -g.mean(axis=0), g.std(axis=0, ddof=1) / np.sqrt(rows)
    assert np.all(np.abs(estimate - grad) <= 5 * se + 1e-9), (kind, estimate, grad, se)


@pytest.mark.parametrize("kind", ["decay", "feature", "coverage", "landing"])
def test_decide_finds_the_brute_force_optimum_of_every_row(kind):
    fams, rng = families(2)
    family = fams[kind]
    ws = rng.uniform(0, 1, (5, family.n_params))
    subsets = list(itertools.combinations(range(family.n_items), 3))
    phis = np.array([family.features(list(s)) for s in subsets])
    items, phi, values = dol.decide(family, ws, 3, "exact")
    greedy = dol.decide(family, ws, 3)[2]
    for b in range(5):
        best = (phis @ ws[b]).max()
        assert values[b] == pytest.approx(best, rel=1e-12)
        assert values[b] == pytest.approx(float(ws[b] @ phi[b]), rel=1e-12)
        np.testing.assert_allclose(phi[b], family.features(sorted(items[b].tolist())))
        # greedy's (1 − 1/e) guarantee
        assert greedy[b] >= (1 - 1 / np.e) * best - 1e-12


def test_one_family_per_row_equals_one_call_per_family():
    rng = np.random.default_rng(3)
    small = dol.DecayFamily(rng.integers(0, 4, size=(7, 2)), [0.5, 1.0])  # 4 parameters
    large = dol.DecayFamily(rng.integers(0, 4, size=(9, 4)), [0.5, 1.0])  # 8 parameters
    rows = [small, large, small, large]
    p = large.n_params
    w_hat, w_true = rng.uniform(0.1, 1, (4, p)), rng.uniform(0, 1, (4, p))
    sg = dol.SmoothedGreedy(0.2)
    loss, grad = sg.dol_step(rows, w_hat, 3, w_true=w_true, samples=12, seed=11)
    # Row b draws from stream b in both calls: the same rows of single-family batches.
    ls, gs = sg.dol_step(small, w_hat[:, : small.n_params], 3, w_true=w_true[:, : small.n_params], samples=12, seed=11)
    ll, gl = sg.dol_step(large, w_hat, 3, w_true=w_true, samples=12, seed=11)
    for b in (0, 2):
        assert loss[b] == ls[b]
        np.testing.assert_array_equal(grad[b, : small.n_params], gs[b])
        np.testing.assert_array_equal(grad[b, small.n_params :], 0.0)
    for b in (1, 3):
        assert loss[b] == ll[b]
        np.testing.assert_array_equal(grad[b], gl[b])
    # decide per row as well
    _, phi, values = dol.decide(rows, w_hat, 3)
    for b, fam in enumerate(rows):
        _, one, v = dol.decide(fam, w_hat[b, : fam.n_params], 3)
        assert values[b] == v[0]
        np.testing.assert_array_equal(phi[b, : fam.n_params], one[0])


def test_bad_batches_of_families_are_refused_naming_the_argument():
    fams, rng = families(4)
    sg = dol.SmoothedGreedy(0.2)
    decay = fams["decay"]
    w = rng.uniform(0, 1, (3, decay.n_params))
    with pytest.raises(ValueError, match=r"^family\[1\]: .* is not a Decay"):
        sg.dol_step([decay, fams["landing"], decay], w, 2, w_true=w)
    with pytest.raises(ValueError, match="^family: 2 families for 3 rows"):
        sg.dol_step([decay, decay], w, 2, w_true=w)
    with pytest.raises(ValueError, match="^family: is an empty list"):
        sg.dol_step([], w, 2, w_true=w)
    with pytest.raises(ValueError, match="^w_hat: has 5 columns"):
        sg.dol_step(decay, w[:, :5], 2, w_true=w[:, :5])
    with pytest.raises(ValueError, match="^family: .* is not a dol.DecayFamily, FeatureBased"):
        sg.dol_step("decay", w, 2, w_true=w)
    with pytest.raises(TypeError, match="unexpected keyword argument 'sample'"):
        sg.dol_step(decay, w, 2, w_true=w, sample=3)
    with pytest.raises(ValueError, match="^w_true: give exactly one"):
        sg.dol_step(decay, w, 2)
    with pytest.raises(ValueError, match="^family: a list of families"):
        sg.sample([decay, decay], w[0], 2)
    with pytest.raises(ValueError, match="^how: `best`"):
        dol.decide(decay, w, 2, "best")


def test_the_landing_familys_value_is_the_expected_number_recharged():
    world = dol.World(None, (10, 3))  # the bundled paper scenario: coverage recharging
    family = world.landing_family()
    assert (family.n_items, family.n_params) == (world.n_tours, world.n_vertices)
    train, _, _ = world.contexts(0)
    rollouts = world.simulate(train[0], 30, seed=1)
    w = world.landing_weights(rollouts)
    assert w.sum() <= 10 + 1e-9
    for s in ([0, 1, 2], [3, 7, 11], [5]):
        assert family.value(s, w) == pytest.approx(world.expected_recharged(rollouts, s), abs=1e-12)


def test_spo_plus_and_pfyl_in_torch_have_the_rust_trainers_gradients():
    torch = pytest.importorskip("torch")
    from dol.torch import pfyl_loss, spo_plus_loss

    for kind, family in families(5)[0].items():
        rng = np.random.default_rng(6)
        p = family.n_params
        w_true = rng.uniform(0, 1, (4, p))
        w_hat = torch.tensor(rng.uniform(0, 1, (4, p)), requires_grad=True)
        spo_plus_loss(w_hat, family, 2, w_true).sum().backward()
        for b in range(4):
            ref = dol.trainer_gradient("spo+", family, w_hat[b].detach().numpy(), w_true[b], 2)
            np.testing.assert_allclose(w_hat.grad[b].numpy(), ref, rtol=0, atol=1e-12, err_msg=kind)
        w_hat.grad = None
        pfyl_loss(w_hat, family, 2, w_true, sigma=0.3, samples=15, seed=4).sum().backward()
        for b in range(4):
            ref = dol.trainer_gradient(
                "pfyl", family, w_hat[b].detach().numpy(), w_true[b], 2, sigma=0.3, samples=15, seed=4, stream=b
            )
            np.testing.assert_allclose(w_hat.grad[b].numpy(), ref, rtol=0, atol=1e-12, err_msg=kind)


def test_spo_plus_loss_is_nonnegative_and_zero_at_the_truth():
    torch = pytest.importorskip("torch")
    from dol.torch import spo_plus_loss

    family = families(7)[0]["decay"]
    rng = np.random.default_rng(8)
    w_true = rng.uniform(0.1, 1, (6, family.n_params))
    at_truth = spo_plus_loss(torch.tensor(w_true), family, 3, w_true, how="exact")
    np.testing.assert_allclose(at_truth.numpy(), 0.0, atol=1e-12)
    elsewhere = spo_plus_loss(torch.tensor(rng.uniform(0, 1, w_true.shape)), family, 3, w_true, how="exact")
    assert (elsewhere.numpy() >= -1e-12).all()


def test_pyepos_spo_plus_through_our_model_equals_ours_up_to_the_clamp():
    torch = pytest.importorskip("torch")
    pyepo = pytest.importorskip("pyepo")
    from dol.pyepo import SelectionModel
    from dol.torch import spo_plus_loss

    family = families(9)[0]["decay"]
    model = SelectionModel(family, 2)
    rng = np.random.default_rng(10)
    w_true = rng.uniform(0, 1, (5, family.n_params))
    w_hat = rng.uniform(0, 1, (5, family.n_params))
    sols, objs = [], []
    for c in w_true:
        model.setObj(c)
        sol, obj = model.solve()
        sols.append(sol)
        objs.append([obj])
    ours_w = torch.tensor(w_hat, requires_grad=True)
    theirs_w = torch.tensor(w_hat, requires_grad=True)
    ours = spo_plus_loss(ours_w, family, 2, w_true)
    ours.sum().backward()
    spop = pyepo.func.SPOPlus(model, reduction="none")
    theirs = spop(theirs_w, torch.tensor(w_true), torch.tensor(np.array(sols)), torch.tensor(np.array(objs)))
    theirs.sum().backward()
    np.testing.assert_allclose(theirs.detach().numpy().reshape(-1), ours.detach().numpy(), atol=1e-9)
    clamped = 2 * w_hat - w_true <= 0
    g_ours, g_theirs = ours_w.grad.numpy(), theirs_w.grad.numpy()
    np.testing.assert_allclose(g_theirs[~clamped], g_ours[~clamped], atol=1e-9)
    # On the clamped entries PyEPO passes 2 φ(S̃) through the clamp and dol passes nothing.
    _, shifted_phi, _ = dol.decide(family, np.maximum(2 * w_hat - w_true, 0), 2)
    np.testing.assert_allclose(g_theirs[clamped] - g_ours[clamped], 2 * shifted_phi[clamped], atol=1e-9)
    assert clamped.any() and (~clamped).any()
    # PyEPO's other losses run on the same model, forward and backward.
    cp = torch.tensor(w_hat, requires_grad=True)
    for loss in (
        pyepo.func.perturbedFenchelYoung(model, n_samples=5, sigma=0.5),
        pyepo.func.blackboxOpt(model, lambd=10),
        pyepo.func.perturbedOpt(model, n_samples=5, sigma=0.5),
    ):
        if isinstance(loss, pyepo.func.perturbedFenchelYoung):
            out = loss(cp, torch.tensor(np.array(sols)))
        else:
            out = loss(cp)
        out.sum().backward()
        assert torch.isfinite(cp.grad).all()
        cp.grad = None
