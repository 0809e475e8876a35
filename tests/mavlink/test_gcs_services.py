"""The ground-station services' tick (`autopilot.gcs_services.GcsServices`): notices drained source
by source in order (a source with a `pending()` check only when it has something), streams and
parameter lists sent as the plain per-tick loops send them, with their shortcuts for a tick where
nothing is due; and on the whole vehicle, a notice queued before a tick goes out before that tick's
HEARTBEAT."""
import random

from autopilot import gcs_services
from autopilot.gcs_services import GcsServices
from autopilot.mavlink import params_protocol
from autopilot.mavlink.link import LinkMode
from autopilot.mavlink.streams import STREAMABLE
from autopilot.params.store import ParamStore
from px4.wire import Severity
from tests.autopilot.in_memory import InMemoryFlight
from tests.mavlink.fakes import FakeLink


class QueueSource:
    """A notice source with its own queue; counts the calls of the source itself."""

    def __init__(self, name: str) -> None:
        self.name, self.queue, self.calls = name, [], 0

    def drain(self):
        self.calls += 1
        out, self.queue = self.queue, []
        return out

    def pending(self) -> bool:
        return bool(self.queue)


def _gcs(links, frame_source=lambda: None) -> GcsServices:
    return GcsServices(links, ParamStore(None), 1, frame_source)


def test_notices_go_out_source_by_source_in_order_and_an_empty_checked_source_is_not_called():
    links = [FakeLink("gcs"), FakeLink("offboard", LinkMode.ONBOARD)]
    gcs = _gcs(links)
    heard = []
    gcs.on_statustext(lambda severity, text: heard.append(text))
    a, b, c = QueueSource("a"), QueueSource("b"), QueueSource("c")
    gcs.add_notice_source(a.drain, a.pending)
    gcs.add_notice_source(b.drain)  # no check: called on every flush
    gcs.add_notice_source(c.drain, c.pending)
    rng = random.Random(4)
    expected, flushes, a_had = [], 0, 0
    for i in range(2000):
        for source in rng.sample([a, b, c], rng.randrange(0, 4)):
            if rng.random() < 0.3:
                source.queue.append((Severity.INFO, f"{source.name}{i}"))
        if rng.random() < 0.5 or i == 1999:
            expected += [text for s in (a, b, c) for _, text in s.queue]
            a_had += bool(a.queue)
            gcs.flush_notices()
            flushes += 1
            assert not (a.queue or b.queue or c.queue)
    assert heard == expected and len(expected) > 500
    for link in links:
        assert [m.text for m in link.sent] == expected and {m.get_type() for m in link.sent} == {"STATUSTEXT"}
    assert b.calls == flushes and a.calls == a_had < flushes * 0.8  # a checked one only when it had something


def test_a_notice_queued_before_a_tick_goes_out_before_the_streams_of_that_tick(monkeypatch):
    builders = {name: (lambda frame, name=name: [name]) for name in STREAMABLE}  # each stream: its name
    monkeypatch.setattr(gcs_services.telemetry, "BUILDERS", builders)
    link = FakeLink("gcs")
    gcs = _gcs([link], frame_source=lambda: "frame")
    source = QueueSource("commander")
    gcs.add_notice_source(source.drain, source.pending)
    for now_us in range(0, 3_000_000, 4000):
        if now_us % 1_000_000 == 0:
            source.queue.append((Severity.INFO, f"at {now_us}"))
        n = len(link.sent)
        gcs.flush_notices()  # the service tick's order: notices, then streams
        gcs.send_streams(now_us)
        out = link.sent[n:]
        if now_us % 1_000_000 == 0:  # a HEARTBEAT is due at every whole second
            assert out[0].get_type() == "STATUSTEXT" and out[0].text == f"at {now_us}" and "HEARTBEAT" in out[1:]
        else:
            assert all(isinstance(m, str) for m in out)  # streams only


def _plain_send_streams(gcs: GcsServices, now_us: int, frame_source):
    """`send_streams` without its shortcut: every link's scheduler asked every tick."""
    frame = None
    for link in gcs.links:
        due = gcs.streams_for(link).due(now_us)
        if due:
            frame = frame if frame is not None else frame_source()
            for name in due:
                link.send(name)
    return frame


def test_streams_go_out_as_the_plain_loop_sends_them_through_interval_changes_and_gaps(monkeypatch):
    builders = {name: (lambda frame, name=name: [name]) for name in STREAMABLE}  # each stream: its name
    monkeypatch.setattr(gcs_services.telemetry, "BUILDERS", builders)
    modes = (LinkMode.NORMAL, LinkMode.ONBOARD)
    fast_links, plain_links = [FakeLink("a", m) for m in modes], [FakeLink("a", m) for m in modes]
    fast, plain = _gcs(fast_links, lambda: "frame"), _gcs(plain_links, lambda: "frame")
    rng = random.Random(7)
    t, frames = 0, 0
    for _ in range(20000):
        t += rng.choice([1000, 4000, 4000, 4000, 250_000])
        if rng.random() < 0.003:
            i = rng.randrange(2)
            msg_id, interval = rng.choice(list(STREAMABLE.values())), rng.choice([-1, 0, 5000, 300_000])
            assert (fast.streams_for(fast_links[i]).set_interval(msg_id, interval)
                    == plain.streams_for(plain_links[i]).set_interval(msg_id, interval))
        got = fast.send_streams(t)
        assert got == _plain_send_streams(plain, t, lambda: "frame")
        frames += got is not None
    assert [link.sent for link in fast_links] == [link.sent for link in plain_links]
    assert 1000 < frames < 20000


def _plain_send_param_lists(queues: dict, params, budget: int = gcs_services.PARAM_BUDGET_PER_TICK) -> None:
    for link, queue in queues.items():
        while queue and budget > 0:
            link.send(params_protocol.param_value_message(params, queue.pop(0)))
            budget -= 1


def test_parameter_lists_go_out_as_the_plain_loop_sends_them():
    links = [FakeLink("a"), FakeLink("b"), FakeLink("c")]
    plain_links = [FakeLink("a"), FakeLink("b"), FakeLink("c")]
    gcs = _gcs(links)
    params = ParamStore(None)
    plain_queues: dict = {}
    rng = random.Random(2)
    for _ in range(3000):
        if rng.random() < 0.01:
            i = rng.randrange(3)
            gcs.queue_param_list(links[i])
            plain_queues[plain_links[i]] = list(range(len(params.specs)))
        gcs.send_param_lists()
        _plain_send_param_lists(plain_queues, params)
    for link, plain_link in zip(links, plain_links):
        assert [m.param_index for m in link.sent] == [m.param_index for m in plain_link.sent]
    assert sum(len(link.sent) for link in links) > 5 * len(params.specs)


def test_on_the_vehicle_a_commander_notice_precedes_the_heartbeat_of_its_tick():
    """A notice the commander queues between the GCS poll and the service tick (as a failsafe in
    the tick's observation would) goes out in that tick, before its streams."""
    flight = InMemoryFlight()
    flight.step(300)
    v = flight.vehicle
    poll_gcs = v.poll_gcs

    def poll_gcs_then_notice(*args, **kw):
        poll_gcs(*args, **kw)
        v.commander._notify(Severity.NOTICE, f"tick {flight.wall_us}")  # white box: a notice for this tick

    v.poll_gcs = poll_gcs_then_notice
    heartbeats = 0
    for _ in range(600):
        seen = len(flight.received)
        flight.step()
        kinds = [(m.get_type(), getattr(m, "text", None)) for m in flight.received[seen:]]
        notice = ("STATUSTEXT", f"tick {flight.wall_us}")
        assert notice in kinds
        if ("HEARTBEAT", None) in kinds:
            heartbeats += 1
            assert kinds.index(notice) < kinds.index(("HEARTBEAT", None))
    assert heartbeats >= 2
