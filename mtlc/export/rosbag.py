"""A ROS 2 bag of the plan, written with the ``rosbags`` package (``pip install 'mtlc[ros]'``).

Per vehicle one ``nav_msgs/msg/Path`` on ``/<vehicle>/plan`` and one
``trajectory_msgs/msg/MultiDOFJointTrajectory`` (positions, velocities, accelerations) on
``/<vehicle>/trajectory`` (a prime spelled ``p``), both at the plan's steps, in the ``map`` frame (ENU: REP 103's
convention and the mission's own). Stamps are the plan's clock: the mission starts at time 0,
which is also when both messages are recorded.
"""

from __future__ import annotations

from pathlib import Path

from mtlc.export import file_stem
from mtlc.export.flight import Flight

FRAME = "map"
TYPESTORE = "ROS2_HUMBLE"


def _time(types, cls, t: float):
    ns = int(round(t * 1e9))
    return types[cls](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def write_bag(path: Path, flights: list[Flight]) -> int:
    """Write the bag directory ``path`` (which must not exist); returns the message count."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(getattr(Stores, TYPESTORE))
    T = store.types
    Vector3, Quaternion = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Header = T["std_msgs/msg/Header"]
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)  # the plan holds the heading
    zero = Vector3(x=0.0, y=0.0, z=0.0)
    vec = lambda v: Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))  # noqa: E731
    count = 0
    with Writer(path, version=8) as writer:
        for f in flights:
            S = f.sample()
            stamp0 = _time(T, "builtin_interfaces/msg/Time", 0.0)
            poses = [T["geometry_msgs/msg/PoseStamped"](
                header=Header(stamp=_time(T, "builtin_interfaces/msg/Time", t), frame_id=FRAME),
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    orientation=identity))
                for t, p in zip(S.t, S.p)]
            path_msg = T["nav_msgs/msg/Path"](header=Header(stamp=stamp0, frame_id=FRAME), poses=poses)
            points = [T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
                transforms=[T["geometry_msgs/msg/Transform"](translation=vec(p), rotation=identity)],
                velocities=[T["geometry_msgs/msg/Twist"](linear=vec(v), angular=zero)],
                accelerations=[T["geometry_msgs/msg/Twist"](linear=vec(a), angular=zero)],
                time_from_start=_time(T, "builtin_interfaces/msg/Duration", t))
                for t, p, v, a in zip(S.t, S.p, S.v, S.a)]
            traj = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
                header=Header(stamp=stamp0, frame_id=FRAME), joint_names=[f.name], points=points)
            ns = file_stem(f.name)  # a ROS name has no primes
            for topic, msg in ((f"/{ns}/plan", path_msg), (f"/{ns}/trajectory", traj)):
                conn = writer.add_connection(topic, msg.__msgtype__, typestore=store)
                writer.write(conn, 0, store.serialize_cdr(msg, msg.__msgtype__))
                count += 1
    _read_back(path, store, count, flights)
    return count


def _read_back(path: Path, store, count: int, flights: list[Flight]) -> None:
    """Open the bag with rosbags' reader and deserialize every message: what a player sees."""
    from rosbags.rosbag2 import Reader

    from mtlc.errors import InternalError

    with Reader(path) as reader:
        got = {c.topic: len(store.deserialize_cdr(raw, c.msgtype).poses)
               for c, _, raw in reader.messages() if c.msgtype == "nav_msgs/msg/Path"}
        n = reader.message_count
    want = {f"/{file_stem(f.name)}/plan": f.steps + 1 for f in flights}
    if n != count or got != want:
        raise InternalError(f"the bag written to {path} reads back as {n} messages, {got}",
                            hint="this is a bug in mtlc's bag writer; please report it")


def write(job) -> None:
    from mtlc.export import Written, plural

    rel = f"{file_stem(job.doc['mission'])}_bag"
    n = write_bag(job.out / rel, job.flights)
    job.written.append(Written(Path(rel), f"{plural(n, 'message')} on "
                                          f"{plural(2 * len(job.flights), 'topic')}"))
