"""The expert dataset checks its files (issue 43): a truncated or missing data file, an
index line out of range and a garbage meta.json are refused with one line naming the file;
``repair=True`` drops exactly the damaged episodes; one writer at a time (a second process
is refused, naming the holder's pid, or waits); ``mode="r"`` reads a read-only copy."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from memnav.lit.expert_data import EpisodeRecord, ExpertDataset

ROOT = Path(__file__).resolve().parents[1]
PANO = (1, 4, 4, 3)
MAX_FRAMES, MAX_EPISODES = 40, 8
FILES = ("frames.u8", "labels.i1", "taken.i1", "poses.f8", "goals.u8")


def _episode(ds: ExpertDataset, length: int, k: int):
    """Episode ``k``: every array filled with values of ``k`` (so it can be recognised)."""
    frames = np.full((length, *PANO), k, np.uint8)
    return ds.append(frames, np.full(length, k % 4), np.full(length, (k + 1) % 4),
                     np.full((length, 3), k + 0.5), np.full(PANO, 100 + k, np.uint8),
                     scene_id="s", episode_id=f"e{k}", difficulty="easy", goal=[0, 0, 0],
                     round=0, learner="", stream=0, seq=k, success=True, expert_share=1.0)


def _intact(ds: ExpertDataset, rec) -> bool:
    k = int(rec.episode_id[1:])
    sl = slice(rec.start, rec.stop)
    return bool((ds.frames[sl] == k).all() and (ds.labels[sl] == k % 4).all()
                and (ds.taken[sl] == (k + 1) % 4).all() and (ds.poses[sl] == k + 0.5).all()
                and (ds.goal(rec) == 100 + k).all())


def _dataset(tmp_path: Path, lengths=(5, 5, 5)) -> Path:
    d = tmp_path / "d"
    ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    for k, n in enumerate(lengths):
        _episode(ds, n, k)
    return d


def _refusal(d: Path, **kw) -> str:
    with pytest.raises(ValueError) as e:
        ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES, **kw)
    msg = str(e.value)
    assert "\n" not in msg, msg
    return msg


@pytest.mark.parametrize("name", FILES)
def test_a_truncated_data_file_is_refused_naming_it(tmp_path, name):
    d = _dataset(tmp_path)
    f = d / name
    size = f.stat().st_size
    os.truncate(f, size - 1)
    msg = _refusal(d)
    assert msg.startswith(f"{f}: {size - 1} bytes, expected {size} bytes for "), msg
    assert "damaged (3 committed episodes)" in msg and "repair=True" in msg
    assert f.stat().st_size == size - 1  # not zero-extended behind our back


@pytest.mark.parametrize("name", ["poses.f8", "frames.u8"])
def test_a_deleted_data_file_is_refused_naming_it(tmp_path, name):
    d = _dataset(tmp_path)
    (d / name).unlink()
    msg = _refusal(d)
    assert msg.startswith(f"{d / name}: missing, expected "), msg
    assert "repair=True" in msg and not (d / name).exists()


@pytest.mark.parametrize("field, value, says", [
    ("start", MAX_FRAMES, f"start={MAX_FRAMES} outside [0, {MAX_FRAMES})"),
    ("start", -1, "start=-1 outside"),
    ("length", 0, "length=0 < 1"),
    ("length", -3, "length=-3 < 1"),
    ("length", MAX_FRAMES, f"start+length={5 + MAX_FRAMES} > max_frames={MAX_FRAMES}"),
    ("goal_slot", MAX_EPISODES, f"goal_slot={MAX_EPISODES} outside [0, {MAX_EPISODES})"),
    ("n", 0, "n=0 does not follow the previous lines' n=0"),  # two writers' commits
    ("start", 2.5, "start=2.5 is not an integer"),
])
def test_an_index_line_out_of_range_is_refused_naming_the_line(tmp_path, field, value, says):
    d = _dataset(tmp_path)
    index = d / "index.jsonl"
    lines = index.read_text().splitlines()
    rec = json.loads(lines[1])
    rec[field] = value
    lines[1] = json.dumps(rec)
    index.write_text("\n".join(lines) + "\n")
    msg = _refusal(d)
    assert msg.startswith(f"{index}: line 2: {says}"), msg
    assert "damaged (3 committed episodes)" in msg


def test_repair_drops_exactly_the_damaged_episodes(tmp_path):
    d = _dataset(tmp_path, lengths=(5,) * 6)  # frames 0..30, goal slots 0..5
    index = d / "index.jsonl"
    lines = index.read_text().splitlines()
    rec = json.loads(lines[1])
    rec["goal_slot"] = 99  # e1: out of range
    lines[1] = json.dumps(rec)
    index.write_text("\n".join(lines) + "\n")
    frame = int(np.prod(PANO))
    os.truncate(d / "frames.u8", 17 * frame + 7)  # e3 (15..20) cut, e4 and e5 gone
    with pytest.warns(UserWarning, match=r"d: repaired: dropped 4 damaged episodes"):
        ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES, repair=True)
    assert ds.repaired == 4
    assert [r.episode_id for r in ds.episodes()] == ["e0", "e2"]
    assert all(_intact(ds, r) for r in ds.episodes())
    assert (d / "frames.u8").stat().st_size == MAX_FRAMES * frame
    assert len(index.read_text().splitlines()) == 2
    again = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)  # no longer damaged
    assert [r.episode_id for r in again.episodes()] == ["e0", "e2"] and again.repaired == 0
    rec = _episode(again, 5, 7)  # at the cursor, after the last kept episode
    assert rec.start == 15 and _intact(again, rec) and all(_intact(again, r)
                                                           for r in again.episodes())


def test_repair_of_a_deleted_file_drops_every_episode_and_brings_none_back(tmp_path):
    d = _dataset(tmp_path)
    (d / "labels.i1").unlink()
    with pytest.warns(UserWarning, match="dropped 3 damaged episodes"):
        ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES, repair=True)
    assert ds.repaired == 3 and len(ds) == 0 and (d / "labels.i1").stat().st_size == MAX_FRAMES
    # a damaged episode that had overwritten an older one does not bring that one back
    small = tmp_path / "small"
    ds = ExpertDataset(small, PANO, 12, 4)
    for k in range(3):  # e2 is written at 0..6 over e0
        _episode(ds, 6, k)
    assert [r.episode_id for r in ds.episodes()] == ["e1", "e2"]
    lines = (small / "index.jsonl").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if '"e2"' in line)  # after e0's drop line
    rec = json.loads(lines[at])
    rec["goal_slot"] = -1
    lines[at] = json.dumps(rec)
    (small / "index.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match="dropped 1 damaged episodes"):
        fixed = ExpertDataset(small, PANO, 12, 4, repair=True)
    assert [r.episode_id for r in fixed.episodes()] == ["e1"] and _intact(fixed,
                                                                        fixed.episodes()[0])


WRITER = """
import os, signal, sys
import numpy as np
from memnav.lit.expert_data import ExpertDataset
PANO = {pano!r}
try:
    ds = ExpertDataset({path!r}, PANO, {max_frames}, {max_episodes})
    print("opened", flush=True)
except Exception as e:
    print("refused:", e, flush=True)
    ds = ExpertDataset({path!r}, PANO, {max_frames}, {max_episodes}, wait=60)
for k in range(10, 13):
    f = np.full((3, *PANO), k, np.uint8)
    ds.append(f, np.full(3, k % 4), np.full(3, (k + 1) % 4), np.full((3, 3), k + 0.5),
              np.full(PANO, 100 + k, np.uint8), scene_id="s", episode_id=f"e{{k}}",
              difficulty="easy", goal=[0, 0, 0], round=0, learner="", stream=1, seq=k,
              success=True, expert_share=1.0)
os.kill(os.getpid(), signal.SIGKILL)  # dies holding the lock: the kernel releases it
"""


def test_two_writers_never_lose_an_episode(tmp_path):
    d = tmp_path / "d"
    a = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    for k in range(2):
        _episode(a, 3, k)
    code = WRITER.format(pano=PANO, path=str(d), max_frames=MAX_FRAMES,
                         max_episodes=MAX_EPISODES)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        first = proc.stdout.readline()  # the second writer has opened, or was refused
        for k in range(2, 4):
            _episode(a, 3, k)
        if hasattr(a, "close"):
            a.close()
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGKILL, err[-2000:]
    after = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)  # the dead writer left no lock
    eps = after.episodes()
    assert sorted(r.episode_id for r in eps) == ["e0", "e1", "e10", "e11", "e12", "e2", "e3"]
    assert len({r.n for r in eps}) == 7 and all(_intact(after, r) for r in eps)
    assert first.startswith(f"refused: {d}: another process (pid {os.getpid()}, "), first


OPENER = """
import sys
from memnav.lit.expert_data import ExpertDataset
for _ in range(2):
    try:
        ExpertDataset({path!r}, {pano!r}, {max_frames}, {max_episodes})
        print("opened", flush=True)
    except Exception as e:
        print("refused:", e, flush=True)
    sys.stdin.readline()
"""


def test_a_forked_child_does_not_keep_the_writer_lock(tmp_path):
    d = _dataset(tmp_path)
    ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    code = OPENER.format(pano=PANO, path=str(d), max_frames=MAX_FRAMES,
                         max_episodes=MAX_EPISODES)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    pid = os.fork()
    if pid == 0:  # an env worker forked by a collector
        time.sleep(30)
        os._exit(0)
    try:
        held = proc.stdout.readline()
        del ds  # the parent's last writer goes: the lock must go with it, not stay with the child
        proc.stdin.write("\n")
        proc.stdin.flush()
        after = proc.stdout.readline()
        assert os.waitpid(pid, os.WNOHANG) == (0, 0)  # the child is still alive
    finally:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        proc.kill()
        proc.communicate()
    assert held.startswith(f"refused: {d}: another process (pid {os.getpid()}, "), held
    assert after == "opened\n", after


def test_a_read_only_dataset_can_be_read(tmp_path):
    d = _dataset(tmp_path)
    written = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES).episodes()
    paths = [d, *d.iterdir()]
    for p in paths[1:]:
        p.chmod(0o444)
    d.chmod(0o555)
    try:
        ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES, mode="r")
        assert all(getattr(ds, a).mode == "r" for a in ("frames", "labels", "taken", "poses",
                                                          "goals"))
        assert ds.episodes() == written and all(_intact(ds, r) for r in ds.episodes())
        with pytest.raises(ValueError, match=r"d: opened read-only \(mode='r'\); open it"):
            _episode(ds, 3, 9)
        if os.geteuid() != 0:  # root writes through chmod: no refusal to check
            msg = _refusal(d)
            assert "Permission denied" in msg and "mode='r'" in msg
    finally:
        for p in paths:
            p.chmod(0o755)
    with pytest.raises(ValueError, match="not an expert dataset"):
        ExpertDataset(tmp_path / "none", PANO, MAX_FRAMES, mode="r")
    assert not (tmp_path / "none").exists()


def test_a_reader_opens_beside_the_writer_and_refreshes(tmp_path):
    d = _dataset(tmp_path)
    writer = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    reader = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES, mode="r")
    _episode(writer, 4, 5)
    with open(d / "index.jsonl", "ab") as fh:  # a commit being written as it reads
        fh.write(b'{"n": 4, "start"')
    assert len(reader) == 3 and reader.refresh() == 1
    assert [r.episode_id for r in reader.episodes()] == ["e0", "e1", "e2", "e5"]
    assert all(_intact(reader, r) for r in reader.episodes())


def test_a_commit_after_a_torn_line_does_not_join_it(tmp_path):
    d = _dataset(tmp_path, lengths=(5, 5))
    with open(d / "index.jsonl", "a") as fh:
        fh.write('{"n": 2, "start": 10, "len')  # killed mid-append
    ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    _episode(ds, 3, 4)
    again = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    assert [r.episode_id for r in again.episodes()] == ["e0", "e1", "e4"]


@pytest.mark.parametrize("garbage", [b"{not json", b"\xff\xfe\x00", b"[1, 2]"])
def test_a_garbage_meta_json_is_one_line_naming_the_file(tmp_path, garbage):
    d = _dataset(tmp_path)
    (d / "meta.json").write_bytes(garbage)
    msg = _refusal(d)
    assert msg.startswith(f"{d / 'meta.json'}: ") and "the dataset's metadata is damaged" in msg


class _Killed(Exception):
    pass


@pytest.mark.parametrize("codec,max_frames", [("raw", MAX_FRAMES), ("png", 400)])
@pytest.mark.parametrize("max_episodes", [MAX_EPISODES, 64])  # the goal slots, or rows, run out
def test_a_crash_while_overwriting_dagger_episodes_leaves_them_dropped(tmp_path, monkeypatch,
                                                                       codec, max_frames,
                                                                       max_episodes):
    """The ring turns over DAgger episodes: the append logs them dropped before it writes
    over their rows and goal slot, so a run killed before its commit leaves every live
    episode intact. Without the drop line, the overwritten episode would be live over new
    bytes. (A 4 x 4 PNG takes several 12-byte rows: a larger ring.)"""
    d = tmp_path / "d"
    ds = ExpertDataset(d, PANO, max_frames, max_episodes, codec=codec)
    real, lines, killed = ExpertDataset._write_line, [], []

    def write_line(self, obj):
        if lines and "drop" in lines[-1]:  # the commit after a drop line: killed first
            killed.append(obj)
            raise _Killed
        lines.append(obj)
        real(self, obj)

    monkeypatch.setattr(ExpertDataset, "_write_line", write_line)
    _episode(ds, 2, 0)  # round 0 stays; DAgger episodes after it are the ring
    for k in range(1, 40):
        try:
            ds.append(np.full((3, *PANO), k, np.uint8), np.full(3, k % 4),
                      np.full(3, (k + 1) % 4), np.full((3, 3), k + 0.5),
                      np.full(PANO, 100 + k, np.uint8), scene_id="s", episode_id=f"e{k}",
                      difficulty="easy", goal=[0, 0, 0], round=1, learner="run",
                      stream=0, seq=k, success=True, expert_share=1.0)
        except _Killed:
            break
    else:
        pytest.fail("the ring never turned over a DAgger episode")
    monkeypatch.undo()
    dropped = lines[-1]["drop"]
    assert dropped and 0 not in dropped  # round 0 is kept
    recs = {r["n"]: EpisodeRecord(**r) for r in lines if "n" in r}
    new = EpisodeRecord(**killed[0])
    overlap = [n for n in dropped if recs[n].start < new.end and new.start < recs[n].end]
    if max_episodes == 64:  # slots to spare: the ring turned over rows
        assert overlap
    again = ExpertDataset(d, PANO, max_frames, max_episodes, codec=codec)
    live = again.episodes()
    assert f"e{k}" not in [r.episode_id for r in live]  # killed before its commit
    assert not set(dropped) & {r.n for r in live}
    assert live and all(_intact(again, r) for r in live)
    # the same index without the drop line: an overwritten episode comes back, damaged
    index = (d / "index.jsonl").read_text().splitlines()
    (d / "index.jsonl").write_text("".join(l + "\n" for l in index if '"drop"' not in l))
    unsafe = ExpertDataset(d, PANO, max_frames, max_episodes, codec=codec)
    back = [r for r in unsafe.episodes() if r.n in dropped]
    assert back and not all(_intact(unsafe, r) for r in back)


def test_an_episode_with_mismatched_arrays_is_refused_before_anything_is_written(tmp_path):
    d = _dataset(tmp_path)
    ds = ExpertDataset(d, PANO, MAX_FRAMES, MAX_EPISODES)
    before = (d / "index.jsonl").read_bytes()
    with pytest.raises(ValueError, match=r"5 frames with labels 4"):
        ds.append(np.zeros((5, *PANO), np.uint8), np.zeros(4), np.zeros(5), np.zeros((5, 3)),
                  np.zeros(PANO, np.uint8), scene_id="s", episode_id="bad", difficulty="easy",
                  goal=[0, 0, 0], round=0, learner="", stream=0, seq=9, success=True,
                  expert_share=1.0)
    assert (d / "index.jsonl").read_bytes() == before
    assert all(_intact(ds, r) for r in ds.episodes()) and len(ds) == 3
