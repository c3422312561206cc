"""robogesture.utterance: a stage started mid-utterance joins it under a new id."""

import numpy as np
import pytest

from robogesture.utterance import (
    FrameTimeline,
    InputRejected,
    JoinNamer,
    UtteranceTracker,
    ahead_delay_of,
    ahead_id,
    base_id,
)


def test_a_node_started_mid_utterance_goes_on_under_a_new_id_and_only_for_that_utterance():
    j = JoinNamer()
    assert [j.name("reply#3", s) for s in (17, 18, 19)] == ["reply#3~join17"] * 3  # the rest of the one in flight
    assert j.name("reply#4", 0) == "reply#4" and j.name("reply#4", 1) == "reply#4"  # the next ones keep their ids
    assert j.name("reply#5", 2) == "reply#5"  # a later utterance whose first message was lost: not a join
    assert j.name("reply#3", 20) == "reply#3~join17" and j.joins == 1
    k = JoinNamer()  # a node that saw the utterance from its start
    assert [k.name("u", s) for s in (0, 1, 2)] == ["u", "u", "u"] and k.joins == 0


def test_base_id_is_the_announced_id():
    assert base_id("reply#3~join17") == "reply#3" and base_id("reply#3") == "reply#3"
    assert base_id("reply#3~join17~join2") == "reply#3"  # joined twice (two stages restarted)
    assert base_id("reply#3~ahead450") == base_id("reply#3~ahead450~join12") == "reply#3"


def test_known_audio_carries_its_own_playout_delay_in_its_id():
    uid = ahead_id("reply#3", 0.4504)
    assert uid == "reply#3~ahead450" and ahead_delay_of(uid) == pytest.approx(0.45)
    assert ahead_delay_of(f"{uid}~join7") == pytest.approx(0.45)  # a restarted stage's join keeps it
    assert ahead_id(uid, 0.3) == "reply#3~ahead300"  # re-tagged, not tagged twice
    assert ahead_delay_of("reply#3") is None and ahead_delay_of("x~ahead") is None and ahead_delay_of("") is None
    assert ahead_delay_of("x~ahead450abc") is None and ahead_delay_of("x~ahead99999") is None  # > 10 s: not one
    for bad in (-0.1, 10.5, float("nan")):
        with pytest.raises(ValueError, match="own playout delay"):
            ahead_id("u", bad)


# ---------------------------------------------------------------------------------------------- tracker


def feed(tracker: UtteranceTracker, utt: str, seq: int, end: bool = False):
    """One message as a node handles it: judged, checked, accepted."""
    a = tracker.arrive(utt, seq)
    tracker.check_order(a)
    tracker.accept(a, end)
    return a


def test_a_new_id_or_any_message_after_the_end_starts_a_new_utterance():
    t = UtteranceTracker()
    assert t.in_progress is None and t.ended
    assert feed(t, "u", 0).new and t.in_progress == "u"
    assert [feed(t, "u", s).new for s in (1, 2)] == [False, False]
    assert feed(t, "v", 0).new and t.in_progress == "v"  # another id: new, whether or not "u" ended
    assert not feed(t, "v", 1, end=True).new and t.in_progress is None and t.utterance_id == "v"
    a = feed(t, "v", 2)  # the same id after its end: a new utterance
    assert a.new and a.last_seq is None and t.in_progress == "v"
    t.end()  # a node that lost track of its state (a processing error)
    assert t.arrive("v", 3).new
    assert t.stats["utterances"] == 3


def test_out_of_order_and_duplicates_are_rejected_and_change_nothing():
    t = UtteranceTracker()
    for s in range(4):
        feed(t, "u", s)
    for seq, dup in ((3, True), (1, False)):
        a = t.arrive("u", seq)
        assert not a.in_order and a.duplicate is dup and a.last_seq == 3
        with pytest.raises(InputRejected, match="seq .* after seq 3") as exc:
            t.check_order(a)
        assert exc.value.reason == "out_of_order"
    assert t.last_seq == 3 and t.in_progress == "u"
    assert t.stats["out_of_order"] == 2 and t.stats["duplicates"] == 1
    assert feed(t, "u", 4).missing == 0  # the stream goes on
    assert t.arrive("v", 0).in_order  # a lower seq of another utterance is its start, not out of order


def test_gaps_count_the_skipped_sequence_numbers():
    t = UtteranceTracker()
    assert feed(t, "u", 0).missing == 0
    assert feed(t, "u", 3).missing == 2  # seq 1 and 2 lost or rejected
    assert feed(t, "u", 4).missing == 0
    assert feed(t, "w", 2).missing == 2  # a later utterance whose first two messages were lost
    assert t.stats["missing"] == 4 and t.utterance_id == "w"  # (not a join: only the first utterance is renamed)


def test_end_markers_end_the_utterance_in_progress_and_name_nothing_after_it():
    t = UtteranceTracker()
    feed(t, "u", 0)
    feed(t, "u", 1)
    marker = t.arrive("u", 2)  # an empty end-of-utterance marker for the utterance in progress
    assert not marker.new
    t.accept(marker, True)
    assert t.in_progress is None
    again = t.arrive("u", 3)  # a second marker: it would start an utterance, so it ends nothing (dropped)
    assert again.new and t.in_progress is None and t.stats["utterances"] == 1


def test_judging_does_not_change_the_state_until_accepted():
    """A node that fails on a message after judging it (a filter error) leaves the tracker as it was."""
    t = UtteranceTracker(join=False)
    a = t.arrive("u", 0)
    assert a.new
    assert t.arrive("u", 0).new and t.stats["utterances"] == 0  # not accepted: still new
    t.start(a)  # a node that resets its stage first (the generator), then works, then accepts
    t.accept(a, False)
    assert t.stats["utterances"] == 1 and not t.arrive("u", 1).new


def test_a_tracker_joining_mid_utterance_goes_on_under_the_join_name():
    t = UtteranceTracker()
    a = feed(t, "reply#3", 17)  # a restarted node's first message
    assert a.new and a.utterance_id == "reply#3~join17" and a.missing == 17
    assert [feed(t, "reply#3", s).utterance_id for s in (18, 19)] == ["reply#3~join17"] * 2
    with pytest.raises(InputRejected):
        t.check_order(t.arrive("reply#3", 18))
    assert feed(t, "reply#4", 0).utterance_id == "reply#4" and t.joins == 1
    plain = UtteranceTracker(join=False)  # the last stage keeps the ids
    assert feed(plain, "reply#3", 17).utterance_id == "reply#3" and plain.joins == 0


# ---------------------------------------------------------------------------------------------- timeline
def test_the_frame_timeline_holds_the_last_frame_over_a_gap_and_rejects_overlap():
    fr, t0 = 50.0, 1_700_000_000.5
    tl = FrameTimeline(fr, max_gap_s=1.0)
    tl.start(t0)
    rows = np.arange(12, dtype=np.int64).reshape(6, 2)
    assert tl.missing(t0) == 0
    out, held = tl.append(rows[:2])
    assert held == 0 and tl.frames == 2
    assert tl.missing(t0 + 2 / fr) == 0  # the next frame exactly when due
    n = tl.missing(t0 + 5 / fr)  # frames 2..4 lost
    assert n == 3 and not tl.too_long(n)
    out, held = tl.append(rows[5:6], n)
    assert held == 3 and out.tolist() == [rows[1].tolist()] * 3 + [rows[5].tolist()] and tl.frames == 6
    with pytest.raises(InputRejected, match="before the end") as exc:
        tl.missing(t0 + 4 / fr)  # starts inside what was received
    assert exc.value.reason == "overlap"
    assert tl.missing(0.0) == 0  # no stamp: no gap known
    assert tl.too_long(51) and not tl.too_long(50)  # more than max_gap_s of frames
    out, held = tl.append(rows[:0], 2)  # an empty message after a gap: the held frames alone
    assert held == 2 and len(out) == 2 and tl.frames == 8
    tl.start(t0 + 10)
    out, held = tl.append(rows[:1], 4)  # nothing to hold before the utterance's first frame
    assert held == 0 and len(out) == 1
    with pytest.raises(ValueError):
        FrameTimeline(0.0, 1.0)
