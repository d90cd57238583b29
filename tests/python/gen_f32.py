#!/usr/bin/env python3
"""Write SECONDS of 10 kHz vibration-like samples (noise plus a shaft-rate tone) to stdout
as raw little-endian f32, one second per write, for `feeddiag stream` memory checks:

  python3 tests/python/gen_f32.py 86400 | /usr/bin/time -v feeddiag stream \
      --bearing skf-6205 --fs 10000 --rpm 1797 > /dev/null

Needs numpy.
"""
import sys

import numpy as np

secs = int(sys.argv[1])
fs = 10000
rng = np.random.default_rng(1)
out = sys.stdout.buffer
t = np.arange(fs) / fs
for s in range(secs):
    x = rng.standard_normal(fs).astype(np.float32) * 0.1
    x += (0.05 * np.sin(2 * np.pi * 29.95 * (t + s))).astype(np.float32)
    out.write(x.tobytes())
