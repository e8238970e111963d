"""Reference values for the exact two-sample KS p-value (`ks_exact_p` in
crates/experiments/src/metrics.rs): SciPy's `ks_2samp(method="exact")` on fixed samples.

    python3 -m venv /tmp/sp && /tmp/sp/bin/pip install scipy
    /tmp/sp/bin/python scripts/ks_reference.py
"""

import scipy
from scipy.stats import ks_2samp

print(f"# scipy {scipy.__version__}")
CASES = [
    ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]),
    ([1.0, 2.0, 3.0], [2.5, 5.0, 6.0]),
    ([1.0, 2.0, 3.0, 4.0, 5.0], [3.5, 6.0, 7.0]),
    ([float(i) for i in range(10)], [i + 0.5 for i in range(3, 13)]),
    ([float(i) for i in range(10)], [float(i) + 100.0 for i in range(10)]),
    ([float(i) for i in range(7)], [i * 0.9 + 2.05 for i in range(11)]),
    ([float(i) for i in range(40)], [i * 1.1 + 7.3 for i in range(33)]),
    ([float(i) for i in range(100)], [float(i) + 200.0 for i in range(100)]),
]
for a, b in CASES:
    r = ks_2samp(a, b, method="exact")
    print(f"len {len(a)} vs {len(b)}: D = {float(r.statistic)!r}, p = {float(r.pvalue)!r}")
