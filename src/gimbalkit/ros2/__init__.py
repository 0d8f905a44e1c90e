"""ROS 2 without ROS: gimbalkit on a ROS 2 graph over Zenoh, in rmw_zenoh's wire format.

- :mod:`~gimbalkit.ros2.cdr`: CDR encoding of the fixed message types gimbalkit speaks;
- :mod:`~gimbalkit.ros2.graph`: key expressions, RIHS01 type hashes, liveliness tokens,
  the 33-byte attachment (rmw_zenoh_cpp Jazzy);
- :mod:`~gimbalkit.ros2.node`: a node on one Zenoh session (publishers, subscriptions);
- :mod:`~gimbalkit.ros2.topics`: the rig's topics (IMU, magnetometer, joints, TF);
- :mod:`~gimbalkit.ros2.source`: the ``ros2:`` sample source;
- :mod:`~gimbalkit.ros2.targets`: pointing targets and mode changes from the graph;
- :mod:`~gimbalkit.ros2.settings`: the ``[ros2]`` table of ``rig.toml``.

The Zenoh library (``pip install 'gimbalkit[ros2]'``) is imported only when a node opens;
everything else here (encoding, names, config) works without it.
"""
