"""ROS 2 message types as Cyclone DDS IDL structs, declared here from their .msg files
(common_interfaces, Humble to Jazzy) for the ROS 2 test peers: nothing of halo's."""

from dataclasses import dataclass

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int8, int32, sequence, uint8, uint16, uint32


def dds(package, name):
    return f"{package}::msg::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=dds("builtin_interfaces", "Time")):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename=dds("std_msgs", "Header")):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename=dds("geometry_msgs", "Point")):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename=dds("geometry_msgs", "Quaternion")):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename=dds("geometry_msgs", "Pose")):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename=dds("geometry_msgs", "PoseStamped")):
    header: Header
    pose: Pose


@dataclass
class Transform(IdlStruct, typename=dds("geometry_msgs", "Transform")):
    translation: Point
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename=dds("geometry_msgs", "TransformStamped")):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename=dds("tf2_msgs", "TFMessage")):
    transforms: sequence[TransformStamped]


@dataclass
class MapMetaData(IdlStruct, typename=dds("nav_msgs", "MapMetaData")):
    map_load_time: Time
    resolution: float32
    width: uint32
    height: uint32
    origin: Pose


@dataclass
class OccupancyGrid(IdlStruct, typename=dds("nav_msgs", "OccupancyGrid")):
    header: Header
    info: MapMetaData
    data: sequence[int8]


@dataclass
class Path(IdlStruct, typename=dds("nav_msgs", "Path")):
    header: Header
    poses: sequence[PoseStamped]


@dataclass
class ColorRGBA(IdlStruct, typename=dds("std_msgs", "ColorRGBA")):
    r: float32
    g: float32
    b: float32
    a: float32


@dataclass
class CompressedImage(IdlStruct, typename=dds("sensor_msgs", "CompressedImage")):
    header: Header
    format: str
    data: sequence[uint8]


@dataclass
class UVCoordinate(IdlStruct, typename=dds("visualization_msgs", "UVCoordinate")):
    u: float32
    v: float32


@dataclass
class MeshFile(IdlStruct, typename=dds("visualization_msgs", "MeshFile")):
    filename: str
    data: sequence[uint8]


@dataclass
class Marker(IdlStruct, typename=dds("visualization_msgs", "Marker")):
    header: Header
    ns: str
    id: int32
    type: int32
    action: int32
    pose: Pose
    scale: Point
    color: ColorRGBA
    lifetime: Time
    frame_locked: bool
    points: sequence[Point]
    colors: sequence[ColorRGBA]
    texture_resource: str
    texture: CompressedImage
    uv_coordinates: sequence[UVCoordinate]
    text: str
    mesh_resource: str
    mesh_file: MeshFile
    mesh_use_embedded_materials: bool


@dataclass
class MarkerArray(IdlStruct, typename=dds("visualization_msgs", "MarkerArray")):
    markers: sequence[Marker]


@dataclass
class String(IdlStruct, typename=dds("std_msgs", "String")):
    data: str


@dataclass
class Clock(IdlStruct, typename=dds("rosgraph_msgs", "Clock")):
    clock: Time


@dataclass
class Image(IdlStruct, typename=dds("sensor_msgs", "Image")):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class NavSatStatus(IdlStruct, typename=dds("sensor_msgs", "NavSatStatus")):
    status: int8
    service: uint16


@dataclass
class NavSatFix(IdlStruct, typename=dds("sensor_msgs", "NavSatFix")):
    header: Header
    status: NavSatStatus
    latitude: float64
    longitude: float64
    altitude: float64
    position_covariance: array[float64, 9]
    position_covariance_type: uint8
