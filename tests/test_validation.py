"""The checks of numbers and sizes (validation.py): messages name the value and say what is wrong."""

import math

import numpy as np
import pytest

from sline_widget.validation import MAX_FRAME_SIZE, number, pixels, unit


@pytest.mark.parametrize(
    "value, message",
    [
        (None, "zoom must be a number, got None"),
        ("2", "zoom must be a number, got '2'"),
        (True, "zoom must be a number, got True"),
        (math.nan, "zoom must be a finite number, got nan"),
        (math.inf, "zoom must be a finite number, got inf"),
        (1e4, "zoom must be in [0.001, 1000], got 10000"),
    ],
)
def test_a_number_out_of_its_range_or_not_a_number_is_refused_with_its_name(value, message):
    with pytest.raises(ValueError) as e:
        number(value, "zoom", 1e-3, 1e3)
    assert str(e.value) == message


def test_numbers_of_any_kind_are_taken_as_floats():
    assert number(np.float32(0.5), "x") == 0.5 and number(np.int64(3), "x") == 3.0
    assert unit(1, "opacity") == 1.0
    with pytest.raises(ValueError, match=r"opacity must be in \[0, 1\], got 1.5"):
        unit(1.5, "opacity")


def test_pixels_are_whole_numbers_up_to_the_frame_limit():
    assert pixels(np.int32(640), "width") == 640 and pixels(MAX_FRAME_SIZE, "width") == MAX_FRAME_SIZE
    for bad in (0, MAX_FRAME_SIZE + 1, 2.0, True, "640"):
        with pytest.raises(ValueError, match=rf"width must be a whole number of pixels in \[1, {MAX_FRAME_SIZE}\]"):
            pixels(bad, "width")
