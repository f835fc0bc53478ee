"""Writes small ROS 1 / ROS 2 bags with sensor_msgs/Imu messages for the reader tests."""
import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.rosbag2 import Writer as W2
from rosbags.rosbag1 import Writer as W1


def imu_msgs(ts, w, rate, ros1, times=None, acc=None):
    T = ts.types
    Imu = T["sensor_msgs/msg/Imu"]
    Header = T["std_msgs/msg/Header"]
    Time = T["builtin_interfaces/msg/Time"]
    Q = T["geometry_msgs/msg/Quaternion"]
    V = T["geometry_msgs/msg/Vector3"]
    for i, (x, y, z) in enumerate(w):
        t = i / rate if times is None else float(times[i])
        sec = int(t)
        ns = int(round((t - sec) * 1e9))
        stamp = Time(sec=sec, nanosec=ns)
        a = (0.0, 0.0, 9.8) if acc is None else tuple(float(v) for v in acc[i])
        h = Header(seq=i, stamp=stamp, frame_id="imu") if ros1 else Header(stamp=stamp, frame_id="imu")
        yield int(round(t * 1e9)) + 1, Imu(header=h, orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
                  angular_velocity=V(x=float(x), y=float(y), z=float(z)), angular_velocity_covariance=np.zeros(9),
                  linear_acceleration=V(x=a[0], y=a[1], z=a[2]), linear_acceleration_covariance=np.zeros(9))


def write_bag(path, w, rate, ros1, times=None, acc=None, topic="/imu"):
    """`w` (n, 3) angular rates in rad/s; `times` (n,) stamps in s (default i / rate); `acc`
    (n, 3) accelerations in m/s^2 (default a constant 9.8 on z)."""
    if ros1:
        ts = get_typestore(Stores.ROS1_NOETIC)
        with W1(path) as wr:
            c = wr.add_connection(topic, "sensor_msgs/msg/Imu", typestore=ts)
            for stamp, m in imu_msgs(ts, w, rate, True, times, acc):
                wr.write(c, stamp, ts.serialize_ros1(m, "sensor_msgs/msg/Imu"))
    else:
        ts = get_typestore(Stores.ROS2_HUMBLE)
        with W2(path, version=8) as wr:
            c = wr.add_connection(topic, "sensor_msgs/msg/Imu", typestore=ts)
            for stamp, m in imu_msgs(ts, w, rate, False, times, acc):
                wr.write(c, stamp, ts.serialize_cdr(m, "sensor_msgs/msg/Imu"))
