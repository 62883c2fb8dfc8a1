import numpy as np, dol, sys, re
from dol.data import DataFolder
fam = dol.DecayFamily(np.array([[1,0,2],[0,1,1],[2,2,0],[1,1,1],[0,0,3],[3,0,0]]))
w = np.ones(fam.n_params); W = np.ones((2, fam.n_params))
world = dol.World(setting=(6, 3)); ctx = world.contexts(0)[0][0]
df = DataFolder(sys.argv[1])
sel = np.load(sys.argv[1] + "/test_selections.npy")
ntest = sel.shape[0]
cases = [
 ("k", lambda: dol.greedy(fam, -1, w=w)), ("k", lambda: dol.greedy(fam, 2**70, w=w)),
 ("seed", lambda: dol.stochastic(fam, 2, w=w, seed=-1)), ("seed", lambda: dol.stochastic(fam, 2, w=w, seed=2**64)),
 ("samples", lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 2, w_true=W, samples=-5)),
 ("seed", lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 2, w_true=W, seed=-1)),
 ("setting", lambda: dol.World(setting=(-1, 3))), ("seed", lambda: world.contexts(-1)),
 ("blocks", lambda: dol.greedy(fam, w=w, blocks=[[-1]], capacities=[1])),
 ("capacities", lambda: dol.greedy(fam, w=w, blocks=[[0, 1]], capacities=[-1])),
 ("covers", lambda: dol.WeightedCoverage([[-1]], [1.0])), ("covers", lambda: dol.WeightedCoverage([[2**32]], [1.0])),
 ("k", lambda: dol.greedy(fam, 2.0, w=w)), ("k", lambda: dol.greedy(fam, '2', w=w)),
 ("epsilon", lambda: dol.SmoothedGreedy('x')), ("covers", lambda: dol.WeightedCoverage('abc', [1.0])),
 ("covers", lambda: dol.WeightedCoverage([[0.5]], [1.0])), ("family", lambda: dol.SmoothedGreedy(0.1).expected_value('fam', w, w, 2)),
 ("value", lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 2, value=5)), ("setting", lambda: dol.World(setting='6,3')),
 ("config", lambda: dol.World(config=b'[x]')), ("context", lambda: world.simulate('ctx', 5)), ("split", lambda: dol.split_offset(None)),
 ("concave", lambda: dol.FeatureBased(np.ones((3, 2)), 'geometric:2')),
 ("config", lambda: dol.World(config='/path/missing.toml')),
 ("selections", lambda: df.score_selections(np.tile([-1, 0, 1], (ntest, 1)))),
 ("selections", lambda: df.score_selections(np.tile([0, 0, 0], (ntest, 1)))),
 ("selections", lambda: df.score_selections(np.tile([99, 0, 1], (ntest, 1)))),
]
for arg, f in cases:
    try:
        f(); print(f"FAIL\tpy-{arg}\tno error")
    except ValueError as e:
        ok = re.match(rf"^{arg}\b", str(e)) is not None or arg in str(e)[:40]
        print(f"{'PASS' if ok else 'FAIL'}\tpy-{arg}\tValueError: {str(e)[:110]}")
    except BaseException as e:
        print(f"FAIL\tpy-{arg}\t{type(e).__name__}: {str(e)[:110]}")
