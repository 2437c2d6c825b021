"""Progress off a terminal: a plain status line every N seconds, and always one at the end."""

from __future__ import annotations

import io

from td3lab.progress import Progress


def test_plain_status_lines_are_throttled_and_complete():
    out = io.StringIO()  # not a terminal
    p = Progress(total=1000, initial=0, label="baseline seed 0", every_s=3600.0, stream=out)
    p.update(200, 1, -120.0, -120.0, None, 100.0)  # within the interval: nothing printed
    assert out.getvalue() == ""
    p.update(1000, 5, -80.5, -95.25, -70.0, 100.0)  # the end is always printed, once
    p.update(1000, 5, -80.5, -95.25, -70.0, 100.0)
    lines = out.getvalue().splitlines()
    assert lines == ["[baseline seed 0] step 1000/1000 | ep 5 | return -80.5 | avg100 -95.2 | eval -70.0 | "
                     "100 steps/s | ETA 0.0 min"]


def test_status_line_every_interval():
    out = io.StringIO()
    p = Progress(total=1000, initial=0, label="x", every_s=1e-9, stream=out)
    p.update(100, 1, -1.0, -1.0, None, 50.0)
    p.update(200, 2, -2.0, -1.5, None, 50.0)
    assert [line.split(" | ")[0] for line in out.getvalue().splitlines()] == ["[x] step 100/1000",
                                                                              "[x] step 200/1000"]
    assert "ETA 0.3 min" in out.getvalue().splitlines()[-1]  # 800 steps at 50 steps/s


def test_the_average_is_named_after_its_window_and_says_when_it_is_not_full():
    """Pendulum's solve_window is 10: three episodes in, the average is of 3 returns, and says so."""
    out = io.StringIO()
    p = Progress(total=600, initial=0, label="x", every_s=1e-9, stream=out, window=10)
    p.update(600, 3, -1500.0, -1575.5, None, 100.0, avg_of=3)
    assert "| avg10 -1575.5 (3 ep) |" in out.getvalue()
    p = Progress(total=600, initial=0, label="x", every_s=1e-9, stream=out, window=10)
    p.update(600, 12, -150.0, -160.0, None, 100.0, avg_of=10)
    assert out.getvalue().splitlines()[-1].count("| avg10 -160.0 | eval") == 1


def test_with_an_episode_budget_the_line_counts_episodes_and_the_eta_is_to_the_budget_reached_first():
    """400 steps in 4 episodes (100 a episode), 10 episodes or 100,000 steps: 6 episodes of 100 steps are left,
    600 steps at 50 steps/s, 0.2 min; the step budget would say 33 min."""
    from td3lab.progress import steps_left

    out = io.StringIO()
    p = Progress(total=100_000, initial=0, label="x", every_s=1e-9, stream=out, total_episodes=10)
    p.update(400, 4, -1.0, -1.0, None, 50.0)
    line = out.getvalue().splitlines()[-1]
    assert "| ep 4/10 |" in line and line.endswith("| 50 steps/s | ETA 0.2 min")
    assert steps_left(400, 100_000, 4, 10) == 600.0 and steps_left(400, 500, 4, 10) == 100.0  # the cap first
    assert steps_left(400, 100_000) == 99_600.0 and steps_left(400, 100_000, 0, 10) == 99_600.0
    p.update(1000, 10, -1.0, -1.0, None, 50.0)  # the episode budget's end is always printed
    assert out.getvalue().splitlines()[-1].startswith("[x] step 1000/100000 | ep 10/10 |")
