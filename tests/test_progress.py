"""The stderr progress bar: its line, its silence off a TTY, and its refusal to raise.

The bar is tqdm's; these tests pin what our wrapper promises on top: the line's layout,
absolute counts with the rate measured from the first update, named fields, throttled
redraws that always show the last step, and no exception from odd values or a dead stream.
"""

from __future__ import annotations

import io

import pytest

from fuzzydsl.cli.progress import Progress, bar_format, format_value


class FakeClock:
    """A clock the test moves by hand (tqdm reads `tqdm.std.time`), so ETAs are exact."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr("tqdm.std.time", fake)
    return fake


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


class BrokenStream(io.StringIO):
    def write(self, s: str) -> int:
        raise BrokenPipeError("reader left")


def last_line(text: str) -> str:
    return text.split("\r")[-1].rstrip(" \n")


def test_line_shows_counter_bar_fields_and_eta(clock: FakeClock) -> None:
    out = io.StringIO()
    bar = Progress(40, "gen", stream=out, enabled=True, width=200)
    bar.update(12, best=3412.5, mean=3620.125)
    assert last_line(out.getvalue()) == (
        "gen 12/40 [######..............] best 3412.5 mean 3620.1  eta ?")


def test_update_draws_in_place_with_an_eta_from_the_observed_rate(clock: FakeClock) -> None:
    out = io.StringIO()
    bar = Progress(40, "gen", stream=out, enabled=True, width=200)
    bar.update(10, best=5.0)
    clock.now += 10.0  # 2 generations in 10 s: 5 s each, 28 to go
    bar.update(12, best=4.5)
    assert out.getvalue().startswith("\rgen 10/40")
    assert last_line(out.getvalue()) == "gen 12/40 [######..............] best 4.5  eta 02:20"


def test_a_total_set_later_turns_the_counter_into_a_bar(clock: FakeClock) -> None:
    out = io.StringIO()
    bar = Progress(0, "simulating", stream=out, enabled=True, width=200)
    bar.update(0)
    assert last_line(out.getvalue()) == "simulating 0"
    bar.total = 1000
    bar.update(1000)
    assert last_line(out.getvalue()).startswith("simulating 1000/1000 [####################]")


def test_redraws_are_throttled_but_the_last_step_always_shows(clock: FakeClock) -> None:
    out = io.StringIO()
    bar = Progress(1000, "step", stream=out, enabled=True, width=200)
    for i in range(1, 1001):
        bar.update(i)
    assert out.getvalue().count("\r") == 2  # the first step and the last
    assert last_line(out.getvalue()).startswith("step 1000/1000 [####################]")


def test_context_manager_ends_the_line_and_keeps_it(clock: FakeClock) -> None:
    out = io.StringIO()
    with Progress(2, "gen", stream=out, enabled=True, width=200) as bar:
        bar.update(2, best=1.0)
    assert out.getvalue().endswith("gen 2/2 [####################] best 1  in 00:00\n")


def test_close_can_wipe_the_line_and_is_idempotent(clock: FakeClock) -> None:
    out = io.StringIO()
    bar = Progress(2, "gen", stream=out, enabled=True, width=200)
    bar.update(1)
    bar.close(keep=False)
    bar.close()
    assert out.getvalue().endswith("\r")
    assert "\n" not in out.getvalue()


def test_silent_when_the_stream_is_not_a_tty() -> None:
    out = io.StringIO()
    with Progress(5, "gen", stream=out) as bar:
        bar.update(3, best=1.0)
    assert out.getvalue() == ""
    assert not bar.enabled


def test_enabled_on_a_tty_and_forced_off() -> None:
    assert Progress(5, "gen", stream=FakeTTY()).enabled
    tty = FakeTTY()
    with Progress(5, "gen", stream=tty, enabled=False) as bar:
        bar.update(3)
    assert tty.getvalue() == ""


def test_nothing_drawn_means_nothing_to_finish() -> None:
    out = io.StringIO()
    with Progress(5, "gen", stream=out, enabled=True):
        pass
    assert out.getvalue() == ""


@pytest.mark.parametrize("total", [0, -3, float("nan"), float("inf"), None, "forty"])
@pytest.mark.parametrize("n", [0, -1, 7, 1e300, float("nan"), None, "x"])
def test_odd_values_never_raise(total: object, n: object) -> None:
    out = io.StringIO()
    with Progress(total, "gen", stream=out, enabled=True) as bar:  # type: ignore[arg-type]
        bar.update(n, best=float("nan"), mean=None, obj=object(), big=10**400, text="t" * 500,  # type: ignore[arg-type]
                   brace="{x}")
    assert "gen" in out.getvalue() and "brace {x}" in out.getvalue()


def test_a_broken_stream_stops_drawing_instead_of_raising() -> None:
    bar = Progress(5, "gen", stream=BrokenStream(), enabled=True)
    bar.update(1)
    bar.update(5)
    bar.close()
    assert not bar.enabled


def test_long_lines_are_cut_to_the_terminal_width(clock: FakeClock) -> None:
    out = io.StringIO()
    bar = Progress(2, "gen", stream=out, enabled=True, width=40)
    bar.update(1, note="x" * 200)
    assert len(last_line(out.getvalue())) == 40


def test_fields_are_literal_text_in_the_template() -> None:
    assert bar_format(4, {"a": 1, "b": "{n}"}) == (
        "{desc}{n_fmt}/{total_fmt} [{bar:20}] a 1 b {{n}}  eta {remaining}")
    assert bar_format(0, {"a": 1}) == "{desc}{n_fmt} a 1"
    assert bar_format(4, {}, done=True) == "{desc}{n_fmt}/{total_fmt} [{bar:20}]  in {elapsed}"


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        (3412.5, "3412.5"),
        (3620.125, "3620.1"),
        (2.0, "2"),
        (0.12345, "0.1235"),
        (1.5e-7, "1.500e-07"),
        (2.5e9, "2.500e+09"),
        (float("inf"), "inf"),
        (True, "True"),
        (7, "7"),
        ("word", "word"),
    ],
)
def test_values_are_shown_briefly(value: object, shown: str) -> None:
    assert format_value(value) == shown
