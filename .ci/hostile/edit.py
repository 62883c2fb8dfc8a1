# edit.py DIR KIND: a consistent edit (file + its hash) of a copy of base0
import json, sys, re, numpy as np, hashlib
d, kind = sys.argv[1:]
def rehash(f):
    m = json.load(open(f"{d}/manifest.json")); b = open(f"{d}/{f}", "rb").read()
    m["files"][f].update(sha256=hashlib.sha256(b).hexdigest(), bytes=len(b)); json.dump(m, open(f"{d}/manifest.json", "w"))
def sub(f, pat, rep, count=1):
    s = open(f"{d}/{f}").read(); t = re.sub(pat, rep, s, count=count, flags=re.M); assert s != t, kind; open(f"{d}/{f}", "w").write(t); rehash(f)
def model(edit):
    f = "model_two-stage.json"; m = json.load(open(f"{d}/{f}")); edit(m); json.dump(m, open(f"{d}/{f}", "w")); rehash(f)
if kind == "n_g": sub("config.toml", r"^n_g = 3", "n_g = 4")
elif kind == "n_a": sub("config.toml", r"^n_a = 6", "n_a = 7")
elif kind == "tours_seed":
    s = open(f"{d}/config.toml").read(); i = s.index("[config.world.tours]"); j = s.index("seed = 0", i)
    open(f"{d}/config.toml", "w").write(s[:j] + "seed = 5" + s[j+8:]); rehash("config.toml")
elif kind == "sd_short": model(lambda m: m["standardizer"].update(sd=m["standardizer"]["sd"][:-1]))
elif kind == "sd_zero": model(lambda m: m["standardizer"].update(sd=[0.0] * len(m["standardizer"]["sd"])))
elif kind == "sd_tiny": model(lambda m: m["standardizer"].update(sd=[1e-320] * len(m["standardizer"]["sd"])))
elif kind == "z_extra":
    z = np.load(f"{d}/train_z.npy"); np.save(f"{d}/train_z.npy", np.hstack([z, z[:, :1]])); rehash("train_z.npy")
elif kind == "sel_minus7":
    s = np.load(f"{d}/train_selections.npy"); s[0, 0, 1] = -7; np.save(f"{d}/train_selections.npy", s); rehash("train_selections.npy")
elif kind == "tour_minus5":
    s = np.load(f"{d}/test_selections.npy"); s[0, 31, 0] = -5; np.save(f"{d}/test_selections.npy", s); rehash("test_selections.npy")
elif kind == "npy_huge":
    f = "test_z.npy"; h = b"{'descr': '<f8', 'fortran_order': False, 'shape': (100000000, 27), }".ljust(117) + b"\n"
    open(f"{d}/{f}", "wb").write(b"\x93NUMPY\x01\x00" + (118).to_bytes(2, "little") + h); rehash(f)
else: raise SystemExit("unknown " + kind)
