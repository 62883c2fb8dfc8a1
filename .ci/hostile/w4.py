import numpy as np, dol, sys
fam = dol.DecayFamily(np.array([[1,0,2],[0,1,1],[2,2,0],[1,1,1],[0,0,3],[3,0,0]]))
W = np.random.default_rng(0).uniform(0, 1, (4, fam.n_params))
cases = {
 "eps1e-320-sample": lambda: dol.SmoothedGreedy(1e-320).sample(fam, W[0], 3)[2],
 "eps1e-320-dist": lambda: dol.SmoothedGreedy(1e-320).distribution(fam, W[0], 3)[1].sum(),
 "w1e308-sample": lambda: dol.SmoothedGreedy(0.1).sample(fam, np.full(fam.n_params, 1e308), 3)[1],
 "wtrue1e308-step": lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 3, w_true=np.full_like(W, 1e308)),
 "value1e308-step": lambda: dol.SmoothedGreedy(0.1).dol_step(fam, W, 3, value=lambda b, s: np.full(len(s), 1e308)),
}
for name, f in cases.items():
    try:
        r = f(); print(f"FAIL\tW4-{name}\treturned {np.asarray(r).ravel()[:3]}")
    except ValueError as e:
        print(f"PASS\tW4-{name}\tValueError: {str(e)[:120]}")
    except Exception as e:
        print(f"FAIL\tW4-{name}\t{type(e).__name__}: {str(e)[:120]}")
