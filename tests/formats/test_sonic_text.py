"""The upstream converter's ``info.txt`` samples: `sample_text` is ``str`` of the sample."""

from __future__ import annotations

import numpy as np

from motionref.formats.sonic_pkl import sample_text


def test_sample_text_is_numpy_str():
    rng = np.random.default_rng(3)
    special = [0.0, -0.0, 1e-4, 9.99e-5, 1e3, 1000.0001, 0.5, -1.0, 123.456, 0.33333334, np.nan, np.inf, 1e6]
    samples = [np.array([], dtype=np.float32), np.int64(5).reshape(-1), np.array([True, False])]
    for n in range(1, 6):
        for _ in range(200):
            samples.append(rng.normal(0, 1, n).astype(np.float32))
            samples.append(rng.normal(0, 1, n) * 10.0 ** rng.integers(-6, 9, n))
            samples.append(rng.choice(special, n).astype(rng.choice([np.float32, np.float64])))
            samples.append(rng.integers(-10**6, 10**6, n))
    for sample in samples:
        assert sample_text(sample) == str(sample), repr(sample)
