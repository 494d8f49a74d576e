"""Progress off a terminal (gi.cli.console.Console): a slow fake pass on a fake clock."""

import json

import pytest

from gi.cli import console


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _lines(capsys) -> list[str]:
    return capsys.readouterr().err.splitlines()


@pytest.fixture
def clock():
    return Clock()


def test_a_slow_pass_says_each_quarter_and_every_ten_seconds(capsys, clock):
    say = console.Console(quiet=False, clock=clock, heartbeat=False)
    say("trace", 0, 100)
    clock.t += 3
    say("trace", 10, 100)  # not a quarter, not 10 s: nothing
    assert _lines(capsys) == []
    clock.t += 1
    say("trace", 25, 100)  # 25% at 4 s: 6.25/s, 12 s to go
    assert _lines(capsys) == ["trace: 25/100 (25%), 4 s, 6.25/s, ETA 12 s"]
    clock.t += 10.5  # a long unit: the heartbeat's tick speaks 10 s after the last line
    console.Console.tick(say)
    assert _lines(capsys) == ["trace: 25/100 (25%), 14 s, 1.72/s, ETA 44 s"]
    clock.t += 1
    say("trace", 60, 100)
    assert _lines(capsys) == ["trace: 60/100 (60%), 16 s, 3.87/s, ETA 10 s"]
    clock.t += 4
    say("trace", 100, 100)  # the end: said once, by close
    say.close()
    assert _lines(capsys) == ["trace: 100/100 in 19.5 s"]


def test_a_one_unit_pass_beats_every_ten_seconds_with_its_planned_time(capsys, clock):
    say = console.Console(quiet=False, clock=clock, heartbeat=False)
    say.expect("atlas", 30.0)
    say("atlas", 0, 1)
    for _ in range(9):
        clock.t += 1
        say.tick()
    assert _lines(capsys) == []
    clock.t += 1
    say.tick()
    clock.t += 10
    say.tick()
    assert _lines(capsys) == ["atlas: 0/1 (0%), 10 s, ETA 20 s (planned 30.0 s)",
                              "atlas: 0/1 (0%), 20 s, ETA 10 s (planned 30.0 s)"]


def test_a_quick_pass_says_only_its_end(capsys, clock):
    say = console.Console(quiet=False, clock=clock, heartbeat=False)
    for k in range(5):
        say("bounce", k, 4)
        clock.t += 0.3
    say("direct", 0, 1)  # the next pass ends this one
    assert _lines(capsys) == ["bounce: 4/4 in 1.5 s"]


def test_json_lines_say_the_same_with_the_rate(capsys, clock):
    say = console.Console(quiet=False, log="json", clock=clock, heartbeat=False)
    say("trace", 0, 8)
    clock.t += 5
    say("trace", 2, 8)
    clock.t += 3
    say("trace", 8, 8)
    say.close()
    events = [json.loads(line) for line in _lines(capsys)]
    assert events == [
        {"pass": "trace", "done": 2, "total": 8, "elapsed_s": 5.0, "rate_per_s": 0.4,
         "eta_s": 15.0},
        {"pass": "trace", "done": 8, "total": 8, "elapsed_s": 8.0, "rate_per_s": 1.0,
         "eta_s": 0.0}]


def test_the_heartbeat_thread_ends_with_the_pass(clock):
    say = console.Console(quiet=False, clock=clock)
    say("atlas", 0, 1)
    beating = say._beating
    assert beating is not None and beating.is_alive()
    say("atlas", 1, 1)
    say.close()
    beating.join(timeout=5)
    assert not beating.is_alive()
