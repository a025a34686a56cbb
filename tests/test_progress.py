"""The one progress reporter: a bar on a terminal, plain lines elsewhere, a callback or nothing."""

import io

import pytest

from tacitarm._progress import Progress, format_duration


class Tty(io.StringIO):
    def isatty(self):
        return True


class Closed(io.StringIO):
    def write(self, text):
        raise BrokenPipeError("reader gone")


def test_steps_as_plain_lines_off_a_terminal():
    stream = io.StringIO()
    with Progress(2, stream=stream) as progress:
        progress("first")
        progress("second")
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert lines[0].endswith("[1/2] first") and lines[1].endswith("[2/2] second")
    assert lines[0].startswith("[") and " s] " in lines[0]


def test_steps_without_a_total_show_no_count():
    stream = io.StringIO()
    with Progress(stream=stream) as progress:
        progress("only")
    assert stream.getvalue().rstrip().endswith("] only") and "[1/" not in stream.getvalue()


def test_a_bar_on_a_terminal():
    pytest.importorskip("tqdm")
    stream = Tty()
    with Progress(3, stream=stream) as progress:
        assert progress.tty
        progress("running pd")
        progress("running tacit")
    text = stream.getvalue()
    assert "running tacit" in text and "\r" in text and "/3" in text


def test_units_as_lines_with_rate_and_time_left():
    stream = io.StringIO()
    p = Progress(10, stream=stream, unit="run", label="sweep x", interval=0.0)
    assert p.mode == "lines"
    p.update(5)
    p.close(summary=True)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("sweep x: 5/10 runs (50 %)") and "runs/s" in lines[0]
    assert "left" in lines[0] and len(lines) == 2 and "about" not in lines[1]


def test_a_resumed_count_says_so():
    stream = io.StringIO()
    p = Progress(10, stream=stream, unit="run", label="sweep x", initial=4)
    p.start()
    assert stream.getvalue() == "sweep x: resuming: 4 of 10 runs already done\n"


def test_a_callback_gets_messages_and_counts():
    seen = []
    p = Progress(6, mode=lambda *a: seen.append(a))
    p("step one")
    p.update(2)
    p.frames(3, 4)
    assert seen == [("step one",), (2, 6), (3, 4)]


def test_off_writes_nothing():
    stream = Tty()
    with Progress(2, mode="off", stream=stream) as progress:
        progress("x")
        progress.update(1)
        progress.frames(1, 1)
    assert stream.getvalue() == ""


def test_a_bad_mode_is_refused():
    with pytest.raises(ValueError, match="progress must be"):
        Progress(1, mode="loud")


def test_a_closed_stream_raises_or_turns_it_off():
    with pytest.raises(BrokenPipeError):
        Progress(1, stream=Closed())("x")
    p = Progress(1, stream=Closed(), closed_ok=True)
    p("x")
    assert p.mode == "off"
    p("y")  # silent from now on


def test_frames_as_lines_at_the_first_and_every_tenth():
    stream = io.StringIO()
    p = Progress(stream=stream)
    for i in range(1, 101):
        p.frames(i, 100)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11 and lines[0].endswith("frame 1/100")
    assert lines[-1].endswith("frame 100/100")


@pytest.mark.parametrize(("s", "text"), [(42, "42 s"), (420, "7 min"), (5400, "1.5 h")])
def test_format_duration(s, text):
    assert format_duration(s) == text
