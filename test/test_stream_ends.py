"""StreamEnds: which stamped streams of a bag stop short of its end (bag/stream_ends.py)."""
from chugo_vehicle.bag.stream_ends import SIM_STAMP_LIMIT_NS, StreamEnds

MS = 1_000_000


def _ends(streams: dict) -> StreamEnds:
    ends = StreamEnds()
    for topic, stamps in streams.items():
        for stamp in stamps:
            ends.observe(topic, stamp)
    return ends


def test_streams_that_reach_the_end_at_their_own_rate_are_complete():
    ends = _ends({'/wheel_states': range(0, 5010 * MS, 10 * MS),       # 100 Hz to 5.00 s
                  '/cmd_vel': range(100 * MS, 5001 * MS, 100 * MS),      # 10 Hz to 5.00 s
                  '/diagnostics': [1000 * MS, 2000 * MS, 3000 * MS, 4500 * MS]})  # 4.5 + 1.5
    assert ends.end_ns() == 5000 * MS
    assert ends.short() == {}


def test_a_control_rate_stream_one_sample_short_is_short():
    ends = _ends({'/wheel_states': range(0, 5010 * MS, 10 * MS),
                  '/wheel_references': range(0, 4350 * MS, 10 * MS)})   # stops at 4.34 s
    assert ends.short() == {'/wheel_references': 4340 * MS}
    ends.observe('/wheel_references', 4350 * MS)
    assert '/wheel_references' in ends.short()
    for stamp in range(4360 * MS, 5010 * MS, 10 * MS):
        ends.observe('/wheel_references', stamp)
    assert ends.short() == {}


def test_a_known_end_finds_streams_that_all_stop_short():
    """Every stream stuck at the same gap: only the caller's end shows it."""
    ends = _ends({'/wheel_states': range(0, 2660 * MS, 10 * MS),
                  '/wheel_references': range(0, 2660 * MS, 10 * MS)})
    assert ends.short() == {}
    assert set(ends.short(known_ns=5090 * MS)) == {'/wheel_states', '/wheel_references'}
    assert ends.end_ns(5090 * MS) == 5090 * MS
    assert ends.short(known_ns=1000 * MS) == {}        # an earlier "end" changes nothing


def test_two_messages_give_no_period_and_a_new_timeline_starts_over():
    ends = _ends({'/a': [0, 10 * MS, 20 * MS, 30 * MS], '/b': [5 * MS, 15 * MS]})
    assert ends.short(known_ns=1000 * MS) == {'/a': 30 * MS}    # /b: no period to judge by
    ends.observe('/a', 0)                              # time went back: a new timeline
    ends.observe('/a', 10 * MS)
    assert ends.short(known_ns=1000 * MS) == {}
    ends.observe('/a', 20 * MS)
    assert ends.short(known_ns=1000 * MS) == {'/a': 20 * MS}
    assert ends.end_ns() == 20 * MS                    # /a's old end is forgotten


def test_a_stream_on_a_wall_timer_stamped_in_sim_time_is_not_waited_for():
    """/diagnostics fires on a steady timer: its sim stamps follow the host's speed.

    Its next sample comes when the timer fires after the episode's end, up to its wall
    period later, and none of it is missing; waiting for it cost a switch up to 0.9 s.
    """
    ends = _ends({'/wheel_states': range(0, 5720 * MS, 10 * MS),
                  '/diagnostics': [3200 * MS, 4100 * MS, 4600 * MS]})   # irregular
    assert ends.short() == {}
    ends = _ends({'/diagnostics': [3600 * MS, 4100 * MS, 4600 * MS]})   # a period: 0.5 s
    assert ends.short(known_ns=5710 * MS) == {'/diagnostics': 4600 * MS}
    ends = _ends({'/a': [0, 1000 * MS, 2005 * MS]})    # within 1 %: still a period
    assert ends.short(known_ns=4000 * MS) == {'/a': 2005 * MS}


def test_wall_clock_stamps_are_not_judged():
    ends = _ends({'/rosout': [SIM_STAMP_LIMIT_NS + 1, SIM_STAMP_LIMIT_NS + 2],
                  '/a': [0, 10 * MS]})
    assert ends.end_ns() == 10 * MS
    assert ends.short() == {}
    assert _ends({}).short(known_ns=5 * MS) == {} and _ends({}).end_ns() is None
