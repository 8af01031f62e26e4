"""A first run that is slow says on standard error that the loop is compiling; a quick one says nothing."""

import argparse
import io
import threading

from musculo.cli import shared


def _lines(stream: io.StringIO, until: threading.Event) -> str:
    until.wait(10.0)
    return stream.getvalue()


def test_a_slow_first_run_says_it_is_compiling(monkeypatch):
    monkeypatch.setattr(shared, "COMPILE_NOTE_S", 0.0)
    err = io.StringIO()
    said = threading.Event()

    class Watched(io.StringIO):
        def write(self, text):
            err.write(text)
            said.set()
            return len(text)

    monkeypatch.setattr(shared.sys, "stderr", Watched())
    with shared.compiling(argparse.Namespace(quiet=False), "run"):
        text = _lines(err, said)  # the body "runs" until the note is out
    assert text.startswith("run: compiling the loop for this machine, some 20-30 s (the first run of")


def test_a_quick_or_quiet_run_says_nothing(monkeypatch, capsys):
    with shared.compiling(argparse.Namespace(quiet=False), "run"):
        pass  # far below COMPILE_NOTE_S
    monkeypatch.setattr(shared, "COMPILE_NOTE_S", 0.0)
    with shared.compiling(argparse.Namespace(quiet=True), "run") as note:
        assert not note._thread.is_alive()
    assert capsys.readouterr().err == ""
