# The stepper gripper's controller on a serial line (protocol: crates/drivers/src/gripper.rs).
device: /dev/ttyACM0
baud: 115200
timeout_ms: 200               # longest wait for a reply line
