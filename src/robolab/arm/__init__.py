"""robolab.arm: URDF robots under independent-joint, computed-torque and Cartesian control.

Sections 176.3-176.6 of the handbook chapter, as a pure simulation (pinocchio, never viser)::

    from robolab import Spec
    from robolab.arm import ComputedTorque, JointQuintic, load_robot, simulate

    robot = load_robot("panda")
    ref = JointQuintic(robot.home, robot.home + 0.3, duration=2.0)
    traj = simulate(robot, ComputedTorque(spec=Spec(0.05, 0.5)), ref, duration=3.0)
    traj.errors, traj.ee_position, traj.warnings, traj.failure

Configurations are ``theta``: one value per controlled joint in pinocchio order
(:class:`Robot` maps them to pinocchio's q and, by joint name, to the URDF for display).
"""

from .controllers import CONTROLLER_KINDS as CONTROLLER_KINDS
from .controllers import Cartesian as Cartesian
from .controllers import ComputedTorque as ComputedTorque
from .controllers import IndependentJoint as IndependentJoint
from .controllers import Law as Law
from .dynamics import Drive as Drive
from .dynamics import ModelError as ModelError
from .dynamics import drives_for as drives_for
from .dynamics import effective_inertia as effective_inertia
from .dynamics import inertia_range as inertia_range
from .dynamics import motor_for_joint as motor_for_joint
from .ik import IK_TOL as IK_TOL
from .ik import inverse_kinematics as inverse_kinematics
from .ik import task_rows as task_rows
from .kinematics import INVERSES as INVERSES
from .kinematics import TASK_AXES as TASK_AXES
from .kinematics import R_to_quat as R_to_quat
from .kinematics import ee_pose as ee_pose
from .kinematics import jacobian as jacobian
from .kinematics import jacobian_dot_v as jacobian_dot_v
from .kinematics import manipulability as manipulability
from .kinematics import orientation_error as orientation_error
from .kinematics import quat_to_R as quat_to_R
from .kinematics import rotation_log as rotation_log
from .kinematics import solve_task as solve_task
from .kinematics import task_indices as task_indices
from .robots import Robot as Robot
from .robots import RobotInfo as RobotInfo
from .robots import assets_dir as assets_dir
from .robots import catalogue as catalogue
from .robots import example_robot_data_dir as example_robot_data_dir
from .robots import load_robot as load_robot
from .simulate import SimState as SimState
from .simulate import Simulator as Simulator
from .simulate import Trajectory as Trajectory
from .simulate import ee_path as ee_path
from .simulate import simulate as simulate
from .trajectory import CartesianHold as CartesianHold
from .trajectory import CartesianLine as CartesianLine
from .trajectory import CartesianPath as CartesianPath
from .trajectory import CartesianReference as CartesianReference
from .trajectory import CartesianSamples as CartesianSamples
from .trajectory import JointHold as JointHold
from .trajectory import JointPath as JointPath
from .trajectory import JointQuintic as JointQuintic
from .trajectory import JointReference as JointReference
from .trajectory import JointSamples as JointSamples
from .trajectory import JointSine as JointSine
from .trajectory import JointStep as JointStep
from .trajectory import JointToCartesian as JointToCartesian
from .trajectory import Pose as Pose
from .trajectory import quintic_scaling as quintic_scaling
