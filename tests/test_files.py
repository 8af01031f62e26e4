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
