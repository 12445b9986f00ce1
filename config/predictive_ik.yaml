# predictive_ik configuration: the single source of every number (SI units).
# ROS 2 parameter layout; the ROS-free core reads the same file through predictive_ik.config.
predictive_ik:
  ros__parameters:
    robot:
      urdf: iiwa14_on_planar_arm.urdf      # file in predictive_ik/robot/urdf, or an absolute path
      joints: [planar_1, planar_2, iiwa_1, iiwa_2, iiwa_3, iiwa_4, iiwa_5, iiwa_6, iiwa_7]
      task_frame: tcp
      secondary_frame: elbow
      # Paper, Section IV: symmetric limits Q_max = -Q_min, Qd_max = -Qd_min, +-12 rad/s^2.
      q_max: [3.00, 3.00, 2.96, 2.09, 2.96, 2.09, 2.96, 2.09, 3.05]          # [rad]
      qd_max: [1.48, 1.48, 1.48, 1.48, 1.74, 1.30, 2.26, 2.35, 2.35]         # [rad/s]
      qdd_max: [12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0]        # [rad/s^2]
      # Jerk bound (not in the paper): r = 2 keeps the applied acceleration within qddd_max T of the
      # last tick's (4 rad/s^2 a tick), r = 3 bounds its input; docs/method.md (smooth moves)
      qddd_max: [4.0e3, 4.0e3, 4.0e3, 4.0e3, 4.0e3, 4.0e3, 4.0e3, 4.0e3, 4.0e3]  # [rad/s^3]
      # Home: the sim's start and the static-IK seed; TCP near X1's start, elbow up (iiwa_2 -1.0),
      # iiwa_4 1.0 rad away from the straight-arm singularity (docs/robot.md)
      q_home: [-0.3, 0.45, -0.3, -1.0, -0.1, 1.0, 0.0, -0.3, 0.0]              # [rad]
    ik:
      method: predictive          # predictive | local
      period: 0.001               # T [s]
      order: 2                    # r: 1 velocity, 2 acceleration, 3 jerk
      horizon: 0.1                # tau_p [s]
      instants: 5                 # p = c, placed by (16): 1, 7, 26, 57, 100 ms (motion_quality.md)
      formulation: weighted       # weighted (21): one QP a tick | hierarchical (20): 4 QPs a tick
      weights: [1.0e6, 1.0e3, 10.0]   # lambda_1..3 of (21)
      clik_gain: 200.0            # K = k I of (19) [1/s]
      clik_scaled: false          # true: K e_c inside X' and scaled by s as (19); false: unscaled
      task_dim: 3                 # m: 3 position, 6 pose
      secondary_task: elbow_height  # elbow_height | joint_range | minimum_norm | none
      viability_rho: 1.0          # |rho| = viability_rho * |Qdd| in (23)-(24)
      smoothing: 10.0             # weight of the move-determining level w4 in (21), = lambda_3 (motion_quality.md)
      preview: blended            # x'(sigma0 + s^a_i tau_i), a_i = max(0, 1 - tau_i / 15 ms): the
                                  # instants at 1 and 7 ms aim where the plan goes, the later ones
                                  # as (19) (docs/motion_quality.md, the preview's rate); 'nominal'
                                  # (19) and 'scaled' (sigma0 + s tau_i) are experiment switches
      stop_time: 0.3              # s ramps from its value to 0 in this time on a stop request [s]
      torque_limits: true         # every move within the URDF's effort limits, |M(q_i) u_i + h_i|
                                  # <= tau_max (not in the paper; r = 2 only; docs/method.md)
    solver:
      backend: daqp               # daqp | osqp (see README: OSQP misses the applied-move accuracy)
      eps_abs: 1.0e-5
      eps_rel: 1.0e-5
      max_iter: 4000
      time_limit: 0.0008          # soft limit per solve [s] (OSQP and DAQP), 0 = none
      polishing: false            # OSQP polish (it prints "Polishing not needed" on stdout)
      warm_starting: true
    sim:
      timestep: 0.001             # MuJoCo step [s]
      outer_bandwidth: 4.0        # P position loop [Hz]
      inner_bandwidth: 11.0       # PI velocity loop [Hz]
      tau_max: [800.0, 500.0, 320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]  # [N m]
      payload_mass: 0.0           # extra mass at the TCP, unknown to the controller [kg]
      inertia_error: 0.0          # relative error of the controller's M(q) [-]
      position_noise: 0.0         # std of measured q noise [rad]
      velocity_noise: 0.0         # std of measured qd noise [rad/s]
