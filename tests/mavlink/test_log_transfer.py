"""The log download handler with a fake log store and real pymavlink messages: every answer is
packed and parsed by pymavlink as a ground station would see it."""
import io
import random
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.log_transfer import (DATA_FRAME_BYTES, ENTRY_FRAME_BYTES, LogDirectory, LogService,
                                            LogTransfer, Refusal)
from autopilot.ulog.files import LogFile, list_logs


class FakeStore:
    """In-memory logs: the LogStore protocol and nothing else."""

    def __init__(self, blobs: list[bytes]):
        self.blobs = list(blobs)
        self.opened = 0

    def entries(self):
        return [LogFile(Path(f"/logs/{i}.ulg"), len(b), 1_700_000_000 + i) for i, b in enumerate(self.blobs)]

    def open(self, entry):
        self.opened += 1
        return io.BytesIO(self.blobs[int(entry.path.stem)])

    def erase_all(self):
        self.blobs = []


class Gcs:
    """The wire: the vehicle's MAVLink 2 encoder and a ground station's parser."""

    def __init__(self):
        self.enc = mavlink.MAVLink(None, 1, 1)
        self.dec = mavlink.MAVLink(None, 255, 190)
        self.got = []

    def send(self, msg):
        frame = msg.pack(self.enc)
        assert len(frame) <= {"LOG_ENTRY": ENTRY_FRAME_BYTES, "LOG_DATA": DATA_FRAME_BYTES}[msg.get_type()]
        self.got += self.dec.parse_buffer(frame) or []

    def take(self):
        out, self.got = self.got, []
        return out


def _req_list(start=0, end=0xFFFF):
    return mavlink.MAVLink_log_request_list_message(1, 1, start, end)


def _req_data(log_id, ofs=0, count=0xFFFFFFFF):
    return mavlink.MAVLink_log_request_data_message(1, 1, log_id, ofs, count)


def _run(transfer, gcs, budget=10 * DATA_FRAME_BYTES, ticks=10_000):
    for _ in range(ticks):
        used = transfer.service(budget, gcs.send)
        assert used <= budget
        if not transfer.busy:
            return gcs.take()
    raise AssertionError("transfer did not finish")


def _download(transfer, gcs, log_id, ofs=0, count=0xFFFFFFFF, budget=10 * DATA_FRAME_BYTES):
    transfer.handle(_req_data(log_id, ofs, count))
    msgs = _run(transfer, gcs, budget)
    assert all(m.get_type() == "LOG_DATA" and m.id == log_id for m in msgs)
    return msgs


def test_no_logs_is_one_entry_with_id_0_and_num_logs_0():
    t, gcs = LogTransfer(FakeStore([])), Gcs()
    assert t.handle(_req_list())
    [e] = _run(t, gcs)
    assert (e.get_type(), e.id, e.num_logs, e.last_log_num, e.size, e.time_utc) == ("LOG_ENTRY", 0, 0, 0, 0, 0)


def test_the_listing_gives_every_log_with_0_based_ids_within_the_budget():
    store = FakeStore([b"a" * 10, b"b" * 2000, b"c" * 7])
    t, gcs = LogTransfer(store), Gcs()
    t.handle(_req_list())
    got = []
    while t.busy:
        t.service(ENTRY_FRAME_BYTES, gcs.send)  # one entry per tick
        got.append(gcs.take())
    assert [len(g) for g in got] == [1, 1, 1]
    entries = [g[0] for g in got]
    assert [(e.id, e.num_logs, e.last_log_num, e.size, e.time_utc) for e in entries] == [
        (0, 3, 2, 10, 1_700_000_000), (1, 3, 2, 2000, 1_700_000_001), (2, 3, 2, 7, 1_700_000_002)]
    t.handle(_req_list(1, 1))
    assert [e.id for e in _run(t, gcs)] == [1]
    t.handle(_req_list(5, 0xFFFF))  # past the last: the last one, as PX4 clamps
    assert [e.id for e in _run(t, gcs)] == [2]


@pytest.mark.parametrize("size", [1, 89, 90, 91, 180, 181, 4099])
def test_a_download_is_byte_identical_with_90_byte_chunks_and_a_last_partial_one(size):
    blob = random.Random(size).randbytes(size)
    store = FakeStore([b"x" * 5, blob])
    t, gcs = LogTransfer(store), Gcs()
    t.handle(_req_list())
    _run(t, gcs)
    msgs = _download(t, gcs, 1)
    assert [m.ofs for m in msgs] == list(range(0, size, 90))
    assert all(m.count == 90 for m in msgs[:-1]) and msgs[-1].count == (size % 90 or 90)
    assert b"".join(bytes(m.data[:m.count]) for m in msgs) == blob


def test_chunked_requests_as_mavsdk_and_mavproxy_make_them():
    blob = random.Random(1).randbytes(10_000)
    t, gcs = LogTransfer(FakeStore([blob])), Gcs()
    t.handle(_req_list())
    _run(t, gcs)
    got = bytearray(len(blob))
    for ofs in range(0, len(blob), 1024):  # fixed-size chunks, the last one short
        for m in _download(t, gcs, 0, ofs, 1024):
            assert ofs <= m.ofs < ofs + 1024 and m.ofs + m.count <= min(ofs + 1024, len(blob))
            got[m.ofs:m.ofs + m.count] = bytes(m.data[:m.count])
    assert bytes(got) == blob
    assert t.store.opened == 1  # the file stays open between chunk requests
    [m] = _download(t, gcs, 0, 270, 90)  # a re-request of one missing bin
    assert (m.ofs, m.count, bytes(m.data)) == (270, 90, blob[270:360])


def test_a_request_at_or_past_the_end_gets_one_empty_log_data():
    t, gcs = LogTransfer(FakeStore([b"z" * 180])), Gcs()
    t.handle(_req_list())
    _run(t, gcs)
    for ofs in (180, 5000):
        [m] = _download(t, gcs, 0, ofs)
        assert (m.ofs, m.count) == (ofs, 0)
    [m] = _download(t, gcs, 0, 0, 0)  # nothing asked for: the same answer
    assert m.count == 0


def test_the_budget_bounds_every_tick_of_a_download():
    blob = bytes(range(256)) * 40
    t, gcs = LogTransfer(FakeStore([blob])), Gcs()
    t.handle(_req_data(0))  # without a listing first: the listing is taken then
    ticks = 0
    while t.busy:
        assert t.service(3 * DATA_FRAME_BYTES + 50, gcs.send) <= 3 * DATA_FRAME_BYTES + 50
        assert len(gcs.got) <= 3
        ticks += 1
        gcs.take()
    assert ticks == -(-len(blob) // 270)
    assert t.service(10, gcs.send) == 0  # a budget smaller than one frame sends nothing


def test_unknown_ids_are_refused_and_end_stops_a_transfer():
    t, gcs = LogTransfer(FakeStore([b"q" * 1000])), Gcs()
    t.handle(_req_list())
    _run(t, gcs)
    t.handle(_req_data(3))
    assert not t.busy and t.refused[Refusal.UNKNOWN_ID] == 1
    t.handle(_req_data(0))
    t.service(2 * DATA_FRAME_BYTES, gcs.send)
    t.handle(mavlink.MAVLink_log_request_end_message(1, 1))
    assert not t.busy and t.service(10_000, gcs.send) == 0 and len(gcs.take()) == 2
    assert not t.handle(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))


def test_erase_deletes_the_logs():
    store = FakeStore([b"1", b"2"])
    t, gcs = LogTransfer(store), Gcs()
    t.handle(mavlink.MAVLink_log_erase_message(1, 1))
    assert store.blobs == []
    t.handle(_req_list())
    [e] = _run(t, gcs)
    assert e.num_logs == 0


def test_the_log_directory_store_lists_reads_and_erases_real_files_keeping_the_active_one(tmp_path):
    for rel, data in (("2024-01-01/10_00_00.ulg", b"A" * 100), ("2024-01-02/09_00_00.ulg", b"B" * 95),
                      ("2024-01-02/notes.txt", b"n")):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(data)
    active = tmp_path / "2024-01-02/09_00_00.ulg"
    store = LogDirectory(tmp_path, active=lambda: active)
    t, gcs = LogTransfer(store), Gcs()
    t.handle(_req_list())
    assert [(e.id, e.size) for e in _run(t, gcs)] == [(0, 100), (1, 95)]
    msgs = _download(t, gcs, 1)
    assert b"".join(bytes(m.data[:m.count]) for m in msgs) == b"B" * 95
    t.handle(mavlink.MAVLink_log_erase_message(1, 1))
    assert [p.path for p in list_logs(tmp_path)] == [active]
    assert not (tmp_path / "2024-01-01").exists()


class FakeLink:
    def __init__(self):
        self.gcs = Gcs()

    def send(self, msg):
        self.gcs.send(msg)


def test_the_service_answers_each_link_on_its_own_within_one_budget():
    svc = LogService(FakeStore([b"k" * 900]), budget_bytes=4 * DATA_FRAME_BYTES)
    a, b = FakeLink(), FakeLink()
    svc.handle(a, _req_list())
    svc.handle(b, _req_data(0))
    assert svc.service() <= 4 * DATA_FRAME_BYTES
    for _ in range(20):
        svc.service()
    assert [m.get_type() for m in a.gcs.take()] == ["LOG_ENTRY"]
    data = b.gcs.take()
    assert b"".join(bytes(m.data[:m.count]) for m in data) == b"k" * 900
