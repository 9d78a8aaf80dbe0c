#!/usr/bin/env python3
"""Independent reference (numpy/scipy, tests/fixtures/make_reference.py's
careful fit) for the stretched 1M-revolution run of the benchmark.

    cargo run --release --example varpro_compare -- --write-stretched 1000000 target/bench-data/stretched_1000000.csv
    python3 bench/reference_1m.py target/bench-data/stretched_1000000.csv > bench/stretched_1m_reference.json

The run is deterministic (rlg_sfc::simulate, seed 1), so the JSON stays valid.
Uses make_reference.analyse with check=False (120-point α scan instead of 400
and no perturbed refits: a 1M-point scan of 400 lstsq solves takes minutes).
"""
import json
import os
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures"))
import make_reference  # noqa: E402

path = sys.argv[1]
kn = None
with open(path) as f:
    for line in f:
        if not line.startswith("#"):
            break
        s = line.lstrip("#").strip()
        if s.lower().startswith("kn"):
            kn = float(s.split("=", 1)[1])
data = pd.read_csv(path, comment="#")
expected, diagnostics = make_reference.analyse(data["period_s"].to_numpy(float), count=data["count"].to_numpy(float), kn=kn, check=False)
expected["fit_diagnostics"] = diagnostics
expected["source"] = "bench/reference_1m.py (make_reference.analyse, check=False) on " + os.path.basename(path)
json.dump(expected, sys.stdout, indent=2)
sys.stdout.write("\n")
