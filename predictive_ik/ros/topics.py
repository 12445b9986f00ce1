"""Topic names of the package (relative, so that namespaces and remapping apply)."""

JOINT_STATES = 'joint_states'                   #: sensor_msgs/JointState, measured, 1 kHz
JOINT_COMMAND = 'predictive_ik/joint_command'   #: trajectory_msgs/JointTrajectoryPoint, 1 kHz
SCALING = 'predictive_ik/scaling'               #: std_msgs/Float64, task scaling s
STATUS = 'predictive_ik/status'                 #: IK node status (defined by the IK node)
PATH = 'predictive_ik/path'                     #: nav_msgs/Path, subscribed RELIABLE + VOLATILE
TCP_POSE = 'mujoco_sim/tcp_pose'                #: geometry_msgs/PoseStamped, simulated TCP
CLOCK = '/clock'                                #: rosgraph_msgs/Clock (absolute by convention)

#: What ``record`` subscribes by default (fully qualified, root namespace).
RECORD_DEFAULT = tuple('/' + t for t in (JOINT_STATES, JOINT_COMMAND, SCALING, STATUS, PATH,
                                         TCP_POSE))
