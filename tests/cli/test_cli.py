"""`graspforce run` over JSON Lines: order, error lines, engines giving the same bytes, resume after an interrupt or
a killed worker, gzip, stdin/stdout, unreadable and empty inputs. The CLI runs as a real subprocess."""

from __future__ import annotations

import gzip
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import orjson
import pytest

from graspforce.app.config import Settings
from graspforce.app.datasets import strip_timings
from graspforce.app.services import run_item
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from tests.helpers import random_rotation, transform_document

CLI = [sys.executable, "-m", "graspforce.app.cli"]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def _requests(count: int, seed: int = 0) -> tuple[list[str], set[int]]:
    """Fig. 2-like grasps under random rigid motions and loads, 5% of them bad (not JSON, or a bad field)."""
    rng = np.random.default_rng(seed)
    lines, bad = [], set()
    makers = list(PAPER_GRASPS.values()) + [lambda: fingertip_grasp(4)]
    for i in range(count):
        doc = transform_document(makers[i % 4](), random_rotation(rng), rng.normal(0, 0.1, 3))
        doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.01, 3))))
        if rng.random() < 0.05:
            bad.add(i)
            kind = i % 3
            if kind == 0:
                lines.append('{"contacts": [')
                continue
            if kind == 1:
                doc["contacts"][0]["mu"] = -0.5
            else:
                doc["contacts"][1]["normal"] = [0, 0, 0]
        lines.append(json.dumps(doc))
    return lines, bad


def _run(*args, input_bytes=None, check=True):
    result = subprocess.run(CLI + list(args), input=input_bytes, capture_output=True, env=ENV, timeout=600)
    if check:
        assert result.returncode == 0, result.stderr.decode()[-2000:]
    return result


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    lines, bad = _requests(1000)
    path = folder / "grasps.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return folder, path, lines, bad


@pytest.fixture(scope="module")
def reference_output(dataset):
    folder, path, lines, bad = dataset
    out = folder / "one_worker.jsonl"
    result = _run("run", "optimize", str(path), "-o", str(out), "--workers", "1")
    assert "1000 requests: " in result.stderr.decode()
    return out.read_bytes()


def test_every_index_once_in_order_with_errors_naming_the_field(dataset, reference_output):
    folder, path, lines, bad = dataset
    items = [orjson.loads(line) for line in reference_output.splitlines()]
    assert [item["index"] for item in items] == list(range(1000))
    assert {item["index"] for item in items if not item["ok"]} == bad
    for item in items:
        if item["index"] in bad:
            assert item["error"]["errors"] and item["error"]["status"] in (400, 422)
            fields = [e["field"] for e in item["error"]["errors"]]
            assert any(f in ("$", "contacts[0].mu", "contacts[1].normal") for f in fields), fields
    settings = Settings()
    for i in range(0, 1000, 97):  # good lines equal the in-process answers
        expected = run_item("optimize", lines[i], settings, index=i, where=f"line {i + 1}")
        if expected["result"] is not None:
            strip_timings(expected["result"])
        assert orjson.loads(orjson.dumps(expected, option=orjson.OPT_SERIALIZE_NUMPY)) == items[i]


def test_two_workers_and_other_chunks_give_the_same_bytes(dataset, reference_output):
    folder, path, _, _ = dataset
    out = folder / "two_workers.jsonl"
    _run("run", "optimize", str(path), "-o", str(out), "--workers", "2", "--chunk-size", "13")
    assert out.read_bytes() == reference_output


def test_ray_engine_gives_the_same_bytes(dataset, reference_output):
    pytest.importorskip("ray")
    folder, path, _, _ = dataset
    out = folder / "ray.jsonl"
    _run("run", "optimize", str(path), "-o", str(out), "--engine", "ray", "--workers", "2")
    assert out.read_bytes() == reference_output


def _start_run(path: Path, out: Path, workers: int) -> subprocess.Popen:
    # Ctrl-C as a terminal delivers it: a test process started in the background of a shell without job control
    # inherits SIGINT ignored, and so would the run (Python then installs no handler for it)
    return subprocess.Popen(CLI + ["run", "optimize", str(path), "-o", str(out), "--workers", str(workers),
                                   "--chunk-size", "16"], env=ENV, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_lines(path: Path, count: int, process, limit: float = 120.0) -> None:
    """Until ``path`` has ``count`` lines. The interrupting tests wait for a tenth of the 1,000 lines: a run answers
    them in about a second, so most of it is left to interrupt."""
    deadline = time.time() + limit
    while time.time() < deadline:
        if path.exists() and path.read_bytes().count(b"\n") >= count:
            return
        if process.poll() is not None:
            raise AssertionError("the run ended before it could be interrupted")
        time.sleep(0.05)
    raise AssertionError("no progress")


def test_interrupt_then_resume_equals_an_uninterrupted_run(dataset, reference_output):
    folder, path, _, _ = dataset
    out = folder / "interrupted.jsonl"
    process = _start_run(path, out, workers=1)
    _wait_for_lines(out, 100, process)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr.decode()[-1000:]
    assert b"interrupted" in stderr
    partial = out.read_bytes()
    assert 100 <= partial.count(b"\n") < 1000 and partial.endswith(b"\n")
    assert reference_output.startswith(partial)
    result = _run("run", "optimize", str(path), "-o", str(out), "--workers", "2", "--resume")
    assert b"resumed after" in result.stderr
    assert out.read_bytes() == reference_output


def _descendants(pid: int) -> list[int]:
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parent = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(parent, []).append(int(entry))
    out, stack = [], [pid]
    while stack:
        for child in children.get(stack.pop(), []):
            out.append(child)
            stack.append(child)
    return out


def test_a_killed_worker_loses_nothing(dataset, reference_output):
    folder, path, _, _ = dataset
    out = folder / "killed.jsonl"
    process = _start_run(path, out, workers=2)
    _wait_for_lines(out, 100, process)
    workers = _descendants(process.pid)
    assert workers
    os.kill(workers[-1], signal.SIGKILL)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr.decode()[-1000:]
    assert out.read_bytes() == reference_output


def test_a_pool_found_broken_while_chunks_are_handed_out_is_replaced(dataset, reference_output):
    """The killed worker above, at the moment that a run met once in CI: the pool is found broken when the next
    chunk is submitted, before any result shows the break. That chunk, and every one after it, is answered by a
    fresh pool, the same bytes as a run that lost no worker."""
    from graspforce.app.engines import LocalEngine

    lines = dataset[1].read_bytes().splitlines()[:60]
    chunks = [(start, lines[start:start + 5]) for start in range(0, len(lines), 5)]
    engine = LocalEngine(workers=2)
    broken_at = []

    def handed_out():
        for i, chunk in enumerate(chunks):
            if i == 5:  # four chunks in flight and one result taken: kill a worker, and wait until the pool knows
                os.kill(next(iter(engine._pool._processes)), signal.SIGKILL)
                deadline = time.monotonic() + 60
                while not engine._pool._broken and time.monotonic() < deadline:
                    time.sleep(0.01)
                broken_at.append(bool(engine._pool._broken))
            yield chunk

    try:
        answered = b"".join(chunk.data for chunk in engine.map_ordered("optimize", handed_out()))
    finally:
        engine.close()
    assert broken_at == [True]
    assert answered == b"".join(reference_output.splitlines(keepends=True)[:60])


def test_gzip_in_and_out_and_resume_of_a_cut_gzip_file(dataset, reference_output):
    folder, path, _, _ = dataset
    gz_in, gz_out = folder / "grasps.jsonl.gz", folder / "answers.jsonl.gz"
    gz_in.write_bytes(gzip.compress(path.read_bytes()))
    _run("run", "optimize", str(gz_in), "-o", str(gz_out), "--workers", "2")
    assert gzip.decompress(gz_out.read_bytes()) == reference_output
    data = gz_out.read_bytes()
    gz_out.write_bytes(data[: len(data) // 2])  # cut in the middle of a member, as a kill would
    _run("run", "optimize", str(gz_in), "-o", str(gz_out), "--workers", "2", "--resume")
    assert gzip.decompress(gz_out.read_bytes()) == reference_output


def test_gzip_output_is_the_same_bytes_whoever_compresses_it_and_its_level_is_honoured(dataset, reference_output):
    """With --workers 1 on a machine of more cores the writer compresses beside the worker; with --workers 2 (every
    core of the test machine) the workers compress their own chunks: one gzip file, member for member."""
    folder, path, _, _ = dataset
    outputs = {}
    for workers, level in ((1, None), (2, None), (1, "6"), (2, "6"), (2, "1"), (2, "9")):
        out = folder / f"answers-{workers}-{level}.jsonl.gz"
        _run("run", "optimize", str(path), "-o", str(out), "--workers", str(workers),
             *(() if level is None else ("--gzip-level", level)))
        outputs[workers, level] = out.read_bytes()
        assert gzip.decompress(outputs[workers, level]) == reference_output  # the standard library's inflate
    assert outputs[1, None] == outputs[2, None] and outputs[1, "6"] == outputs[2, "6"]
    assert len(outputs[2, "1"]) > len(outputs[2, "6"]) > len(outputs[2, "9"])
    # the default (ISA-L's deflate) packs answers tighter than zlib's fastest level, and is not zlib's level 6
    assert len(outputs[2, "1"]) > len(outputs[2, None]) != len(outputs[2, "6"])
    for level in ("0", "10", "fastest", "-1"):
        result = _run("run", "optimize", str(path), "-o", str(folder / "x.jsonl.gz"), "--gzip-level", level,
                      check=False)
        assert result.returncode == 1 and b"--gzip-level" in result.stderr, level


def test_stdin_to_stdout(dataset):
    _, path, lines, _ = dataset
    body = ("\n".join(lines[:20]) + "\n").encode()
    result = _run("run", "analyze", "-", "-o", "-", "--workers", "1", input_bytes=body)
    items = [json.loads(line) for line in result.stdout.decode().splitlines()]
    assert [item["index"] for item in items] == list(range(20))
    assert b"20 requests: " in result.stderr


def test_unreadable_input_and_empty_file(tmp_path):
    kept = tmp_path / "kept.jsonl"
    kept.write_bytes(b"an earlier run's answers\n")
    result = _run("run", "optimize", str(tmp_path / "missing.jsonl"), "-o", str(kept), check=False)
    assert result.returncode == 1 and b"missing.jsonl" in result.stderr
    assert kept.read_bytes() == b"an earlier run's answers\n"  # an unreadable input leaves OUTPUT as it was
    not_gzip = tmp_path / "plain.jsonl.gz"
    not_gzip.write_text('{"contacts": []}\n')
    result = _run("run", "optimize", str(not_gzip), "-o", str(tmp_path / "o.jsonl"), check=False)
    assert result.returncode == 1 and b"plain.jsonl.gz" in result.stderr
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    result = _run("run", "optimize", str(empty), "-o", str(tmp_path / "o.jsonl"))
    assert b"0 requests: 0 ok, 0 errors" in result.stderr and (tmp_path / "o.jsonl").read_bytes() == b""
    result = _run("run", "optimize", str(empty), check=False)  # no -o
    assert result.returncode == 1


@pytest.mark.parametrize("progress", [False, True])
def test_a_corrupt_or_cut_gzip_input_is_an_input_error_after_the_lines_before_it(tmp_path, progress):
    """Inflate fails inside the file (a corrupt block, a stream cut short): the run says it cannot read its input
    and exits 1, after writing the answers of the chunks read before; with a progress bar, counting the lines finds
    it first, before OUTPUT is made."""
    lines, _ = _requests(300)
    first, second = (gzip.compress(("\n".join(part) + "\n").encode(), compresslevel=1, mtime=0)
                     for part in (lines[:160], lines[160:]))
    corrupt = bytearray(second)
    corrupt[10] |= 0b110  # the second member's first deflate block of type 3, which does not exist
    for name, data in (("corrupt", first + bytes(corrupt)), ("cut", (first + second)[: len(first) + len(second) // 2])):
        source = tmp_path / f"{name}.jsonl.gz"
        source.write_bytes(data)
        out = tmp_path / f"{name}-out.jsonl"
        result = _run("run", "optimize", str(source), "-o", str(out), "--workers", "1", "--chunk-size", "16",
                      *(["--progress"] if progress else []), check=False)
        stderr = result.stderr.decode()
        assert result.returncode == 1 and "cannot read input" in stderr and "Traceback" not in stderr, stderr[-800:]
        if progress:  # found before OUTPUT is made
            assert not out.exists()
        else:
            written = out.read_bytes().count(b"\n")
            assert written % 16 == 0 and written >= 16


def test_blank_lines_are_error_lines(tmp_path):
    doc = json.dumps(PAPER_GRASPS["fig2_dexterous"]())
    source = tmp_path / "gaps.jsonl"
    source.write_text(f"{doc}\n\n{doc}\n")
    result = _run("run", "optimize", str(source), "-o", "-", "--workers", "1")
    items = [json.loads(line) for line in result.stdout.decode().splitlines()]
    assert [i["ok"] for i in items] == [True, False, True] and "empty line" in items[1]["error"]["detail"]


def test_scene_lines_and_a_scene_batch_give_the_single_answers(tmp_path):
    """Scene requests run through the command line and the batch endpoint like any other: the same answers as one
    by one, a bad scene an error line naming its field."""
    from fastapi.testclient import TestClient

    from graspforce.app.main import app
    from graspforce.schemas.scene_examples import SCENE_EXAMPLES

    requests = [make() for make in SCENE_EXAMPLES.values()]
    bad = SCENE_EXAMPLES["jaw_box"]()
    bad["scene"]["object"] = "cup"
    requests.insert(2, bad)
    source, target = tmp_path / "scenes.jsonl", tmp_path / "answers.jsonl"
    source.write_text("\n".join(json.dumps(r) for r in requests) + "\n")
    _run("run", "optimize", str(source), "-o", str(target), "--workers", "1")
    lines = [json.loads(line) for line in target.read_text().splitlines()]
    singles = [run_item("optimize", json.dumps(r), Settings(), index=i, where=f"line {i + 1}")
               for i, r in enumerate(requests)]
    for item in singles:
        if item["result"] is not None:
            strip_timings(item["result"])
    assert lines == json.loads(orjson.dumps(singles, option=orjson.OPT_SERIALIZE_NUMPY))
    assert not lines[2]["ok"] and lines[2]["error"]["errors"][0]["field"] == "scene.object"
    with TestClient(app) as client:
        batch = client.post("/v1/batch/optimize", json={"requests": requests}).json()["results"]
    assert [item["ok"] for item in batch] == [item["ok"] for item in lines]
    assert strip_timings(batch[0]["result"]) == lines[0]["result"]


def _processes_with(marker: str) -> list[int]:
    """The processes whose environment holds ``marker`` (a run's own processes inherit its environment)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if marker.encode() in Path(f"/proc/{entry}/environ").read_bytes():
                    found.append(int(entry))
            except OSError:
                continue
    return found


def test_sigterm_ends_the_whole_run_leaving_complete_lines_and_resume_finishes(dataset, reference_output):
    """SIGTERM to `graspforce run`: it exits 143 with only complete lines, no process of the run (its workers) is
    left, nor the workers' spill folder, the caller's communicate() returns, and --resume finishes the file."""
    import uuid

    folder, path, _, _ = dataset
    out = folder / "terminated.jsonl"
    temp = folder / "terminated-temp"
    temp.mkdir()
    marker = f"GRASPFORCE_TEST_RUN={uuid.uuid4().hex}"
    name, value = marker.split("=")
    process = subprocess.Popen(CLI + ["run", "optimize", str(path), "-o", str(out), "--workers", "2",
                                      "--chunk-size", "16", "--progress"],
                               env={**ENV, name: value, "TMPDIR": str(temp)}, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    _wait_for_lines(out, 100, process)
    assert len(_processes_with(marker)) >= 3  # the run and its two workers
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)  # returns: nothing of the run holds the pipes
    assert process.returncode == 143, stderr.decode()[-1000:]
    deadline = time.time() + 5
    while _processes_with(marker) and time.time() < deadline:
        time.sleep(0.1)
    assert not _processes_with(marker)
    assert list(temp.iterdir()) == []
    partial = out.read_bytes()
    assert partial.endswith(b"\n") and reference_output.startswith(partial)
    done = partial.count(b"\n")
    result = _run("run", "optimize", str(path), "-o", str(out), "--workers", "1", "--resume", "--progress")
    assert out.read_bytes() == reference_output
    # the bar starts at the lines already done
    first = result.stderr.decode().split("\r")[1]
    assert int(first.split("]")[1].split("/")[0]) >= done


def test_the_workers_are_forks_of_the_run(dataset):
    """A run's processes are the run and its workers, each a fork of it (app.worker_start): no forkserver and no
    resource tracker, which were two more interpreters starting beside the run."""
    import uuid

    folder, path, _, _ = dataset
    marker = f"GRASPFORCE_TEST_RUN={uuid.uuid4().hex}"
    name, value = marker.split("=")
    out = folder / "forked.jsonl"
    process = subprocess.Popen(CLI + ["run", "optimize", str(path), "-o", str(out), "--workers", "2",
                                      "--chunk-size", "16"], env={**ENV, name: value}, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    try:
        _wait_for_lines(out, 50, process)
        others = [pid for pid in _processes_with(marker) if pid != process.pid]
        command = Path(f"/proc/{process.pid}/cmdline").read_bytes()
        parents = [_status_field(pid, "PPid") for pid in others]
        commands = [Path(f"/proc/{pid}/cmdline").read_bytes() for pid in others]
        # the run catches SIGTERM (to stop after the chunks answered); its forks reset it: SIGTERM ends a worker
        caught = [_status_field(pid, "SigCgt") >> (signal.SIGTERM - 1) & 1 for pid in [process.pid] + others]
        ignored = [_status_field(pid, "SigIgn") >> (signal.SIGINT - 1) & 1 for pid in others]
    finally:
        process.communicate(timeout=300)
    assert len(others) == 2 and parents == [process.pid] * 2 and commands == [command] * 2
    assert caught == [1, 0, 0] and ignored == [1, 1]
    assert process.returncode == 0


def _status_field(pid: int, name: str) -> int:
    """A number of /proc/PID/status: PPid in decimal, the signal masks (SigCgt, SigIgn) in hexadecimal."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(name + ":"):
            value = line.split()[1]
            return int(value, 16) if name.startswith("Sig") else int(value)
    raise AssertionError(f"no {name} of {pid}")


def test_workers_fork_only_from_a_process_of_one_thread():
    """A fork copies only the thread that calls it; a process running other threads gets a forkserver instead."""
    code = ("import threading\n"
            "from graspforce.app.worker_start import worker_context\n"
            "alone = worker_context('optimize').get_start_method()\n"
            "stop = threading.Event()\n"
            "threading.Thread(target=stop.wait, daemon=True).start()\n"
            "print(alone, worker_context('optimize').get_start_method())\n"
            "stop.set()\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)
    assert done.stdout.split() == ["fork", "forkserver"], done.stderr


@pytest.mark.parametrize("mistake", [["--workers", "0"], ["--gzip-level", "0"], ["--fields", "nonsense"],
                                     ["--ray-address", "auto"]])
def test_a_refused_command_line_leaves_no_process_behind(tmp_path, mistake):
    """A refused command line starts no process (the workers fork only once the run has begun)."""
    import uuid

    source = tmp_path / "in.jsonl"
    source.write_text(json.dumps(PAPER_GRASPS["fig2_dexterous"]()) + "\n")
    marker = f"GRASPFORCE_TEST_RUN={uuid.uuid4().hex}"
    name, value = marker.split("=")
    result = subprocess.run(CLI + ["run", "optimize", str(source), "-o", str(tmp_path / "out.jsonl"), *mistake],
                            env={**ENV, name: value}, capture_output=True, timeout=60)
    assert result.returncode == 1 and b"error" in result.stderr, result.stderr
    deadline = time.time() + 5
    while _processes_with(marker) and time.time() < deadline:
        time.sleep(0.1)
    assert not _processes_with(marker)
    assert not (tmp_path / "out.jsonl").exists()


def test_error_lines_name_the_input_line_from_one(tmp_path):
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    source.write_text(json.dumps(PAPER_GRASPS["fig2_dexterous"]()) + "\n" + json.dumps(PAPER_GRASPS["fig2_dexterous"]())
                      + "\n" + '{"contacts": [' + "\n")
    _run("run", "analyze", str(source), "-o", str(target), "--workers", "1")
    third = json.loads(target.read_text().splitlines()[2])
    assert third["index"] == 2 and third["error"]["instance"] == "line 3"


def test_no_bases_and_fields_shape_the_answers(tmp_path):
    source, target = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    keeps = PAPER_GRASPS["fig2_dexterous"]()
    keeps["options"]["include_bases"] = True  # a line that says so keeps its bases
    bare = PAPER_GRASPS["fig2_dexterous"]()
    bare.pop("options", None)  # no options at all: the run's default applies
    source.write_text(json.dumps(PAPER_GRASPS["fig2_dexterous"]()) + "\n" + json.dumps(keeps) + "\n" + json.dumps(bare)
                      + "\n")
    _run("run", "optimize", str(source), "-o", str(target), "--workers", "1", "--no-bases")
    first, second, third = (json.loads(line)["result"] for line in target.read_text().splitlines())
    assert first["subspaces"]["active"]["basis"] is None and second["subspaces"]["active"]["basis"] is not None
    assert third["subspaces"]["active"]["basis"] is None
    assert first["objective_value"] == second["objective_value"]
    assert len(json.dumps(first)) < len(json.dumps(second))
    _run("run", "optimize", str(source), "-o", str(target), "--workers", "1", "--fields", "status,objective_value")
    for line in target.read_text().splitlines():
        assert set(json.loads(line)["result"]) == {"status", "objective_value"}
    bad = _run("run", "optimize", str(source), "-o", str(target), "--fields", "status,torque", check=False)
    assert bad.returncode == 1 and b"torque" in bad.stderr and b"joint_torques" in bad.stderr


def _collector_state():
    import gc
    return gc.get_threshold()[0], gc.get_freeze_count()


def test_dataset_workers_keep_the_solver_out_of_the_collector():
    """A worker starts with the solver it was forked with frozen (app.collector), so the collector's full passes do
    not walk it on every chunk; the parent process, which may be a library user's, keeps its own collector."""
    import gc

    from graspforce.app.collector import GC_YOUNG_THRESHOLD
    from graspforce.app.engines import LocalEngine

    before = gc.get_threshold()
    engine = LocalEngine(workers=1)
    pool = engine._new_pool("optimize")
    try:
        threshold, frozen = pool.submit(_collector_state).result(timeout=120)
    finally:
        pool.shutdown()
    assert threshold == GC_YOUNG_THRESHOLD
    assert frozen > 10_000  # numpy and the service, imported before the fork (by this process or a forkserver)
    assert gc.get_threshold() == before


def _collections_while_answering(lines: list[bytes]) -> tuple[int, int]:
    """In a worker: run_chunk over lines, counting the collections that start inside a slice and after one."""
    import gc

    from graspforce.app import datasets

    inside, counts = [False], [0, 0]
    original = datasets._answered_lines

    def answered(*args):
        inside[0] = True
        try:
            return original(*args)
        finally:
            inside[0] = False

    def count(phase, info):
        if phase == "start":
            counts[0 if inside[0] else 1] += 1

    datasets._answered_lines = answered
    gc.callbacks.append(count)
    try:
        datasets.run_chunk("optimize", 0, lines)
    finally:
        gc.callbacks.remove(count)
        datasets._answered_lines = original
    return counts[0], counts[1]


def test_dataset_workers_collect_between_slices_not_inside_them():
    """A young collection inside a slice walks the slice's live objects for nothing; a worker collects after each
    slice instead (app.collector.held_collection), at least once per slice."""
    from graspforce.app.engines import LocalEngine

    from graspforce.app.datasets import STACK_LINES

    lines = [orjson.dumps(PAPER_GRASPS["fig2_dexterous"]())] * (3 * STACK_LINES)  # three slices, each allocating
    # well over 10,000 objects
    engine = LocalEngine(workers=1)
    pool = engine._new_pool("optimize")
    try:
        inside, after = pool.submit(_collections_while_answering, lines).result(timeout=120)
    finally:
        pool.shutdown()
    assert inside == 0
    assert after >= 3


def test_stack_slices_hold_a_limited_count_and_size_of_lines_in_order():
    from graspforce.app.datasets import STACK_BYTES, STACK_LINES, stack_slices

    def slices(sizes):
        lines = [b"x" * size for size in sizes]
        found = list(stack_slices(lines))
        # consecutive, in order, every line once
        assert [first for first, _ in found] + [len(lines)] == [0] + [end for _, end in found]
        for first, end in found:
            assert end > first
            # within both limits, or one line alone; and no room left for the next line
            assert end - first == 1 or (end - first <= STACK_LINES and sum(sizes[first:end]) <= STACK_BYTES)
            if end < len(lines):
                assert end - first == STACK_LINES or sum(sizes[first:end + 1]) > STACK_BYTES
        return [end - first for first, end in found]

    assert slices([]) == []
    assert slices([10] * (2 * STACK_LINES + 3)) == [STACK_LINES, STACK_LINES, 3]
    third = STACK_BYTES // 3
    assert slices([third] * 7) == [3, 3, 1]
    assert slices([third + 1] * 5) == [2, 2, 1]
    assert slices([10, STACK_BYTES + 1, 10, 10]) == [1, 1, 2]  # a line over the limit alone
    assert slices([STACK_BYTES, 1, STACK_BYTES]) == [1, 1, 1]
    rng = np.random.default_rng(3)
    for _ in range(20):
        slices(list(rng.integers(1, STACK_BYTES // 8, rng.integers(1, 600))))


def _page_faults_over_chunks() -> int:
    """Minor page faults of twenty rounds of ten 4 MB arrays alive together, as a chunk's stacks (after two rounds
    that warm the heap up)."""
    import resource

    def rounds(count):
        for _ in range(count):
            arrays = [np.ones(512 * 1024) for _ in range(10)]
            del arrays

    rounds(2)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    rounds(20)
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def test_dataset_workers_reuse_the_heap_for_their_stacks():
    """A run's worker serves its chunks' large arrays from the heap (app.allocator): they fault no pages in once the
    heap holds them, where a process with glibc's defaults gives them back and faults every page in again."""
    from graspforce.app.engines import LocalEngine

    engine = LocalEngine(workers=1)
    pool = engine._new_pool("optimize")
    try:
        in_worker = pool.submit(_page_faults_over_chunks).result(timeout=120)
    finally:
        pool.shutdown()
    code = "from tests.cli.test_cli import _page_faults_over_chunks; print(_page_faults_over_chunks())"
    by_default = int(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                    cwd=Path(__file__).resolve().parents[2]).stdout)
    assert by_default > 10_000  # 20 rounds x 40 MB: glibc's defaults trim the heap and fault its pages in again
    assert in_worker < by_default / 100
    # and settling it starts no process (ctypes.util.find_library runs ldconfig: a fork and exec in every worker)
    code = ("import sys; sys.modules['subprocess'] = None; from graspforce.app.allocator import settle_allocator; "
            "print(settle_allocator())")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "True"


def test_held_collection_frees_a_blocks_cycles_when_it_ends(monkeypatch):
    """Cyclic garbage made inside the block lives until the block ends, not longer; outside graspforce's own
    processes the block leaves the owner's collector alone."""
    import gc
    import weakref

    from graspforce.app import collector

    class Node:
        pass

    def cycle():
        node = Node()
        node.self = node
        return weakref.ref(node)

    monkeypatch.setattr(collector, "_settled", False)  # a library user's process: its collector is untouched
    with collector.held_collection():
        assert gc.isenabled()
    monkeypatch.setattr(collector, "_settled", True)
    thresholds = gc.get_threshold()
    gc.set_threshold(10**9, *thresholds[1:])  # only the block's own collection may free the cycle
    try:
        with collector.held_collection():
            assert not gc.isenabled()
            ref = cycle()
            assert ref() is not None
        assert gc.isenabled()
        assert ref() is None
    finally:
        gc.set_threshold(*thresholds)


_SEMAPHORES_AT_THE_TRACKERS_STOP = """
import concurrent.futures.process as pool_module, gc, multiprocessing.synchronize as synchronize, sys, time
from graspforce.app import engines

# the pool's manager thread is slow to let go of the pool's queues (as when the machine is busy)
join_internals = pool_module._ExecutorManagerThread.join_executor_internals
def slow_join(self):
    time.sleep(0.3)
    join_internals(self)
pool_module._ExecutorManagerThread.join_executor_internals = slow_join

alive = []
stop_helpers = engines._stop_helpers
def counted():
    alive.append(sum(isinstance(o, synchronize.SemLock) for o in gc.get_objects()))
    stop_helpers()
engines._stop_helpers = counted

if __name__ == "__main__":
    import threading
    lines = sys.stdin.buffer.read().splitlines()
    # another thread running: the pool's workers come from a forkserver, beside the resource tracker
    idle = threading.Event()
    threading.Thread(target=idle.wait, daemon=True).start()
    engine = engines.LocalEngine(workers=2)
    chunks = list(engine.map_ordered("optimize", [(0, lines[:2]), (2, lines[2:])]))
    engine.close()
    print(alive[0], len(chunks))
"""


def test_a_closed_engine_frees_its_semaphores_before_it_stops_the_resource_tracker(dataset, tmp_path):
    """A forkserver pool's queues (a process running other threads: app.worker_start) hold semaphores the resource
    tracker has registered. Stopped first, the tracker unlinks them as leaked, and the queues' own unlink at exit
    then fails: tracebacks on a finished run's stderr (a run in four on a busy machine). close() lets the pool's
    manager thread end and collects the queues first."""
    script = tmp_path / "close.py"
    script.write_text(_SEMAPHORES_AT_THE_TRACKERS_STOP)
    lines = dataset[1].read_bytes().splitlines()[:4]
    done = subprocess.run([sys.executable, str(script)], input=b"\n".join(lines), capture_output=True, env=ENV,
                          timeout=120)
    assert done.returncode == 0, done.stderr.decode()
    assert done.stdout.split()[0] == b"0", "semaphores still alive when the resource tracker stopped"
    assert b"Traceback" not in done.stderr and b"leaked" not in done.stderr, done.stderr.decode()


def test_an_encoded_chunk_holds_the_chunks_lines_and_counts_its_errors(tmp_path):
    from graspforce.app.datasets import EncodedChunk, Output, encoded_chunk, run_chunk

    doc = json.dumps(PAPER_GRASPS["fig2_dexterous"]()).encode()
    lines = [doc, b"", b'{"contacts": [', doc]
    plain = encoded_chunk("optimize", 5, lines)
    packed = encoded_chunk("optimize", 5, lines, gzip_level=6)
    assert plain.data == b"".join(run_chunk("optimize", 5, lines)) and not plain.compressed
    assert packed.compressed and gzip.decompress(packed.data) == plain.data
    assert (plain.lines, plain.errors) == (packed.lines, packed.errors) == (4, 2)
    # the writer compresses a chunk its worker did not, into the member the worker would have made
    for name, chunk in (("by-writer", plain), ("by-worker", packed)):
        output = Output(str(tmp_path / f"{name}.jsonl.gz"), resume=False, gzip_level=6)
        output.write(chunk)
        output.close()
        assert output.done == 4
    assert (tmp_path / "by-writer.jsonl.gz").read_bytes() == (tmp_path / "by-worker.jsonl.gz").read_bytes()
    assert isinstance(plain, EncodedChunk)


def test_the_installed_command_runs_and_reports_its_status(tmp_path):
    """The `graspforce` console script (cli.console_main, which leaves without the interpreter's teardown) writes
    every answer and its summary before it goes, and exits with main's status."""
    script = Path(sys.executable).parent / "graspforce"
    if not script.exists():
        pytest.skip("no console script beside this interpreter")
    source = tmp_path / "in.jsonl"
    source.write_text((json.dumps(PAPER_GRASPS["fig2_dexterous"]()) + "\n") * 3)
    out = tmp_path / "out.jsonl"
    done = subprocess.run([str(script), "run", "optimize", str(source), "-o", str(out), "--workers", "2"],
                          capture_output=True, env=ENV, timeout=120)
    assert done.returncode == 0 and b"3 requests: 3 ok" in done.stderr, done.stderr
    assert [orjson.loads(line)["index"] for line in out.read_bytes().splitlines()] == [0, 1, 2]
    refused = subprocess.run([str(script), "run", "optimize", str(source), "-o", str(out), "--workers", "0"],
                             capture_output=True, env=ENV, timeout=60)
    assert refused.returncode == 1 and b"--workers" in refused.stderr
    usage = subprocess.run([str(script), "run"], capture_output=True, env=ENV, timeout=60)
    assert usage.returncode != 0 and b"usage:" in usage.stderr
