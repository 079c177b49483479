"""Campaign progress, driven by a fake clock on a fake stream (a terminal and not)."""

from __future__ import annotations

import io

from quadctl.campaigns.progress import Progress


def _plain(now: list[float]) -> tuple[Progress, io.StringIO]:
    stream = io.StringIO()  # not a terminal: plain lines
    return Progress(stream=stream, clock=lambda: now[0]), stream


def test_flying_off_a_terminal_counts_groups_and_times_warm_groups_only():
    """Groups of 2, 3, 2, 3 runs; the 1st and 3rd compile (10 s, 12 s), warm runs take 1 s each.

    After the first compiled group nothing is timed warm; after group 2 (3 runs in 3 s) the
    warm rate is 1 s/run, so 3 warm runs of group 4 are ~3 s and group 3 is counted apart
    (compiled groups so far: 10 s each). After group 3 only warm flying is left: "~3 s left".
    """
    now = [100.0]
    p, stream = _plain(now)
    p.flying([(2, True), (3, False), (2, True), (3, False)], already=1)
    times = [10.0, 3.0, 12.0, 3.0]
    for (n, compiles), took in zip([(2, True), (3, False), (2, True), (3, False)], times):
        p.start_group(n, compiles)
        now[0] += took
        p.finish_group(n)
    p.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert lines == [
        "compiling + flying group 1/4 (2 runs): 2 groups to compile + warm flying of 6 runs "
        "not timed yet",
        "compiling + flying group 1/4 took 10 s: 3/11 runs, 10 s elapsed, 1 group to compile "
        "(so far 10 s each) + warm flying of 6 runs not timed yet",
        "flying group 2/4 took 3 s: 6/11 runs, 13 s elapsed, 1 group to compile "
        "(so far 10 s each) + ~3 s of warm flying",
        "compiling + flying group 3/4 (2 runs): 1 group to compile (so far 10 s each) + "
        "~3 s of warm flying",
        "compiling + flying group 3/4 took 12 s: 8/11 runs, 25 s elapsed, ~3 s left",
        "flying group 4/4 took 3 s: 11/11 runs, 28 s elapsed, done in 28 s",
    ]
    assert not any("~0 s left" in line for line in lines)


def test_every_group_compiling_never_claims_a_time_left():
    now = [0.0]
    p, stream = _plain(now)
    p.flying([(4, True), (4, True)])
    p.start_group(4, True)
    now[0] = 30.0
    p.finish_group(4)
    p.start_group(4, True)
    now[0] = 50.0
    p.finish_group(4)
    lines = stream.getvalue().splitlines()
    assert lines[1].endswith("4/8 runs, 30 s elapsed, 1 group to compile (so far 30 s each)")
    assert lines[3].endswith("8/8 runs, 50 s elapsed, done in 50 s")  # not "after the first..."
    assert not any("s left" in line for line in lines)


def test_drawing_off_a_terminal_has_its_own_count_at_most_every_few_seconds():
    now = [0.0]
    p, stream = _plain(now)
    for done, t in [(0, 0.0), (1, 1.0), (2, 6.0), (3, 7.0), (4, 8.0)]:
        now[0] = t
        p.drawing(done, 4)
    assert stream.getvalue().splitlines() == [
        "drawing the report: 0/4 figures and pages",
        "drawing the report: 2/4 figures and pages, 6 s",  # 1/4 at 1 s: too soon after 0/4
        "drawing the report: 4/4 figures and pages, 8 s",  # the last always
    ]


def test_on_a_terminal_the_bar_says_compiling_only_while_a_compiling_group_flies():
    from rich.console import Console

    now = [0.0]
    p = Progress(stream=io.StringIO(), clock=lambda: now[0])
    p.console = Console(file=io.StringIO(), force_terminal=True)  # what a terminal would show
    p.flying([(2, True), (2, False), (2, False)])
    seen = []
    for n, compiles in [(2, True), (2, False), (2, False)]:
        p.start_group(n, compiles)
        seen.append((p.bar.tasks[0].description, p.bar.tasks[0].fields["left"]))
        now[0] += 5.0 if compiles else 2.0
        p.finish_group(n)
    assert seen == [
        (
            "compiling + flying group 1/3",
            "1 group to compile + warm flying of 4 runs not timed yet",
        ),
        ("flying group 2/3", "warm flying of 4 runs not timed yet"),
        ("flying group 3/3", "~2 s left"),  # 2 runs at 1 s/run (group 2: 2 runs in 2 s)
    ]
    p.drawing(0, 3)
    assert p.bar.tasks[0].description == "drawing the report"
    p.drawing(2, 3)
    assert p.bar.tasks[0].completed == 2 and p.bar.tasks[0].total == 3
    p.close()
    assert p.bar is None


def test_groups_back_from_worker_processes_are_timed_from_the_previous_return():
    """With --jobs, a group is announced when it comes back: its time is since the last one."""
    now = [0.0]
    p, stream = _plain(now)
    p.flying([(3, True), (3, True)])
    now[0] = 8.0
    p.start_group(3, True, from_last=True)
    p.finish_group(3)
    now[0] = 10.0
    p.start_group(3, True, from_last=True)
    p.finish_group(3)
    lines = stream.getvalue().splitlines()
    assert lines[1] == (
        "compiling + flying group 1/2 took 8 s: 3/6 runs, 8 s elapsed, "
        "1 group to compile (so far 8 s each)"
    )
    assert lines[3] == "compiling + flying group 2/2 took 2 s: 6/6 runs, 10 s elapsed, done in 10 s"
