"""The ROS 2 message types on the wire, as Cyclone DDS data types.

Each class is one ROS 2 message under its standard DDS type name
(``PKG::msg::dds_::NAME_``), with the fields of its ``.msg`` definition in
order, so that any ROS 2 node -- rclpy, rclcpp, ``ros2 topic echo`` --
reads and writes them:

* ``builtin_interfaces``, ``std_msgs``, ``geometry_msgs``, ``sensor_msgs``:
  the standard definitions (the subset the bridge uses);
* ``collabtask_msgs``: exactly the definitions shipped in
  ``ros2/collabtask_msgs/msg/`` (``tests/test_ros2_msgs.py`` parses those
  files and checks every class here against them, field by field);
* ``rmf_task_msgs``: the bidding and dispatch messages of Open-RMF's
  ``rmf_internal_msgs`` (``BidNotice``, ``BidProposal``, ``BidResponse``,
  ``DispatchCommand``, ``DispatchAck``), from their published definitions.

ROS ``string`` is an unbounded string, ``T[]`` an unbounded sequence,
``float64`` a double; constants of a ``.msg`` are not on the wire and live
here as class attributes of the same name.

This module does no I/O; importing it needs the ``cyclonedds`` package
(``pip install collabtask[ros2]``).
"""

# No ``from __future__ import annotations``: the DDS types read these annotations.

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int8, int32, uint8, uint16, uint32, uint64

if TYPE_CHECKING:  # a ROS T[] is a Python list (the DDS type's own annotation says no more)
    from builtins import list as sequence
else:
    from cyclonedds.idl.types import sequence

__all__ = [
    "Alert",
    "BidNotice",
    "BidProposal",
    "BidResponse",
    "CommandResult",
    "DispatchAck",
    "DispatchCommand",
    "Duration",
    "Header",
    "Mission",
    "NavSatFix",
    "NavSatStatus",
    "Part",
    "Point",
    "Pose",
    "PoseStamped",
    "Quaternion",
    "String",
    "TaskCommand",
    "TeamState",
    "Time",
    "Vehicle",
]


def _zeros9() -> list[float]:
    return [0.0] * 9


# ---- builtin_interfaces, std_msgs


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


# ---- geometry_msgs


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


# ---- sensor_msgs


@dataclass
class NavSatStatus(IdlStruct, typename="sensor_msgs::msg::dds_::NavSatStatus_"):
    STATUS_NO_FIX = -1
    STATUS_FIX = 0
    SERVICE_GPS = 1

    status: int8 = -1
    service: uint16 = 0


@dataclass
class NavSatFix(IdlStruct, typename="sensor_msgs::msg::dds_::NavSatFix_"):
    COVARIANCE_TYPE_UNKNOWN = 0

    header: Header = field(default_factory=Header)
    status: NavSatStatus = field(default_factory=NavSatStatus)
    latitude: float64 = 0.0
    longitude: float64 = 0.0
    altitude: float64 = 0.0
    position_covariance: array[float64, 9] = field(default_factory=_zeros9)  # type: ignore[type-arg, valid-type, assignment]
    position_covariance_type: uint8 = 0


# ---- collabtask_msgs (ros2/collabtask_msgs/msg/*.msg)


@dataclass
class Part(IdlStruct, typename="collabtask_msgs::msg::dds_::Part_"):
    id: str = ""
    name: str = ""
    kind: str = ""
    state: str = ""
    assignee: str = ""
    latitude: float64 = 0.0
    longitude: float64 = 0.0
    x: float64 = 0.0
    y: float64 = 0.0
    has_time: bool = False
    time: Time = field(default_factory=Time)
    bearing_deg: float64 = 0.0
    duration: float64 = 0.0
    failed: str = ""


@dataclass
class Mission(IdlStruct, typename="collabtask_msgs::msg::dds_::Mission_"):
    group: str = ""
    mission: str = ""
    template: str = ""
    state: str = ""
    lead: str = ""
    issuer: str = ""
    version: uint32 = 0
    latitude: float64 = 0.0
    longitude: float64 = 0.0
    x: float64 = 0.0
    y: float64 = 0.0
    injected_at: Time = field(default_factory=Time)
    finished: bool = False
    finished_at: Time = field(default_factory=Time)
    parts: sequence[Part] = field(default_factory=list)


@dataclass
class Alert(IdlStruct, typename="collabtask_msgs::msg::dds_::Alert_"):
    id: str = ""
    kind: str = ""
    severity: str = ""
    group: str = ""
    index: int32 = -1
    node: str = ""
    mission: str = ""
    detail: str = ""
    count: uint32 = 0
    last: Time = field(default_factory=Time)
    acked: bool = False


@dataclass
class Vehicle(IdlStruct, typename="collabtask_msgs::msg::dds_::Vehicle_"):
    id: str = ""
    kind: str = ""
    alive: bool = True
    modelled: bool = False
    task: str = ""
    fuel: float64 = 0.0
    fuel_capacity: float64 = 0.0


@dataclass
class TeamState(IdlStruct, typename="collabtask_msgs::msg::dds_::TeamState_"):
    header: Header = field(default_factory=Header)
    geographic: bool = False
    origin_latitude: float64 = 0.0
    origin_longitude: float64 = 0.0
    origin_altitude: float64 = 0.0
    vehicles: sequence[Vehicle] = field(default_factory=list)
    missions: sequence[Mission] = field(default_factory=list)
    alerts: sequence[Alert] = field(default_factory=list)
    refused: uint32 = 0
    refusal_reasons: sequence[str] = field(default_factory=list)
    refusal_counts: sequence[uint32] = field(default_factory=list)


@dataclass
class TaskCommand(IdlStruct, typename="collabtask_msgs::msg::dds_::TaskCommand_"):
    INJECT = 1
    RETRACT = 2
    MODIFY = 3

    action: uint8 = 0
    request_id: str = ""
    group: str = ""
    template: str = ""
    has_position: bool = False
    latitude: float64 = 0.0
    longitude: float64 = 0.0
    param_names: sequence[str] = field(default_factory=list)
    param_values: sequence[float64] = field(default_factory=list)


@dataclass
class CommandResult(IdlStruct, typename="collabtask_msgs::msg::dds_::CommandResult_"):
    request_id: str = ""
    success: bool = False
    group: str = ""
    error: str = ""


# ---- rmf_task_msgs (Open-RMF rmf_internal_msgs: bidding and dispatch)


@dataclass
class BidNotice(IdlStruct, typename="rmf_task_msgs::msg::dds_::BidNotice_"):
    request: str = ""
    """The task request, JSON (``{"category", "description", ...}``)."""
    task_id: str = ""
    time_window: Duration = field(default_factory=Duration)
    dry_run: bool = False


@dataclass
class BidProposal(IdlStruct, typename="rmf_task_msgs::msg::dds_::BidProposal_"):
    fleet_name: str = ""
    expected_robot_name: str = ""
    task_id: str = ""
    prev_cost: float64 = 0.0
    new_cost: float64 = 0.0
    finish_time: Time = field(default_factory=Time)


@dataclass
class BidResponse(IdlStruct, typename="rmf_task_msgs::msg::dds_::BidResponse_"):
    task_id: str = ""
    has_proposal: bool = False
    proposal: BidProposal = field(default_factory=BidProposal)
    errors: sequence[str] = field(default_factory=list)


@dataclass
class DispatchCommand(IdlStruct, typename="rmf_task_msgs::msg::dds_::DispatchCommand_"):
    TYPE_AWARD = 1
    TYPE_REMOVE = 2

    fleet_name: str = ""
    task_id: str = ""
    dispatch_id: uint64 = 0
    timestamp: Time = field(default_factory=Time)
    type: uint8 = 0


@dataclass
class DispatchAck(IdlStruct, typename="rmf_task_msgs::msg::dds_::DispatchAck_"):
    dispatch_id: uint64 = 0
    success: bool = False
    errors: sequence[str] = field(default_factory=list)
