"""The learner's roll-out deadlines: from the send on ordinary executors, from the start on serial ones
(a robot), with a bound on the time a roll-out may wait in a serial executor's queue."""

from __future__ import annotations

from pi2_ros.rollout_deadlines import RolloutDeadlines


def keys(n: int) -> list[tuple[str, int, int]]:
    return [("run", 0, i) for i in range(n)]


def queued_at_robot(n: int, timeout: float = 10.0) -> tuple[RolloutDeadlines, list[tuple[str, int, int]]]:
    """Deadlines of ``timeout`` s with ``n`` roll-outs sent at t = 0 to "robot", and their keys."""
    d = RolloutDeadlines(timeout)
    ks = keys(n)
    for k in ks:
        d.sent(k, "robot", 0.0)
    return d, ks


def test_ordinary_executors_time_roll_outs_from_their_send():
    d = RolloutDeadlines(10.0)
    d.status("sim", 0.0, serial=False)
    for k in keys(3):
        d.sent(k, "sim", 1.0)
    assert d.expired(11.0) == []
    assert [k for k, _ in d.expired(11.5)] == keys(3)
    assert "no result within 10.0 s" in d.expired(11.5)[0][1]
    d.done(keys(3)[0])
    assert len(d.expired(11.5)) == 2


def test_a_serial_executor_working_through_a_long_queue_never_times_out():
    """A robot: 10 roll-outs of 6.5 s each, sent at once, with a 10 s timeout (the last one starts 58.5 s
    after its send): none expires while each starts when the one before it ends."""
    d = RolloutDeadlines(10.0)
    d.status("robot", 0.0, serial=True)
    ks = keys(10)
    for k in ks:
        d.sent(k, "robot", 0.0)
    t = 0.0
    for k in ks:
        d.status("robot", t, serial=True, expected_duration=6.5, active=k)
        for _ in range(13):  # heartbeats every 0.5 s while it runs
            t += 0.5
            assert d.expired(t) == [], (k, t)
            d.status("robot", t, serial=True, expected_duration=6.5, active=k)
        d.progress("robot", t)  # its result
        d.done(k)
    assert t > 60.0


def test_a_started_roll_out_times_out_from_its_start_and_a_stuck_queue_is_bounded():
    d, ks = queued_at_robot(3)
    d.status("robot", 5.0, serial=True, active=ks[0])
    assert d.deadline(ks[0]) == 15.0
    # Queued behind it: 10 s for itself and for each ahead of it, from the latest progress (the start).
    assert d.deadline(ks[1]) == 5.0 + 20.0 and d.deadline(ks[2]) == 5.0 + 30.0
    expired = dict(d.expired(15.5))
    assert list(expired) == [ks[0]] and "of its start on robot" in expired[ks[0]]
    # The robot hangs: nothing starts; the queue is given up on after its bound, with the reason.
    expired = dict(d.expired(35.5))
    assert set(expired) == set(ks) and "not started on robot" in expired[ks[2]]


def test_waiting_for_the_operator_restarts_the_clock_and_a_reissue_replaces_the_send():
    d, ks = queued_at_robot(2)
    d.status("robot", 1.0, serial=True, active=ks[0], awaiting_operator=True)
    d.status("robot", 30.0, serial=True, active=ks[0], awaiting_operator=True)  # the operator takes a while
    assert d.expired(35.0) == [] and d.deadline(ks[0]) == 40.0 and d.deadline(ks[1]) == 30.0 + 20.0
    d.sent(ks[1], "sim", 36.0)  # reissued elsewhere: timed there, and no longer queued at the robot
    d.status("sim", 36.0, serial=False)
    assert d.deadline(ks[1]) == 46.0
    d.done(ks[0])
    d.sent(("run", 1, 0), "robot", 37.0)
    assert d.deadline(("run", 1, 0)) == 37.0 + 10.0  # nothing of ours ahead of it any more


def test_a_reissued_roll_out_ahead_does_not_bring_the_queue_deadlines_forward():
    d, ks = queued_at_robot(4, 3.0)
    d.status("robot", 0.5, serial=True, active=ks[0])
    before = {k: d.deadline(k) for k in ks[1:]}
    assert [k for k, _ in d.expired(3.6)] == [ks[0]]  # the running one, slower than 3 s
    d.sent(ks[0], "robot", 3.6)  # reissued to the same robot: to the back of its queue
    assert {k: d.deadline(k) for k in ks[1:]} == before and d.expired(3.7) == []
