"""The local engine's workers read their lines from the input file (app.datasets.LineRange) and leave their answers
in files the writer copies (EncodedChunk.spilled): the same chunks and bytes as the lines and answers sent through
the pool's pipes, and nothing left behind."""

from __future__ import annotations

import errno
import gzip
import json
import os
import subprocess
import sys

import pytest

from graspforce.app.datasets import DatasetError, Output, encoded_chunk, is_plain_file, line_ranges, read_chunks
from graspforce.schemas.examples import PAPER_GRASPS

CLI = [sys.executable, "-m", "graspforce.app.cli"]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}

#: Files whose line breaks are every case read_chunks meets: CRLF, blank lines, a last line without its break, a
#: break alone, a line longer than line_ranges' scan block.
TRICKY = {
    "plain": b"a\nbb\nccc\n",
    "no last break": b"a\nbb\nccc",
    "crlf": b"a\r\nbb\r\n\r\nccc\r\n",
    "blank lines": b"\n\na\n\n\nb\n\n",
    "a break alone": b"\n",
    "carriage returns inside": b"a\rb\nc\r\r\n\r",
    "one long line": b"x" * (3 << 20) + b"\ny\n",
    "long lines without a last break": (b"y" * 700_000 + b"\n") * 5 + b"z" * 10,
}


@pytest.mark.parametrize("name", sorted(TRICKY))
@pytest.mark.parametrize("chunk_size", [1, 2, 3, 64])
def test_line_ranges_give_read_chunks_chunks(tmp_path, name, chunk_size):
    path = tmp_path / "in.jsonl"
    path.write_bytes(TRICKY[name])
    count = TRICKY[name].count(b"\n") + 2
    for skip in range(count):
        with open(path, "rb") as stream:
            expected = list(read_chunks(stream, chunk_size, skip))
        with open(path, "rb") as stream:
            ranges = list(line_ranges(stream, str(path), chunk_size, skip))
        assert [(start, part.read()) for start, part in ranges] == expected, (name, chunk_size, skip)
        assert all(part.count == len(lines) for (_, part), (_, lines) in zip(ranges, expected))


def test_an_empty_file_has_no_ranges(tmp_path):
    path = tmp_path / "empty.jsonl"
    path.write_bytes(b"")
    with open(path, "rb") as stream:
        assert list(line_ranges(stream, str(path), 64, 0)) == []


def test_a_range_of_a_file_that_changed_is_an_input_error(tmp_path):
    path = tmp_path / "in.jsonl"
    path.write_bytes(b"a\nb\nc\n")
    with open(path, "rb") as stream:
        (_, part), = list(line_ranges(stream, str(path), 64, 0))
    path.write_bytes(b"a\nb\n")
    with pytest.raises(DatasetError, match="changed during the run"):
        part.read()
    path.write_bytes(b"ab\ncd\n")  # as long, other line breaks
    with pytest.raises(DatasetError, match="changed during the run"):
        part.read()
    path.unlink()
    with pytest.raises(DatasetError, match="cannot read input"):
        part.read()


def test_a_file_put_in_the_inputs_place_is_not_read(tmp_path):
    """Written anew and renamed over the input (as editors and most tools write): the same bytes' count and line
    breaks, other requests; the range belongs to the file the run opened."""
    path = tmp_path / "in.jsonl"
    path.write_bytes(b"a\nb\nc\n")
    with open(path, "rb") as stream:
        (_, part), = list(line_ranges(stream, str(path), 64, 0))
    assert part.read() == [b"a", b"b", b"c"]
    (tmp_path / "new.jsonl").write_bytes(b"x\ny\nz\n")
    os.replace(tmp_path / "new.jsonl", path)
    with pytest.raises(DatasetError, match="changed during the run"):
        part.read()


def test_a_range_names_its_file_wherever_it_is_read(tmp_path, monkeypatch):
    (tmp_path / "in.jsonl").write_bytes(b"a\nb\n")
    monkeypatch.chdir(tmp_path)
    with open("in.jsonl", "rb") as stream:
        (_, part), = list(line_ranges(stream, "in.jsonl", 64, 0))
    monkeypatch.chdir(tmp_path.parent)
    assert part.read() == [b"a", b"b"]


def test_what_is_a_plain_file(tmp_path):
    (tmp_path / "in.jsonl").write_bytes(b"{}\n")
    (tmp_path / "in.jsonl.gz").write_bytes(gzip.compress(b"{}\n"))
    assert is_plain_file(str(tmp_path / "in.jsonl"))
    assert not is_plain_file(str(tmp_path / "in.jsonl.gz"))
    assert not is_plain_file("-")
    assert not is_plain_file(str(tmp_path))
    assert not is_plain_file(str(tmp_path / "missing.jsonl"))


def _lines() -> list[bytes]:
    doc = json.dumps(PAPER_GRASPS["fig2_dexterous"]()).encode()
    return [doc, b"", b'{"contacts": [', doc]


@pytest.mark.parametrize("gzip_level", [None, 6, "fast"])
def test_a_spilled_chunk_holds_the_chunks_bytes(tmp_path, gzip_level):
    lines = _lines()
    (tmp_path / "in.jsonl").write_bytes(b"\n".join(lines))
    with open(tmp_path / "in.jsonl", "rb") as stream:
        (_, part), = list(line_ranges(stream, str(tmp_path / "in.jsonl"), 64, 0))
    sent = encoded_chunk("optimize", 5, lines, gzip_level=gzip_level)
    spilled = encoded_chunk("optimize", 5, part, gzip_level=gzip_level, spill_dir=str(tmp_path))
    assert spilled.data == b"" and spilled.spilled is not None
    assert spilled.read() == sent.data
    assert (spilled.lines, spilled.errors, spilled.compressed) == (sent.lines, sent.errors, sent.compressed)


@pytest.mark.parametrize("suffix", [".jsonl", ".jsonl.gz"])
def test_the_writer_copies_a_spilled_chunk_and_removes_its_file(tmp_path, suffix):
    lines = _lines()
    outputs = {}
    for name, spill in (("sent", None), ("spilled", str(tmp_path))):
        # a plain chunk (the writer compresses a gzip output's) and a compressed one
        chunks = [encoded_chunk("optimize", 0, lines, spill_dir=spill),
                  encoded_chunk("optimize", 4, lines, gzip_level=6, spill_dir=spill)]
        if suffix == ".jsonl":
            chunks[1] = encoded_chunk("optimize", 4, lines, spill_dir=spill)
        output = Output(str(tmp_path / f"{name}{suffix}"), resume=False, gzip_level=6)
        for chunk in chunks:
            output.write(chunk)
        output.close()
        assert output.done == 8
        outputs[name] = (tmp_path / f"{name}{suffix}").read_bytes()
    assert outputs["spilled"] == outputs["sent"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{name}{suffix}" for name in outputs)


def test_a_spilled_chunk_is_copied_to_a_pipe(tmp_path):
    chunk = encoded_chunk("optimize", 0, _lines(), spill_dir=str(tmp_path))
    expected = chunk.read()
    code = ("import sys; from graspforce.app.datasets import EncodedChunk, Output; "
            f"o = Output('-', resume=False); o.write(EncodedChunk(b'', 4, 2, spilled={chunk.spilled!r})); o.close()")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, env=ENV, check=True)
    assert result.stdout == expected
    assert not os.path.exists(chunk.spilled)


def test_ranges_and_piped_lines_give_the_same_bytes_and_leave_no_spill_folder(tmp_path):
    """A local run of a file (ranges in, files out) and of the same lines through stdin (lines sent to the workers)
    write the same bytes, and the run's spill folder is gone after each."""
    lines = _lines() * 40
    source = tmp_path / "in.jsonl"
    source.write_bytes(b"\n".join(lines) + b"\n")
    temp = tmp_path / "temp"
    temp.mkdir()
    env = {**ENV, "TMPDIR": str(temp)}
    args = ["run", "optimize", "-o", str(tmp_path / "ranges.jsonl"), "--workers", "2", "--chunk-size", "7"]
    first = subprocess.run(CLI + args[:2] + [str(source)] + args[2:], capture_output=True, env=env)
    assert first.returncode == 0, first.stderr
    assert list(temp.iterdir()) == []
    args[3] = str(tmp_path / "stdin.jsonl")
    second = subprocess.run(CLI + args[:2] + ["-"] + args[2:], input=source.read_bytes(), capture_output=True,
                            env=env)
    assert second.returncode == 0, second.stderr
    assert list(temp.iterdir()) == []
    assert (tmp_path / "ranges.jsonl").read_bytes() == (tmp_path / "stdin.jsonl").read_bytes()
    assert (tmp_path / "ranges.jsonl").read_bytes().count(b"\n") == len(lines)


def test_an_unwritable_spill_folder_is_an_output_error(tmp_path):
    with pytest.raises(DatasetError, match="cannot write the run's temporary file"):
        encoded_chunk("optimize", 0, _lines(), spill_dir=str(tmp_path / "missing"))


def test_without_a_temporary_folder_the_chunks_come_back_through_the_pipes(tmp_path, monkeypatch):
    from graspforce.app import datasets
    from graspforce.app.engines import LocalEngine

    lines = _lines() * 5
    source = tmp_path / "in.jsonl"
    source.write_bytes(b"\n".join(lines) + b"\n")

    def no_folder(*args, **kwargs):
        raise PermissionError("no temporary folder")

    expected = b"".join(encoded_chunk("optimize", start, lines[start:start + 7]).data for start in range(0, 20, 7))
    monkeypatch.setattr(datasets.tempfile, "TemporaryDirectory", no_folder)
    summary = datasets.run_dataset("optimize", str(source), str(tmp_path / "out.jsonl"), LocalEngine(1), chunk_size=7)
    assert (summary.total, summary.errors) == (20, 10)
    assert (tmp_path / "out.jsonl").read_bytes() == expected


def test_a_spilled_file_that_ends_early_is_an_output_error_not_a_hang(tmp_path, monkeypatch):
    from graspforce.app import datasets

    chunk = encoded_chunk("optimize", 0, _lines(), spill_dir=str(tmp_path))
    monkeypatch.setattr(datasets.os, "sendfile", lambda *args: 0)  # what sendfile returns at the file's end
    output = Output(str(tmp_path / "out.jsonl"), resume=False)
    with pytest.raises(DatasetError, match="cannot write output"):
        output.write(chunk)
    output.close()


def test_without_sendfile_a_spilled_chunk_is_written_whole_in_parts(tmp_path, monkeypatch):
    """Where sendfile cannot write to OUTPUT the chunk is read and written, a pipe taking part of a block at a
    time."""
    from graspforce.app import datasets

    chunk = encoded_chunk("optimize", 0, _lines(), spill_dir=str(tmp_path))
    expected = chunk.read()
    write = os.write

    def refuse(*args):
        raise OSError(errno.EINVAL, "sendfile cannot write there")

    monkeypatch.setattr(datasets.os, "sendfile", refuse)
    monkeypatch.setattr(datasets.os, "write", lambda fd, data: write(fd, bytes(data[:1000])))
    output = Output(str(tmp_path / "out.jsonl"), resume=False)
    output.write(chunk)
    output.close()
    assert (tmp_path / "out.jsonl").read_bytes() == expected and len(expected) > 3000
