"""ROS 2 ``.msg`` definitions of every message type tropha logs, as MCAP ``ros2msg`` schemas.

Each schema is the type's own definition followed by one block per nested type, in the layout
rosbag2 writes: a line of 80 ``=``, then ``MSG: pkg/Type``, then that type's definition. Field
order and types follow ROS 2 common_interfaces (Humble and later); CDR lays fields out in this
order, so it must match what ROS tools expect byte for byte. Comments are left out: they are not
part of the wire format.
"""

from __future__ import annotations

SEPARATOR = "=" * 80

# Nested types, each by its full name; the schemas below pull in what they use.
_DEFINITIONS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    ),
    "sensor_msgs/RegionOfInterest": (
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    ),
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
        "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
        "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\nint32 ADD=0\n"
        "int32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n"
        "std_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\n"
        "visualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
        "visualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n"
    ),
}

_MAIN: dict[str, tuple[str, tuple[str, ...]]] = {
    "sensor_msgs/msg/CompressedImage": (
        "std_msgs/Header header\nstring format\nuint8[] data\n",
        ("std_msgs/Header", "builtin_interfaces/Time"),
    ),
    "sensor_msgs/msg/Image": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
        "uint8 is_bigendian\nuint32 step\nuint8[] data\n",
        ("std_msgs/Header", "builtin_interfaces/Time"),
    ),
    "sensor_msgs/msg/CameraInfo": (
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
        "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
        "uint32 binning_y\nRegionOfInterest roi\n",
        ("std_msgs/Header", "builtin_interfaces/Time", "sensor_msgs/RegionOfInterest"),
    ),
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        (
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ),
    ),
    "tf2_msgs/msg/TFMessage": (
        "geometry_msgs/TransformStamped[] transforms\n",
        (
            "geometry_msgs/TransformStamped",
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Transform",
            "geometry_msgs/Vector3",
            "geometry_msgs/Quaternion",
        ),
    ),
    "geometry_msgs/msg/Twist": (
        "Vector3 linear\nVector3 angular\n",
        ("geometry_msgs/Vector3",),
    ),
    "geometry_msgs/msg/PoseStamped": (
        "std_msgs/Header header\nPose pose\n",
        (
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
        ),
    ),
    "sensor_msgs/msg/BatteryState": (
        # The constants are part of the published definition (linux power_supply.h values).
        "uint8 POWER_SUPPLY_STATUS_UNKNOWN = 0\n"
        "uint8 POWER_SUPPLY_STATUS_CHARGING = 1\n"
        "uint8 POWER_SUPPLY_STATUS_DISCHARGING = 2\n"
        "uint8 POWER_SUPPLY_STATUS_NOT_CHARGING = 3\n"
        "uint8 POWER_SUPPLY_STATUS_FULL = 4\n"
        "uint8 POWER_SUPPLY_HEALTH_UNKNOWN = 0\n"
        "uint8 POWER_SUPPLY_HEALTH_GOOD = 1\n"
        "uint8 POWER_SUPPLY_HEALTH_OVERHEAT = 2\n"
        "uint8 POWER_SUPPLY_HEALTH_DEAD = 3\n"
        "uint8 POWER_SUPPLY_HEALTH_OVERVOLTAGE = 4\n"
        "uint8 POWER_SUPPLY_HEALTH_UNSPEC_FAILURE = 5\n"
        "uint8 POWER_SUPPLY_HEALTH_COLD = 6\n"
        "uint8 POWER_SUPPLY_HEALTH_WATCHDOG_TIMER_EXPIRE = 7\n"
        "uint8 POWER_SUPPLY_HEALTH_SAFETY_TIMER_EXPIRE = 8\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_UNKNOWN = 0\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_NIMH = 1\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_LION = 2\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_LIPO = 3\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_LIFE = 4\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_NICD = 5\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_LIMN = 6\n"
        "uint8 POWER_SUPPLY_TECHNOLOGY_TERNARY = 7\n"
        "std_msgs/Header header\nfloat32 voltage\nfloat32 temperature\nfloat32 current\n"
        "float32 charge\nfloat32 capacity\nfloat32 design_capacity\nfloat32 percentage\n"
        "uint8 power_supply_status\nuint8 power_supply_health\nuint8 power_supply_technology\n"
        "bool present\nfloat32[] cell_voltage\nfloat32[] cell_temperature\nstring location\n"
        "string serial_number\n",
        ("std_msgs/Header", "builtin_interfaces/Time"),
    ),
    # A log line, as ROS 2 nodes publish them on /rosout (Foxglove's Log panel shows them)
    "rcl_interfaces/msg/Log": (
        "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n"
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n"
        "string function\nuint32 line\n",
        ("builtin_interfaces/Time",),
    ),
    # Markers (Humble and later: with texture and mesh_file), e.g. a planned move
    "visualization_msgs/msg/MarkerArray": (
        "visualization_msgs/Marker[] markers\n",
        (
            "visualization_msgs/Marker",
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/Vector3",
            "std_msgs/ColorRGBA",
            "builtin_interfaces/Duration",
            "sensor_msgs/CompressedImage",
            "visualization_msgs/UVCoordinate",
            "visualization_msgs/MeshFile",
        ),
    ),  # fmt: skip
    # tropha's own: one step of the docking procedure. Units as the CLI prints them (mm, deg),
    # velocities in SI as geometry_msgs/Twist; NaN where a value does not apply.
    "tropha_msgs/msg/DockEvent": (
        'string KIND_OBSERVATION = "observation"\n'
        'string KIND_ESTIMATE = "estimate"\n'
        'string KIND_DECISION = "decision"\n'
        'string KIND_COMMAND = "command"\n'
        'string KIND_RESULT = "result"\n'
        'string COMMAND_MOVE = "move"\n'
        'string COMMAND_VELOCITY = "velocity"\n'
        'string COMMAND_STOP = "stop"\n'
        'string COMMAND_CHARGE_ON = "charge_on"\n'
        'string COMMAND_CHARGE_OFF = "charge_off"\n'
        "std_msgs/Header header\n"
        "uint32 step\n"
        "string phase\n"
        "string kind\n"
        "string robot_type\n"
        "float64 viewpoint_deg\n"
        "float64 degree_of_belief\n"
        "bool accepted\n"
        "string command\n"
        "float64 rotate1_deg\n"
        "float64 straight_mm\n"
        "float64 rotate2_deg\n"
        "float64 linear_m_s\n"
        "float64 angular_rad_s\n"
        "string reason\n"
        "bool offset_valid\n"
        "float64 offset_x_mm\n"
        "float64 offset_y_mm\n"
        "float64 offset_theta_deg\n"
        "string failure_code\n"
        "string nav2_state\n"
        "string detail\n",
        ("std_msgs/Header", "builtin_interfaces/Time"),
    ),
    # tropha's own: one raw charger reading of a rig sweep, at the stage pose it was taken.
    "tropha_msgs/msg/ChargerSample": (
        "std_msgs/Header header\n"
        "uint32 point_index\n"
        "float64 lateral_mm\n"
        "float64 yaw_deg\n"
        "float64 gap_mm\n"
        "float64 current_a\n"
        "float64 voltage_v\n"
        "int32 status\n"
        "int32 counter\n"
        "int64 t_monotonic_ns\n",
        ("std_msgs/Header", "builtin_interfaces/Time"),
    ),
}


def schema_text(name: str) -> str:
    """The full ``ros2msg`` schema text of ``name`` (e.g. ``sensor_msgs/msg/Image``)."""
    main, nested = _MAIN[name]
    blocks = [main]
    for dependency in nested:
        blocks.append(f"{SEPARATOR}\nMSG: {dependency}\n{_DEFINITIONS[dependency]}")
    return "\n".join(blocks)


SCHEMAS: dict[str, str] = {name: schema_text(name) for name in _MAIN}
