"""The NumPy Keras reference refuses what it does not implement with UnsupportedLayerError (a
ValueError, not Python's builtin ReferenceError about weak references), naming the layer."""

from __future__ import annotations

import builtins

import numpy as np
import pytest

from gesture_train.keras_h5 import GRU
from gesture_train.reference import UnsupportedLayerError, activation, gru_last_state


def gru(**options: bool) -> GRU:
    n, d = 2, 3
    settings = {"reset_after": False, "return_sequences": False, "go_backwards": False, **options}
    return GRU(name="gru_1", kernel=np.zeros((d, 3 * n)), recurrent_kernel=np.zeros((n, 3 * n)),
               bias=np.zeros(3 * n), units=n, activation="tanh",
               recurrent_activation="hard_sigmoid", **settings)


def test_the_error_is_a_value_error_and_not_the_builtin() -> None:
    assert issubclass(UnsupportedLayerError, ValueError)
    assert not issubclass(UnsupportedLayerError, builtins.ReferenceError)


def test_an_unknown_activation_is_named() -> None:
    with pytest.raises(UnsupportedLayerError, match="activation 'swish' is not implemented"):
        activation("swish")


@pytest.mark.parametrize(("option", "message"), [
    ("reset_after", "GRU 'gru_1': reset_after=True is not implemented"),
    ("go_backwards", "GRU 'gru_1': only forward, last-state GRUs are implemented"),
    ("return_sequences", "GRU 'gru_1': only forward, last-state GRUs are implemented"),
])
def test_unsupported_gru_options_are_named(option: str, message: str) -> None:
    with pytest.raises(UnsupportedLayerError, match=message):
        gru_last_state(gru(**{option: True}), np.zeros((1, 4, 3)))


def test_a_supported_gru_runs() -> None:
    h = gru_last_state(gru(), np.zeros((1, 4, 3)))
    assert h.shape == (1, 2)
