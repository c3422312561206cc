"""robogesture.diagnostics: the stages' report pieces (levels, rejections, changes since the last report)."""

from __future__ import annotations

import pytest

from robogesture.diagnostics import ERROR, OK, STALE, WARN, Rejections, SinceLastReport, by_key


def test_the_levels_are_diagnostic_status_levels():
    msgs = pytest.importorskip("diagnostic_msgs.msg")  # the message package only: no ROS process
    s = msgs.DiagnosticStatus
    assert [int.from_bytes(v, "little") for v in (s.OK, s.WARN, s.ERROR, s.STALE)] == [OK, WARN, ERROR, STALE]


def test_rejections_count_by_reason_and_keep_the_last():
    r = Rejections()
    assert (r.summary(), r.last, r.of(("a",))) == ("", "", 0)
    assert r.add("shape", "seq 3: shape: 2 values") == "seq 3: shape: 2 values"
    r.add("frames", "seq 4: frames")
    r.add("shape", "seq 5: shape")
    assert r.summary() == "frames:1,shape:2" and r.last == "seq 5: shape"
    assert r.of(("shape", "frames")) == 3 and r.of(("code_range",)) == 0
    assert by_key({"b": 1, "a": 0.5}) == "a:0.5,b:1"


def test_since_last_report_is_each_counters_growth():
    since = SinceLastReport("rejected", "errors")
    assert since.update({"rejected": 2, "errors": 0, "other": 9}) == {"rejected": 2, "errors": 0}
    assert since.update({"rejected": 2, "errors": 1}) == {"rejected": 0, "errors": 1}
    assert since.update({"rejected": 5, "errors": 1}) == {"rejected": 3, "errors": 0}
    with pytest.raises(KeyError):
        since.update({"rejected": 5})
