"""Settings that contradict each other are refused at start-up, naming the fields."""

import pytest
from pydantic import ValidationError

from service.settings import Settings


def test_a_far_approach_speed_above_the_near_one_is_refused():
    with pytest.raises(ValidationError, match="ssm_human_speed .* must not exceed ssm_human_speed_near"):
        Settings(model=None, ssm_human_speed=2.5, ssm_human_speed_near=2.0)
    ok = Settings(model=None, ssm_human_speed=2.0, ssm_human_speed_near=2.0)
    assert ok.ssm.human_speed == ok.ssm.human_speed_near == 2.0
