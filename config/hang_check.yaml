# The hang check (operators/hang-check, the hang-check node): once the garment is released and
# the arm has gone home, the camera looks for cloth in a volume around and below the peg's rod.
# A garment that slid off lies on the table or the floor, below the volume.
peg: peg.yaml                # the rod and the post (the simulated cell builds them from it)
safety: safety.yaml          # the table's height: the peg's heights are above it
bar_clearance: 0.01          # points this close to a bar's surface are the bar (noise, calibration)
across: [0.02, 0.15]         # metres across the rod, horizontally, + away from the robot: the far
                             # side, where a garment released beyond the rod hangs and the arm never is
below: 0.30                  # metres below the rod's axis (stops 0.10 above the table)
above: 0.08                  # metres above it: cloth draped over the rod
beyond_ends: 0.05            # metres past the rod's ends along it
min_points: 100              # cloth points a frame needs to say "hanging": hanging garments showed
                             # 141 to ~2 000, fallen ones 0 (results/checks/README.md)
