"""The benches check that what they measure happened (issue 24, item 6): the replay bench's node "with recording"
must have written a bag (a bag directory, its metadata.yaml, more than zero messages), or the bench fails."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / 'bench'


@pytest.fixture(scope='module')
def replay_bench():
    sys.path.insert(0, str(BENCH))
    try:
        import replay_bench
        yield replay_bench
    finally:
        sys.path.remove(str(BENCH))


def _bag(log_dir: Path, seconds: float = 2.0) -> Path:
    """A bag as the recording node writes it: the recorder's policy fed 100 Hz inputs and outputs."""
    from bearing_ros.recording import cdr, topics as T
    from bearing_ros.recording.recorder import Recorder
    now = [1_797_000_000_000_000_000]
    rec = Recorder({'log_dir': str(log_dir)}, clock_ns=lambda: now[0])
    rec.start()
    speed = rec.add_topic('/bench_rec/rotor/speed', T.FLOAT64)
    out = rec.add_topic('/bench_rec/bearing/race_speed', T.FLOAT64)
    for k in range(int(seconds * 100)):
        now[0] += 10_000_000
        rec.record(speed, cdr.float64(3000.0), now[0], now[0])
        rec.record(out, cdr.float64(float(k)))
    rec.close()
    return rec.bag_dir


def test_the_replay_bench_fails_without_the_recording_nodes_bag(replay_bench, tmp_path):
    check = replay_bench.recorded_bag
    with pytest.raises(replay_bench.BenchError, match='wrote 0 bag directories'):
        check(tmp_path)
    (tmp_path / 'bearing_20261221-120000.mcap').write_bytes(b'')        # the layout the bench used to look for
    with pytest.raises(replay_bench.BenchError, match='wrote 0 bag directories'):
        check(tmp_path)
    killed = tmp_path / 'bearing_20261221-120001'
    killed.mkdir()
    with pytest.raises(replay_bench.BenchError, match='has no metadata.yaml'):
        check(tmp_path)
    killed.rmdir()
    empty = _bag(tmp_path / 'empty', seconds=0.0)
    with pytest.raises(replay_bench.BenchError, match='counts 0 messages'):
        check(empty.parent)


def test_the_replay_bench_reports_the_bag_it_found(replay_bench, tmp_path):
    bag = _bag(tmp_path / 'runs')
    found = replay_bench.recorded_bag(bag.parent)
    assert found == {'recording_bag': bag.name, 'recording_parts': 1,
                     'recording_bytes': (bag / f'{bag.name}_0.mcap').stat().st_size, 'recording_messages': 400,
                     'recording_complete': True}
