"""The executor's turn-taking across runs (pi2_ros.fair_queue)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from pi2_ros.fair_queue import FairQueue


def test_runs_take_turns_and_each_run_keeps_its_order():
    q: FairQueue[str] = FairQueue()
    for item in ["a1", "a2", "a3", "b1", "c1", "b2"]:
        q.put(item[0], item)
    assert len(q) == 6
    assert [q.get() for _ in range(7)] == ["a1", "b1", "c1", "a2", "b2", "a3", None]
    assert len(q) == 0


@given(st.lists(st.tuples(st.sampled_from("abcd"), st.integers()), max_size=60))
def test_every_item_once_in_run_order_and_no_run_waits_more_than_one_turn_per_other_run(puts):
    q: FairQueue[tuple[str, int, int]] = FairQueue()
    for n, (run, value) in enumerate(puts):
        q.put(run, (run, n, value))
    out = []
    while (item := q.get()) is not None:
        out.append(item)
    assert sorted(out, key=lambda x: x[1]) == [(r, n, v) for n, (r, v) in enumerate(puts)]
    for run in set(r for r, _ in puts):
        mine = [n for r, n, _ in out if r == run]
        assert mine == sorted(mine)
    # between two items of one run, every other run that still has items is served at most once
    for i, (run, _, _) in enumerate(out):
        later = [j for j in range(i + 1, len(out)) if out[j][0] == run]
        if later:
            between = [out[j][0] for j in range(i + 1, later[0])]
            assert len(between) == len(set(between))
