"""Trajectories out to other tools: ROS 2 messages, YAML and rosbag2.

The public home of :mod:`ptpopt.outputs.ros`::

    from ptpopt.export import joint_trajectory, write_ros_yaml, write_rosbag

    msg = joint_trajectory(robot, result, dt=0.01)          # trajectory_msgs/msg/JointTrajectory
    write_ros_yaml("move.yaml", robot, result, dt=0.01)     # for ros2 topic pub
    write_ros_yaml("goal.yaml", robot, result, dt=0.01, goal=True)  # FollowJointTrajectory goal
    write_rosbag("move_bag", robot, result, dt=0.01)        # rosbag2, MCAP, /joint_trajectory

Writing needs ``pip install "ptpopt[ros]"`` (PyYAML, rosbags; no ROS install).
"""

from .outputs.ros import (
    GOAL_TYPE,
    ROS_LAWS,
    ROS_TOPIC,
    TRAJECTORY_TYPE,
    follow_joint_trajectory_goal,
    joint_trajectory,
    ros_message,
    time_from_start,
    write_ros_yaml,
    write_rosbag,
)

__all__ = [
    "GOAL_TYPE",
    "ROS_LAWS",
    "ROS_TOPIC",
    "TRAJECTORY_TYPE",
    "follow_joint_trajectory_goal",
    "joint_trajectory",
    "ros_message",
    "time_from_start",
    "write_ros_yaml",
    "write_rosbag",
]
