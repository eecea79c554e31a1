"""The bridge's wire types are the shipped ``.msg`` definitions, and RMF's and ROS's published ones.

``ros2/collabtask_msgs/msg/*.msg`` is what a ROS user builds with colcon; the
Cyclone DDS classes in ``collabtask.ros2._types`` are what the bridge writes.
Each ``.msg`` is parsed here (ROS 2's message syntax: ``TYPE NAME [DEFAULT]``,
``TYPE NAME=VALUE`` constants, ``#`` comments) and compared field by field,
type by type, in order.  The standard and RMF types are compared with their
published definitions, written out below; every class must carry its DDS
type name ``PKG::msg::dds_::NAME_``.  The pure command and RMF readers are
checked here too.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("cyclonedds", reason="the ros2 extra (cyclonedds) is not installed")

from collabtask.ros2 import _types as T
from collabtask.ros2._commands import Refusal, from_json, from_task_command

MSG_DIR = Path(__file__).resolve().parents[1] / "ros2" / "collabtask_msgs" / "msg"

PUBLISHED: dict[str, str] = {
    # rmf_task_msgs (open-rmf/rmf_internal_msgs), the bidding and dispatch messages.
    "rmf_task_msgs/BidNotice": "string request\nstring task_id\n"
    "builtin_interfaces/Duration time_window\nbool dry_run false",
    "rmf_task_msgs/BidProposal": "string fleet_name\nstring expected_robot_name\n"
    "string task_id\nfloat64 prev_cost\nfloat64 new_cost\nbuiltin_interfaces/Time finish_time",
    "rmf_task_msgs/BidResponse": "string task_id\nbool has_proposal\nBidProposal proposal\n"
    "string[] errors",
    "rmf_task_msgs/DispatchCommand": "string fleet_name\nstring task_id\nuint64 dispatch_id\n"
    "builtin_interfaces/Time timestamp\nuint8 type\nuint8 TYPE_AWARD=1\nuint8 TYPE_REMOVE=2",
    "rmf_task_msgs/DispatchAck": "uint64 dispatch_id\nbool success\nstring[] errors",
    # The standard types the bridge uses.
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/String": "string data",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose",
    "sensor_msgs/NavSatStatus": "int8 STATUS_NO_FIX=-1\nint8 STATUS_FIX=0\nint8 status\n"
    "uint16 SERVICE_GPS=1\nuint16 service",
    "sensor_msgs/NavSatFix": "uint8 COVARIANCE_TYPE_UNKNOWN=0\nstd_msgs/Header header\n"
    "NavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\n"
    "float64[9] position_covariance\nuint8 position_covariance_type",
}


def parse_msg(text: str) -> tuple[list[tuple[str, str]], dict[str, str]]:
    """(fields as (type, name), constants name -> value) of a ``.msg`` text."""
    fields: list[tuple[str, str]] = []
    constants: dict[str, str] = {}
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        kind, rest = line.split(None, 1)
        if "=" in rest:
            name, value = (p.strip() for p in rest.split("=", 1))
            constants[name] = value
        else:
            fields.append((kind, rest.split()[0]))
    return fields, constants


def _ros_type(hint: Any, pkg: str) -> str:
    """The ROS type of a DDS class's field annotation (``pkg`` qualifies same-package types)."""
    if hint is str:
        return "string"
    if hint is bool:
        return "bool"
    if hasattr(hint, "__idl_typename__"):
        name = hint.__idl_typename__
        p, _, _, n = name.split("::")
        return n.rstrip("_") if p == pkg else f"{p}/{n.rstrip('_')}"
    meta = typing.get_args(hint)
    if len(meta) == 2 and isinstance(meta[1], str):
        return meta[1]  # Annotated[int, 'uint32'] and the like
    if len(meta) == 2:
        wire = meta[1]
        inner = _ros_type(wire.subtype, pkg)
        length = getattr(wire, "length", None)
        return f"{inner}[{length}]" if length is not None else f"{inner}[]"
    raise AssertionError(f"unexpected annotation {hint!r}")


def _check(cls: type, pkg: str, name: str, text: str) -> None:
    assert cls.__idl_typename__ == f"{pkg}::msg::dds_::{name}_"  # type: ignore[attr-defined]
    fields, constants = parse_msg(text)
    hints = typing.get_type_hints(cls, include_extras=True)
    ours = [(_ros_type(hints[f.name], pkg), f.name) for f in dataclasses.fields(cls)]
    # A field typed with its package's own name ("std_msgs/Header" inside std_msgs) is the same.
    theirs = [(k.split("/", 1)[1] if k.startswith(f"{pkg}/") else k, n) for k, n in fields]
    assert ours == theirs, f"{pkg}/{name}: {ours} != {theirs}"
    for cname, value in constants.items():
        assert getattr(cls, cname) == int(value), (name, cname)


@pytest.mark.parametrize("path", sorted(MSG_DIR.glob("*.msg")), ids=lambda p: p.stem)
def test_wire_type_is_the_shipped_msg_definition(path: Path) -> None:
    _check(getattr(T, path.stem), "collabtask_msgs", path.stem, path.read_text())


def test_every_collabtask_msgs_type_is_shipped_and_built() -> None:
    shipped = {p.stem for p in MSG_DIR.glob("*.msg")}
    ours = {n for n in T.__all__ if getattr(T, n).__idl_typename__.startswith("collabtask_msgs::")}
    assert shipped == ours
    cmake = (MSG_DIR.parent / "CMakeLists.txt").read_text()
    assert all(f'"msg/{n}.msg"' in cmake for n in shipped)


@pytest.mark.parametrize("key", sorted(PUBLISHED))
def test_standard_and_rmf_types_match_their_published_definitions(key: str) -> None:
    pkg, name = key.split("/")
    _check(getattr(T, name), pkg, name, PUBLISHED[key])


def test_json_commands_are_read_or_refused_by_reason() -> None:
    cmd = from_json('{"template": "survey", "lat": 45.5, "lon": 7.2, "request_id": "a"}')
    assert cmd.action == "inject" and cmd.request_id == "a" and cmd.body["lat"] == 45.5
    assert from_json('{"action": "retract", "group": "g#1"}').body == {"group": "g#1"}
    for text, reason in (
        ("{", "json"),
        ("[1, 2]", "json"),
        ('{"action": "launch"}', "action"),
        ("x" * 70_000, "json"),
    ):
        with pytest.raises(Refusal) as exc:
            from_json(text)
        assert exc.value.reason == reason, text


def test_task_commands_are_read_or_refused_by_reason() -> None:
    msg = T.TaskCommand(
        action=1,
        template="survey",
        has_position=True,
        latitude=45.5,
        longitude=7.2,
        param_names=["deadline"],
        param_values=[30.0],
    )
    cmd = from_task_command(msg)
    assert cmd.body == {"template": "survey", "lat": 45.5, "lon": 7.2, "params": {"deadline": 30.0}}
    assert from_task_command(T.TaskCommand(action=2, group="g#1")).body == {"group": "g#1"}
    modify = from_task_command(T.TaskCommand(action=3, group="g#1", template=""))
    assert modify.body == {"group": "g#1"}  # keeps template, target and parameters
    for bad, reason in (
        (T.TaskCommand(action=9), "action"),
        (T.TaskCommand(action=1, template="survey"), "position"),
        (T.TaskCommand(action=1, has_position=True, latitude=math.nan), "position"),
        (T.TaskCommand(action=1, has_position=True, param_names=["a"], param_values=[]), "params"),
    ):
        with pytest.raises(Refusal) as exc:
            from_task_command(bad)
        assert exc.value.reason == reason, bad


def test_rmf_requests_map_to_templates_and_places_or_are_refused() -> None:
    from collabtask.geo import GeoPoint
    from collabtask.ros2._rmf import DEFAULT_CATEGORIES, mission_from_request
    from collabtask.tasks import TaskLibrary

    lib = TaskLibrary.default()
    places = {"dock": GeoPoint(45.5, 7.3)}

    def read(req: dict[str, Any], now: float = 1000.0) -> dict[str, Any]:
        return mission_from_request(
            req, library=lib, categories=DEFAULT_CATEGORIES, places=places, now_unix=now
        )

    body = read({"category": "patrol", "description": {"places": ["dock"], "rounds": 1}})
    assert body == {"template": "survey", "lat": 45.5, "lon": 7.3, "params": {}}
    body = read(
        {
            "category": "three-phase",
            "description": {"place": "geo:45.6,7.1", "params": {"deadline": 90}},
            "unix_millis_earliest_start_time": 1_030_000,
        }
    )
    assert body == {
        "template": "three-phase",
        "lat": 45.6,
        "lon": 7.1,
        "params": {"deadline": 90, "not_before": 30.0},
    }
    for req, reason in (
        ({"category": "clean", "description": {"zone": "z"}}, "template"),
        ({"category": "patrol", "description": {"places": ["a", "b"]}}, "rmf"),
        ({"category": "patrol", "description": {"place": "geo:95,7"}}, "rmf"),
        ({"category": "patrol", "description": {"place": {"lat": "x", "lon": 1}}}, "rmf"),
        ({"description": {}}, "rmf"),
    ):
        with pytest.raises(Refusal) as exc:
            read(req)
        assert exc.value.reason == reason, req


def test_dry_run_prices_with_the_vehicles_own_cost_functions() -> None:
    from collabtask.assign import Bid, Problem, solve
    from collabtask.protocol import VehicleSeen
    from collabtask.ros2._rmf import dry_run
    from collabtask.tasks import GridSpec, TaskLibrary
    from collabtask.vehicles import VehicleBidder, VehicleState, vehicle_kind

    lib, grid = TaskLibrary.default(), GridSpec(time_horizon=60.0, time_step=1.0)
    near = VehicleSeen("near", "ucav", 100.0, 0.0, 180.0, 0.0, None, None, 0, 0.0)
    far = VehicleSeen("far", "ucav", 900.0, 0.0, 180.0, 0.0, None, None, 0, 0.0)
    got = dry_run(
        library=lib,
        template="survey",
        location=(0.0, 0.0),
        params={},
        now=0.0,
        grid=grid,
        vehicles=[far, near],
    )
    assert got.vehicles == ("near",)
    # The same as pricing by hand: the kind's bidder, the team's assigner.
    dec = lib.decompose("survey", (0.0, 0.0), now=0.0, grid=grid)
    bids = []
    for v in (far, near):
        kind = vehicle_kind(v.kind)
        state = VehicleState.full(kind, v.x, v.y, v.heading)
        cf = VehicleBidder(kind, lambda s=state: s).cost(dec.tasks[0], now=0.0, commitments=())
        assert cf is not None
        bids.append(Bid(v.vehicle, 0, cf))
    sol = solve(Problem(1, tuple(bids), dec.constraints))
    assert got.cost == pytest.approx(sol.total_cost)
    assert got.finish == pytest.approx(sol.assignments[0].values["time"] + dec.tasks[0].duration)
    with pytest.raises(Refusal, match="no vehicle has reported telemetry"):
        dry_run(
            library=lib, template="survey", location=(0.0, 0.0), params={}, now=0.0,
            grid=grid, vehicles=[],
        )  # fmt: skip
    with pytest.raises(Refusal, match="the team cannot do it"):  # a ucav carries no retardant
        dry_run(
            library=lib, template="wildfire-hotspot", location=(0.0, 0.0), params={}, now=0.0,
            grid=grid, vehicles=[near, far],
        )  # fmt: skip


@pytest.mark.parametrize("path", sorted(MSG_DIR.glob("*.msg")), ids=lambda p: p.stem)
def test_ros2s_own_parser_reads_the_shipped_msg_as_this_test_does(path: Path) -> None:
    # rosidl_adapter comes with the rclpy wheels of the test extra: ROS 2's own .msg parser
    # (what colcon runs), which also enforces ROS's naming rules.
    parser = pytest.importorskip("rosidl_adapter.parser", reason="rosidl_adapter not installed")
    spec = parser.parse_message_file("collabtask_msgs", str(path))

    def unqualified(t: str) -> str:  # "collabtask_msgs/Part[]" and "Part[]" are one type here
        return t.rsplit("/", 1)[-1]

    ours, constants = parse_msg(path.read_text())
    assert [(unqualified(str(f.type)), f.name) for f in spec.fields] == [
        (unqualified(t), n) for t, n in ours
    ]
    assert {c.name: str(c.value) for c in spec.constants} == constants
