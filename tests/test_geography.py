"""Positions on the wire (docs/geography.md): teams with origins, teams without, and mixes.

Sans-IO, on the hand-driven network of ``_harness``: each node is given its
own declared origin and places the vehicles and targets in its own plane.
"""

from __future__ import annotations

import msgspec
import pyproj
import pytest

from _harness import Net
from collabtask.geo import Frame, GeoPoint
from collabtask.protocol import (
    LocalProtocolError,
    NodeConfig,
    TaskAssigned,
    TaskRequest,
    WireGeo,
    decode,
)
from collabtask.protocol._wire import WireAxis, WireRequest, WireTask

GEOD = pyproj.Geod(ellps="WGS84")

TARGET = GeoPoint(46.02, 7.03, 650.0)
"""The target, as an operator gives it."""
VEHICLES = {
    # id: (WGS84 position, true bearing it flies)
    "doug2": (GeoPoint(45.995, 6.990, 1500.0), 45.0),
    "doug3": (GeoPoint(46.045, 6.995, 1500.0), 90.0),
    "doug4": (GeoPoint(46.025, 7.075, 1500.0), 270.0),
}


def _point(origin: GeoPoint, azimuth: float, km: float) -> GeoPoint:
    lon, lat, _ = GEOD.fwd(origin.lon, origin.lat, azimuth, km * 1000.0)
    return GeoPoint(float(lat), float(lon), origin.alt)


O1 = GeoPoint(46.0, 7.0, 500.0)
ORIGINS = {
    "doug2": O1,
    "doug3": _point(O1, 40.0, 30.0),  # 30 km north-east
    "doug4": _point(O1, 250.0, 45.0),  # 45 km west-south-west
    "op": _point(O1, 180.0, 20.0),  # the console, 20 km south
}


def _team(origins: dict[str, GeoPoint]) -> Net:
    net = Net(seed=3)
    for vid, (where, bearing) in VEHICLES.items():
        frame = Frame(origins[vid])
        x, y = frame.to_plane(where)
        net.vehicle(
            vid, x, y, frame.grid_heading(x, y, bearing), config=NodeConfig(origin=origins[vid])
        )
    net.console("op", NodeConfig(origin=origins["op"]))
    net.call("op", lambda n, now: n.inject(TaskRequest.at("three-phase", TARGET), now))
    net.run_until(150.0)
    return net


def _metres_apart(a: GeoPoint, b: GeoPoint) -> float:
    return float(GEOD.inv(a.lon, a.lat, b.lon, b.lat)[2])


def test_nodes_with_different_origins_agree_on_the_target_and_fly_it_once() -> None:
    net = _team(ORIGINS)
    assert sorted(net.executions().values()) == [1, 1, 1]
    assignments = [(nid, ev) for _, nid, ev in net.events if isinstance(ev, TaskAssigned)]
    assert len(assignments) == 3
    for nid, ev in assignments:
        # Where the domain type was built, in the assignee's own plane: the same target.
        here = Frame(ORIGINS[nid]).from_plane(*ev.task.location)
        assert _metres_apart(here, TARGET) < 1e-3
    records = {nid: node.known_groups() for nid, node in net.nodes.items()}
    for nid, recs in records.items():
        (rec,) = recs
        assert isinstance(rec.request.x, WireGeo)
        for task in rec.tasks:
            plane = net.nodes[nid].plane_position(task.x, task.y)
            assert _metres_apart(Frame(ORIGINS[nid]).from_plane(*plane), TARGET) < 1e-3
    # Kept in wire form: the request and tasks are the same bytes on every node,
    # and the operator's coordinates travel as given.
    forms = {
        nid: msgspec.msgpack.encode((recs[0].request, recs[0].tasks))
        for nid, recs in records.items()
    }
    assert len(set(forms.values())) == 1
    request = records["op"][0].request
    assert isinstance(request.x, WireGeo)
    assert (request.x.lat, request.x.lon, request.x.alt) == (TARGET.lat, TARGET.lon, TARGET.alt)


def test_the_plan_does_not_depend_on_who_declared_which_origin() -> None:
    def plan(net: Net) -> list[tuple[str, str, float, float]]:
        return sorted(
            (ev.task_id.rsplit("/", 1)[1], nid, ev.values["time"], ev.values["heading"])
            for _, nid, ev in net.events
            if isinstance(ev, TaskAssigned)
        )

    apart = plan(_team(ORIGINS))
    shared = plan(_team(dict.fromkeys(ORIGINS, O1)))
    assert [p[:3] for p in apart] == [p[:3] for p in shared]
    # Headings are the plane's; over 45 km the planes' norths differ by well under a degree.
    for a, s in zip(apart, shared, strict=True):
        assert abs((a[3] - s[3] + 180.0) % 360.0 - 180.0) < 1.0


@pytest.mark.parametrize(
    ("console_origin", "vehicle_origin"),
    [(O1, None), (None, O1)],
    ids=["geographic-console-metre-vehicle", "metre-console-geographic-vehicle"],
)
def test_a_position_in_the_other_form_is_counted_and_dropped(
    console_origin: GeoPoint | None, vehicle_origin: GeoPoint | None
) -> None:
    net = Net(seed=1)
    net.vehicle("v1", 0.0, 0.0, config=NodeConfig(origin=vehicle_origin))
    net.console("op", NodeConfig(origin=console_origin))
    request = (
        TaskRequest.at("verify", TARGET)
        if console_origin is not None
        else TaskRequest("verify", (500.0, 500.0))
    )
    net.call("op", lambda n, now: n.inject(request, now))
    net.run_until(20.0)
    assert net.nodes["v1"].stats["drop.frame_mismatch"] >= 1
    assert not net.executed
    assert net.counts()["ClaimLead"] == 0


def test_a_geographic_target_without_an_origin_is_refused_before_anything_is_sent() -> None:
    net = Net()
    net.console("op")
    with pytest.raises(LocalProtocolError, match="needs the team's origin"):
        net.nodes["op"].inject(TaskRequest.at("verify", TARGET), 0.0)
    assert not net.nodes["op"].messages_to_send()


def test_a_team_without_an_origin_sends_plane_metres_exactly_as_before() -> None:
    # The array a metre request always was -- the geography added no field and
    # changed no byte; the one field since is the retraction seal (docs/security.md).
    req = WireRequest("three-phase", 3180, 2790, {"priority": 2}, 0, "console", b"s" * 16)
    assert msgspec.msgpack.encode(req) == msgspec.msgpack.encode(
        ["three-phase", 3180, 2790, {"priority": 2}, 0, "console", b"s" * 16]
    )
    net = Net(seed=2)
    net.vehicle("v1", 0.0, 0.0)
    net.console("op")
    net.inject("op", "verify", (1200.0, 300.0))
    net.run_until(60.0)
    (rec,) = net.nodes["v1"].known_groups()
    assert (rec.request.x, rec.request.y) == (1200, 300)
    assert all((t.x, t.y) == (1200, 300) for t in rec.tasks)
    assert net.stat("drop.frame_mismatch") == 0


def test_wire_geo_off_the_globe_does_not_decode() -> None:
    from collabtask.protocol import Envelope, TaskOffer, WireError, encode

    bad = WireRequest("verify", WireGeo(45.0, 7.0), 0, {}, 0, "op")
    data = encode(Envelope(1, "op", 1, 0.0, TaskOffer("op#0001.1", bad)))
    assert decode(data).body.request.x == WireGeo(45.0, 7.0)
    hacked = data.replace(msgspec.msgpack.encode(45.0), msgspec.msgpack.encode(95.0))
    with pytest.raises(WireError, match=r"<= 90\.0"):
        decode(hacked)


def test_a_geographic_task_round_trips_through_the_codec() -> None:
    task = WireTask("verify", WireGeo(-33.9, 151.2, 40), 0, (WireAxis("time", 0, 5, 21, False),))
    assert msgspec.msgpack.decode(msgspec.msgpack.encode(task), type=WireTask) == task


def test_a_metre_team_never_converts_and_a_geographic_one_converts_each_position_once(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import pymap3d

    calls = {"to_plane": 0}
    real = Frame.to_plane

    def counted(self: Frame, point: GeoPoint) -> tuple[float, float]:
        calls["to_plane"] += 1
        return real(self, point)

    def refuse(*args: object, **kw: object) -> None:
        raise AssertionError("a local-metre team called pymap3d")

    with monkeypatch.context() as m:
        m.setattr(pymap3d, "geodetic2enu", refuse)
        m.setattr(pymap3d, "enu2geodetic", refuse)
        net = Net(seed=2)
        for i in range(3):
            net.vehicle(f"v{i}", 1000.0 * i, 0.0)
        net.console("op")
        net.inject("op", "three-phase", (1200.0, 300.0))
        net.run_until(120.0)
        assert sorted(net.executions().values()) == [1, 1, 1]

    monkeypatch.setattr(Frame, "to_plane", counted)
    net = Net(seed=2)
    for i in range(3):
        net.vehicle(f"v{i}", 1000.0 * i, 0.0, config=NodeConfig(origin=O1))
    net.console("op", NodeConfig(origin=O1))
    net.call("op", lambda n, now: n.inject(TaskRequest.at("three-phase", TARGET), now))
    net.run_until(120.0)
    assert sorted(net.executions().values()) == [1, 1, 1]
    received = sum(1 for s in net.sent if s.kind == "Status")
    # One target, four nodes: each converts it once (the operator once more, as it
    # sends it), however many status reports repeat it.
    assert received > 10
    assert 1 <= calls["to_plane"] <= 2 * len(net.nodes), calls
