"""The learner's work that waits for the next send: made in order, once, none lost."""

from pi2_ros.after_send import AfterSend


def test_queued_calls_run_once_in_order_and_a_call_queued_while_running_waits_for_the_next_run():
    calls: list[str] = []
    after = AfterSend()
    after.defer(lambda: calls.append("update 1"))
    after.defer(lambda: (calls.append("results"), after.defer(lambda: calls.append("later"))))
    assert len(after) == 2 and calls == []
    after.run()
    assert calls == ["update 1", "results"] and len(after) == 1
    after.run()
    after.run()
    assert calls == ["update 1", "results", "later"] and len(after) == 0
