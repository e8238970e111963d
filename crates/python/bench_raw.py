"""The Rust call of NavVectorEnv alone: N environments, random actions, resets to layout 400,
no NumPy stacking; prints N and env steps/s over 3 s. Usage: bench_raw.py N
(RAYON_NUM_THREADS=1 for one thread)."""
import time, numpy as np, nav_gym, sys
n=int(sys.argv[1])
v = nav_gym.NavVectorEnv(n, "warehouse"); v.reset(seed=0)
rng = np.random.default_rng(0); raw=v._venv; ended=np.zeros(n,bool)
t0=time.perf_counter(); k=0
while time.perf_counter()-t0 < 3:
    out=raw.step_or_reset([int(a) for a in rng.integers(15,size=n)], [400 if e else None for e in ended]); k+=n
    ended=np.array(out[3])|np.array(out[4])
print(n, round(k/(time.perf_counter()-t0)))
