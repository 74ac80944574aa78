"""Hypothesis on the parsers a user or a peer can feed: `spader plan` requests and the tag codec."""

import json
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from gateway import codec, tags
from service.planning import plan_json

JSON = st.recursive(st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                    max_leaves=12)
VEC = st.lists(st.floats(allow_nan=True, allow_infinity=True) | st.integers() | st.text(max_size=3), max_size=4)
FIELDS = ("start", "goal", "head", "left_wrist", "right_wrist", "clearance", "max_speed", "planner")


def _named(error: str | None) -> bool:
    return bool(error) and (":" in error)


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=200))
def test_any_text_is_a_clear_invalid_response(text):
    response, valid = plan_json(text)
    if not valid:
        assert not response.ok and _named(response.error), response.error


@settings(max_examples=150, deadline=None)
@given(JSON)
def test_any_json_document_is_answered_without_raising(doc):
    response, valid = plan_json(json.dumps(doc))
    assert valid or (not response.ok and _named(response.error))


@settings(max_examples=150, deadline=None)
@given(st.fixed_dictionaries({}, optional={"start": VEC, "goal": VEC, "planner": st.text(max_size=6),
                                           "human": st.dictionaries(st.sampled_from(FIELDS), VEC, max_size=4)}))
def test_malformed_requests_name_a_field(req):
    response, valid = plan_json(json.dumps(req, allow_nan=True))
    if not valid:
        names = ("start", "goal", "human", "planner", "request", "body")
        assert any(f in response.error for f in names), response.error


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 0xFFFF), min_size=tags.FEEDBACK_COUNT, max_size=tags.FEEDBACK_COUNT),
       st.lists(st.integers(0, 0xFFFF), min_size=tags.SETPOINT_COUNT, max_size=tags.SETPOINT_COUNT))
def test_any_registers_decode_and_finite_ones_encode_back(feedback, setpoint):
    for block, regs, decode, encode in ((tags.FEEDBACK_TAGS, feedback, codec.decode_feedback, codec.encode_feedback),
                                        (tags.SETPOINT_TAGS, setpoint, codec.decode_setpoints,
                                         codec.encode_setpoints)):
        values = decode(regs)
        assert set(values) == {t.name for t in block}
        if all(math.isfinite(v) for v in values.values()):
            assert encode(values) == regs  # the codec loses nothing of what is on the wire
