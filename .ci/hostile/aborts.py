import numpy as np, dol, sys
fam = dol.DecayFamily(np.array([[1,0,2],[0,1,1],[2,2,0],[1,1,1],[0,0,3],[3,0,0]]))
W = np.random.default_rng(0).uniform(0, 1, (4, fam.n_params))
def w10k():
    w = dol.World(config='[experiment]\ntrain_contexts=1\nval_contexts=1\ntest_contexts=1\nfit_rollouts=1\neval_rollouts=1', setting=(10000, 3))
    return w.simulate(w.contexts(0)[0][0], 100000)
cases = {
 "samples1e9": lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 3, w_true=W, samples=10**9),
 "samples2e8": lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 3, w_true=W, samples=2*10**8),
 "sample-n1e9": lambda: dol.SmoothedGreedy(0.1).sample(fam, W[0], 3, n=10**9),
 "simulate-1e9-landings": w10k,
 "fit-50x200000": lambda: dol.fit_weights(np.random.rand(50, 200000), np.ones(50)),
 "fit-50x20000": lambda: dol.fit_weights(np.random.rand(50, 20000), np.ones(50)),
}
only = sys.argv[1]
try:
    r = cases[only](); print(f"FAIL\tabort-py-{only}\treturned")
except ValueError as e:
    print(f"PASS\tabort-py-{only}\tValueError: {str(e)[:120]}")
except BaseException as e:
    print(f"FAIL\tabort-py-{only}\t{type(e).__name__}: {str(e)[:120]}")
