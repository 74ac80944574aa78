"""Settings that contradict each other are refused at start-up, naming the fields."""

import pytest
from pydantic import ValidationError

from service.settings import Settings


def test_a_far_approach_speed_above_the_near_one_is_refused():
    with pytest.raises(ValidationError, match="ssm_human_speed .* must not exceed ssm_human_speed_near"):
        Settings(model=None, ssm_human_speed=2.5, ssm_human_speed_near=2.0)
    ok = Settings(model=None, ssm_human_speed=2.0, ssm_human_speed_near=2.0)
    assert ok.ssm.human_speed == ok.ssm.human_speed_near == 2.0


def test_a_cell_s_layout_sets_the_box_the_grid_and_the_model(tmp_path):
    from service.mlp import SHIPPED_MODEL
    from tests.service.test_layout import WIDE

    cell = tmp_path / "wide.toml"
    cell.write_text(WIDE)
    s = Settings(cell=cell)
    assert s.grid.shape == (8, 6, 5) and len(s.grid.blocked) == 34
    assert s.box_lo.tolist() == [-0.1, -0.1, 0.05] and s.box_hi.tolist() == [0.7, 0.5, 0.55]
    assert s.model_file == tmp_path / "wide" / "waypoints.onnx"  # the layout's [model], not the shipped cell's
    assert Settings(cell=cell, model=tmp_path / "mine.onnx").model_file == tmp_path / "mine.onnx"
    assert Settings(cell=cell, model=None).model_file is None
    assert Settings().model_file == SHIPPED_MODEL and Settings().grid.shape == (5, 5, 5)


def test_a_bad_layout_file_is_refused_at_start_up_naming_the_setting_and_the_field(tmp_path):
    from tests.service.test_layout import WIDE

    cell = tmp_path / "bad.toml"
    cell.write_text(WIDE.replace("cell = 0.1", "cell = 0.07"))
    with pytest.raises(ValidationError, match=r"cell: .*bad.toml: workspace.cell"):
        Settings(cell=cell)
    with pytest.raises(ValidationError, match="no such layout file"):
        Settings(cell=tmp_path / "missing.toml")
