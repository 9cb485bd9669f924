# The UR arm's controller, as the robot node reaches it. The node sends URScript to the script
# port and reads the arm's state over RTDE; every command is checked against the safety
# envelope once more before it is sent. Paths are relative to this file.
host: 192.168.1.10            # the controller's address
script_port: 30002            # secondary interface (30003: real-time)
rtde_port: 30004
frequency: 125                # RTDE output rate, Hz (CB3 at most 125, e-Series 500)
timeout_ms: 500               # connect timeout; silence longer than this is a lost connection
joint_acceleration: 1.0       # rad/s^2, movej
linear_acceleration: 0.5      # m/s^2, movel
stop_deceleration: 2.0        # rad/s^2, stopj on halt or dataflow stop
safety: safety.yaml
