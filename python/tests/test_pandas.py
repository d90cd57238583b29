"""A library's entries through pandas: the binding's table is the file's table (read
without feeddiag, as the README shows), and it goes back to the same entries."""

import json

import numpy as np
import pandas as pd
import pandas.testing as pdt

from conftest import LIBRARY


def test_entries_round_trip_through_pandas(library):
    entries = library.entries()
    assert len(entries) == len(library) == library.info()["entries"]
    df = pd.DataFrame(entries)

    # The README's recipe, without feeddiag.
    head = json.loads(open(LIBRARY).readline())
    raw = pd.read_json(LIBRARY, lines=True).iloc[1:].reset_index(drop=True)
    cols = ["index", "shape", "depth_mm", "length_mm", "width_mm", "speed_rad_s",
            "excitation_hz", "force_n", "quantity", "noise_seed"]
    pdt.assert_frame_equal(df[cols], raw[cols].astype(df[cols].dtypes.to_dict()))
    names = head["features"]["names"]
    assert library.feature_names == names
    feats = pd.DataFrame(df.features.tolist(), columns=names, dtype=float)
    raw_feats = pd.DataFrame(raw.features.tolist(), columns=names, dtype=float)
    pdt.assert_frame_equal(feats, raw_feats)
    # The array form is the same numbers, NaN where the file has null.
    a = library.features_array()
    assert a.shape == (len(library), len(names))
    np.testing.assert_array_equal(a, feats.to_numpy())

    # DataFrame -> records -> the entries again (JSON round trip of every value).
    back = json.loads(df.to_json(orient="records", double_precision=15))
    assert [e["index"] for e in back] == [e["index"] for e in entries]
    with open(LIBRARY) as f:
        f.readline()
        for e, line in zip(entries, f):
            assert e == json.loads(line)
