"""SystemConfig.from_settings: the one place a flat settings dict (a `--config` file of `fit` or
the experiment) is split into the system's and the training's fields."""

from __future__ import annotations

from pathlib import Path

import pytest

from gesture_train.systems import SystemConfig


def test_settings_split_between_system_and_fit() -> None:
    c = SystemConfig.from_settings("aud2pose", {"width": 64, "epochs": 3, "lr": 0.01}, seed=7)
    assert c.system == "aud2pose" and c.width == 64
    assert c.fit.epochs == 3 and c.fit.lr == 0.01 and c.fit.seed == 7


def test_overrides_win_over_the_file() -> None:
    c = SystemConfig.from_settings("aud2motion", {"epochs": 3}, epochs=1,
                                   checkpoint=Path("ck.pt"))
    assert c.fit.epochs == 1 and c.fit.checkpoint == Path("ck.pt")


def test_unknown_settings_are_named() -> None:
    with pytest.raises(ValueError, match="unknown settings colour, widht"):
        SystemConfig.from_settings("aud2pose", {"widht": 64, "colour": 1})
