import dol
big = dol.World(config='[world.road]\ngrid_size = 30\nremoved_nodes = 0\n[world.partition]\nn_parts = 9', setting=(6, 3))
small = dol.World(setting=(6, 3)); r = big.simulate(big.contexts(0)[0][0], 20)
tiny = dol.World(config='[world.road]\ngrid_size = 5\nremoved_nodes = 0\n[world.partition]\nn_parts = 3', setting=(6, 3))
for name, w, rr in [("bigger", small, r), ("smaller", small, tiny.simulate(tiny.contexts(0)[0][0], 20))]:
    try:
        v = w.expected_recharged(rr, [0, 1, 2]); print(f"FAIL\tW5-{name}\treturned {v}")
    except ValueError as e:
        print(f"PASS\tW5-{name}\tValueError: {str(e)[:120]}")
    except BaseException as e:
        print(f"FAIL\tW5-{name}\t{type(e).__name__}: {str(e)[:120]}")
