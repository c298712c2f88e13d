"""Prints, as one JSON list, what evo saved with --save_results in each zip given on the command
line: its stats.json, and the error and timestamp arrays (numpy .npy inside the zip)."""

import io
import json
import sys
import zipfile

import numpy as np

out = []
for path in sys.argv[1:]:
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        entry = {"zip": path, "stats": json.loads(z.read("stats.json"))}
        for key in ("error_array", "timestamps"):
            if key + ".npy" in names:
                entry[key] = np.load(io.BytesIO(z.read(key + ".npy"))).tolist()
        out.append(entry)
json.dump(out, sys.stdout)
