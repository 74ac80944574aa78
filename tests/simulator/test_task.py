"""Task files: the visits they make, and errors that name the line and the field."""

from __future__ import annotations

import pytest

from simulator import task as task_file
from simulator.production import Production
from simulator.scenarios import COLLAB, FIG17


def _run(production: Production, choose=lambda offer: offer[0], done=lambda _g: True, moves: int = 100):
    """Drive ``production`` like a task runner; the goals each move offered and the one it ended at, with dwells."""
    out = []
    while (offer := production.offer()) is not None and len(out) < moves:
        goal = choose(offer)
        out.append((offer, goal, production.ended(goal, done(goal))))
    return out


def test_a_fixed_order_offers_one_goal_at_a_time_round_the_goals_with_their_dwell() -> None:
    t = task_file.parse('{"goals": [[0.1, 0.12, 0.3], {"at": [0.45, 0.35, 0.4], "dwell": 2.0}], "dwell": 0.5, '
                        '"repeats": 2}')
    assert t.order == "fixed"
    assert _run(Production(t)) == [([0], 0, 0.5), ([1], 1, 2.0)] * 2
    cyclic = task_file.parse('{"goals": [[0.1, 0.12, 0.3]], "repeats": null, "duration": 30}')
    assert len(_run(Production(cyclic), moves=1000)) == 1000
    missed = _run(Production(t), done=lambda g: g != 0)  # a move that did not get there skips its goal
    assert missed == [([0], 0, 0.0), ([1], 1, 2.0)] * 2


def test_any_order_offers_the_goals_pending_in_the_cycle_but_the_one_the_arm_stands_at() -> None:
    t = task_file.parse('{"goals": [[0.1, 0.12, 0.3], [0.45, 0.35, 0.4], [0.45, 0.12, 0.45], [0.15, 0.34, 0.4]], '
                        '"order": "any", "repeats": 3}')
    last_first = _run(Production(t), choose=lambda offer: offer[-1])
    assert [offer for offer, _, _ in last_first[:5]] == [[0, 1, 2, 3], [0, 1, 2], [0, 1], [0], [1, 2, 3]]
    assert len(last_first) == 12  # each cycle visits every goal once
    for cycle in range(3):
        assert sorted(g for _, g, _ in last_first[4 * cycle: 4 * cycle + 4]) == [0, 1, 2, 3]
    for (offer, _, _), (_, before, _) in zip(last_first[1:], last_first, strict=False):
        assert before not in offer  # never the goal the arm stands at
    capped = Production(t, most=2)
    assert capped.offer() == [0, 1]
    one = task_file.parse('{"goals": [[0.1, 0.12, 0.3]], "order": "any", "repeats": 2}')
    assert _run(Production(one)) == [([0], 0, 0.0)] * 2


@pytest.mark.parametrize(("text", "where"), [
    ('{"goals": [\n  [0.1, 0.12, 0.3],\n  [0.1, 0.12]\n]}', ":1: goals.1.at.2: Field required"),
    ('{\n "goals": [[0.1, 0.12, 0.3]],\n "dwell": -1\n}', ":3: dwell: Input should be greater than or equal to 0"),
    ('{\n "start": [0.1, 0.9, 0.3],\n "goals": [[0.1, 0.12, 0.3]]\n}',
     ":2: start: y = 0.9 m is outside the workspace box"),
    ('{"goals": [[0.336, 0.053, 0.436]]}', ":1: goals.0.at: is out of the arm's reach"),
    ('{"goals": []}', ":1: goals: List should have at least 1 item|:1: goals: Tuple should have at least 1 item"),
    ('{"goals": [[0.1, 0.12, 0.3]], "repeats": null}', "duration: needed when repeats is null"),
    ('{"goals": [[0.1, 0.12, 0.3]], "speed": 2}', ":1: speed: Extra inputs are not permitted"),
    ('{"goals": [[0.1, 0.12, 0.3]],\n "dwell": }', ":2: not JSON"),
])
def test_malformed_tasks_name_the_line_and_the_field(text: str, where: str) -> None:
    with pytest.raises(task_file.TaskFileError) as exc:
        task_file.parse(text, "task.json")
    assert str(exc.value).startswith("task.json:")
    assert any(w in str(exc.value) for w in where.split("|")), str(exc.value)


@pytest.mark.parametrize("sc", [FIG17, COLLAB], ids=lambda s: s.name)
def test_the_built_in_tasks_round_trip_through_their_files(sc) -> None:
    assert task_file.parse(task_file.dump(sc.task)) == sc.task


def test_a_task_of_another_layout_is_read_in_its_box(tmp_path) -> None:
    from service.layout import load
    from tests.service.test_layout import WIDE

    (tmp_path / "wide.toml").write_text(WIDE)
    layout = load(tmp_path / "wide.toml")
    text = '{"start": [0.6, 0.0, 0.3], "goals": [[0.3, 0.3, 0.3]]}'
    assert task_file.parse(text, "wide", layout).start == (0.6, 0.0, 0.3)
    with pytest.raises(task_file.TaskFileError, match="start: x = 0.6 m is outside the workspace box"):
        task_file.parse(text, "shipped")  # the shipped cell's box ends at 0.55 m
