"""The Python cases of the 2026-12-22 probe (W6, W7, the seeds): each must raise a ValueError
naming its argument (or give the right answer), never return a wrong one."""
import shutil
import sys

import numpy as np

import dol
from dol.data import DataFolder

base = sys.argv[1]


def case(name, call, expect="ValueError", match=""):
    try:
        v = call()
    except ValueError as e:
        ok = expect == "ValueError" and match in str(e)
        print(f"{'PASS' if ok else 'FAIL'}\t{name}\tValueError: {str(e)[:140]}")
        return
    except BaseException as e:  # noqa: BLE001 - any other exception is a failure here
        print(f"FAIL\t{name}\t{type(e).__name__}: {str(e)[:140]}")
        return
    ok = expect != "ValueError" and expect(v)
    print(f"{'PASS' if ok else 'FAIL'}\t{name}\treturned {str(v)[:100]}")


# W6: a data folder's config.toml edited to timed recharging with a one-second wait.
shutil.copytree(base, "p22b")
text = open("p22b/config.toml").read()
open("p22b/config.toml", "w").write(
    text.replace('"coverage"', '"timed"').replace("max_wait_s = 3600.0", "max_wait_s = 1.0")
)
case("W6-config-edited", lambda: DataFolder("p22b").score_selections(np.tile([0, 1, 2], (3, 1))), match="config.toml")
case("W6-world-config-edited", lambda: dol.World.from_data_folder("p22b"), match="config.toml")

# W7
fam = dol.DecayFamily(np.array([[1, 0, 2], [0, 1, 1], [2, 2, 0], [1, 1, 1], [0, 0, 3], [3, 0, 0]]))
w = np.ones(9)
case("W7-epsilon-1e-320", lambda: dol.trainer_gradient("dol", fam, w, w, 3, epsilon=1e-320), match="epsilon")
case("W7-sigma-0", lambda: dol.trainer_gradient("pfyl", fam, w, w, 3, sigma=0.0), match="sigma")
case("W7-fit-1e308", lambda: dol.fit_weights(np.ones((5, 3)), np.full(5, 1e308)), match="1e308")
a, b = dol.World(setting=(15, 3)), dol.World(setting=(6, 3))
case("W7-foreign-context", lambda: b.simulate(a.contexts(0)[0][0], 5), match="context")
r = b.simulate(b.contexts(0)[0][0], 5)
case("W7-ten-tours", lambda: b.expected_recharged(r, list(range(10))), match="selection")
case("W7-no-rollouts", lambda: b.recharged(np.zeros((0, 6), dtype=int), np.zeros((0, 6)), [0, 1, 2]), match="landing_vertex")
case("W7-complex", lambda: dol.DecayFamily(np.array([[1 + 1j, 0], [0, 1]])), match="complex")
case("W7-masked", lambda: dol.DecayFamily(np.ma.masked_array([[1, 0], [0, 1]], mask=[[1, 0], [0, 0]])), match="masked")

# Seeds: the whole u64 range.
case("U-seed-stochastic", lambda: dol.stochastic(fam, 3, w=w, seed=2**64 - 1), expect=lambda v: v is not None)
case("U-seed-contexts", lambda: dol.World().contexts(2**64 - 1), expect=lambda v: len(v[0]) > 0)
case("U-seed-beyond", lambda: dol.World().contexts(2**64), match="18446744073709551615")
