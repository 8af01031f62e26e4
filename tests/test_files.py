"""Files are written whole or not at all."""

import pytest

from musculo.files import replacing, write_text


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = write_text(tmp_path / "table.csv", "old\n")
    with pytest.raises(RuntimeError):
        with replacing(path) as tmp:
            tmp.write_text("half a ta")
            raise RuntimeError("killed")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]


def test_the_temporary_keeps_the_suffix_for_writers_that_read_it(tmp_path):
    with replacing(tmp_path / "fig.png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"\x89PNG")
    assert (tmp_path / "fig.png").read_bytes() == b"\x89PNG"


def test_a_locked_file_is_refused_to_a_second_process(tmp_path):
    import subprocess
    import sys

    from musculo.files import locked

    path = tmp_path / "rows.csv"
    code = (
        "import sys\n"
        "from musculo.files import locked\n"
        "from musculo.errors import ResultsFileError\n"
        "try:\n"
        f"    with locked({str(path)!r}):\n"
        "        pass\n"
        "except ResultsFileError as exc:\n"
        "    print(exc); sys.exit(2)\n"
    )
    with locked(path):
        other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert other.returncode == 2 and "in use" in other.stdout
    free = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert free.returncode == 0


def test_leftovers_are_the_temporaries_of_a_killed_write_only(tmp_path):
    from musculo.files import leftovers, remove_leftovers

    write_text(tmp_path / "fig.png", "whole")
    write_text(tmp_path / ".hidden", "mine")
    cm = replacing(tmp_path / "fig.png")
    tmp = cm.__enter__()  # as a process killed inside the block leaves it
    tmp.write_text("half")
    assert leftovers(tmp_path) == [tmp]
    assert tmp.name.startswith(".fig.png.") and ".tmp" in tmp.name
    assert remove_leftovers(tmp_path) == [tmp]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".hidden", "fig.png"]


def test_every_output_goes_through_replacing(tmp_path, monkeypatch):
    """Result.save, --plot, figures, the MJCF export and sweep plots: each file renamed into place."""
    import os

    import musculo
    from musculo import files
    from musculo.figures.plots import plot_results
    from musculo.figures.sweep import plot_sweep
    from musculo.mujoco.mjcf import export_mjcf

    placed = []
    real = os.replace

    def recording(src, dst):
        placed.append(os.path.abspath(dst))
        return real(src, dst)

    monkeypatch.setattr(files.os, "replace", recording)
    sc = musculo.load_scenario("swing-up").with_overrides(
        {"task.duration": 0.2, "controller.delay": 0.05}, "proposed"
    )
    result = musculo.simulate(sc, "proposed")
    result.save(tmp_path / "run")
    plot_results([result], path=tmp_path / "run" / "trajectory.png")
    export_mjcf(sc, tmp_path / "arm.xml")
    rows = [{"a": a, "final_error_m": 0.01 * (a + 1), "diverged": False} for a in range(3)]
    plot_sweep(rows, ["a"], path=tmp_path / "sweep.png")
    written = sorted(str(p) for p in tmp_path.rglob("*") if p.is_file())
    assert len(written) == 5
    assert written == sorted(placed)


def test_the_lock_file_is_removed_when_the_block_ends(tmp_path):
    from musculo.files import locked

    path = tmp_path / "rows.csv"
    with locked(path):
        assert (tmp_path / "rows.csv.lock").exists()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError):
        with locked(path):
            raise RuntimeError("failed inside")
    assert list(tmp_path.iterdir()) == []


def test_a_locker_whose_lock_file_was_removed_meanwhile_locks_the_new_one(tmp_path, monkeypatch):
    """B opens the lock file, A finishes and removes it, B locks what it opened: B must lock again."""
    import os

    from musculo import files
    from musculo.errors import ResultsFileError
    from musculo.files import locked

    path = tmp_path / "rows.csv"
    a = locked(path)
    a.__enter__()
    real_open = os.open
    opened = []

    def open_then_a_finishes(*args, **kwargs):
        fd = real_open(*args, **kwargs)
        opened.append(fd)
        if len(opened) == 1:
            a.__exit__(None, None, None)  # removes the file B has just opened
        return fd

    monkeypatch.setattr(files.os, "open", open_then_a_finishes)
    with locked(path):
        monkeypatch.setattr(files.os, "open", real_open)
        assert len(opened) == 2  # B found its file gone and locked the one at the path
        with pytest.raises(ResultsFileError, match="in use"):  # so a third process is refused
            with locked(path):
                pass
    assert list(tmp_path.iterdir()) == []
