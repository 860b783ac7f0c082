"""``metadata.txt`` parsing: linear time, the same verdicts as the strict pattern it replaced."""

from __future__ import annotations

import random
import re

import numpy as np
import pytest

from motionref.io.metadata import _is_strict_index_list, parse_metadata

# The pattern the tokenizer replaced (exponential on a list without its "]"): the reference
# for short inputs only.
_OLD_STRICT = re.compile(r"\s*\[\s*(\d+(?:\s*,?\s*\d+)*)?\s*,?\s*\]\s*")
_ALPHABET = ["[", "]", ",", " ", "\t", "\r", "0", "7", "12", "\u0663", "\xa0", "\x1c", "a", "-", "."]


def test_the_tokenizer_agrees_with_the_old_pattern_on_short_inputs():
    rng = random.Random(0)
    cases = ["[]", "[,]", "[ , ]", "[1,]", "[, 1]", "[1,,2]", "[1 2]", "[1, 2 ,]", " [0] ", "[0]]", "[[0]",
             "[\u0663]", "[\xa01\xa0]", "[1\x1c2]", "[", "]", "", "[1,\t2]"]
    cases += ["".join(rng.choice(_ALPHABET) for _ in range(rng.randint(0, 9))) for _ in range(20_000)]
    cases += ["[" + "".join(rng.choice(_ALPHABET[2:9]) for _ in range(rng.randint(0, 8))) + "]"
              for _ in range(20_000)]
    for text in cases:
        assert _is_strict_index_list(text) == (_OLD_STRICT.fullmatch(text) is not None), repr(text)


@pytest.mark.parametrize("count", [40, 2000])
def test_an_unclosed_index_line_is_linear(count):
    # The old pattern never finished at 40 numbers: this test would hang rather than pass.
    text = "Body part indexes:\n[" + " ".join(str(i) for i in range(count)) + "\n\nTotal timesteps: 3\n"
    meta = parse_metadata(text)
    assert meta.indexes is None
    assert meta.reader_indexes == list(range(count))
    assert [f.code for f in meta.findings] == ["bad_body_indexes"]
    assert "continues past this line" in meta.findings[0].message
    assert meta.timesteps == 3


def test_a_wrapped_numpy_print_reads_like_the_cpp_reader():
    printed = str(np.arange(30))
    assert "\n" in printed  # numpy wraps a 30-body list
    meta = parse_metadata(f"Body part indexes:\n{printed}\n\nTotal timesteps: 5\n")
    first_line = printed.split("\n")[0]
    assert meta.reader_indexes == [int(t) for t in first_line.strip("[ ").split()]  # the first line only
    assert meta.indexes is None and meta.timesteps == 5 and not meta.reader_aborts


def test_a_huge_digit_run_is_an_abort_not_a_traceback():
    meta = parse_metadata("Body part indexes:\n[0 " + "9" * 5000 + "]\n")
    assert meta.reader_aborts
    assert meta.indexes is None and meta.findings[0].code == "bad_body_indexes"
    assert parse_metadata("Body part indexes:\n[0 " + "0" * 5000 + "4]\n").indexes == [0, 4]
