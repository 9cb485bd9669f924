# The hang check (operators/hang-check, the hang-check node): once the garment is released and
# the arm has gone home, the camera looks for cloth in a volume around and below the peg's rod.
# A garment that slid off lies on the table or the floor, below the volume.
peg: peg.yaml                # the rod and the post (the simulated cell builds them from it)
safety: safety.yaml          # the table's height: the peg's heights are above it
bar_clearance: 0.01          # points this close to a bar's surface are the bar (noise, calibration)
across: [-0.15, 0.15]        # metres across the rod, horizontally (+ away from the robot): both sides
                             # (a P1 hung mostly on the robot's side, 90 points on the far side alone);
                             # the arm at home is outside it (0 points in every frame before the grasp)
below: 0.30                  # metres below the rod's axis (stops 0.10 above the table)
above: 0.08                  # metres above it: cloth draped over the rod
beyond_ends: 0.05            # metres past the rod's ends along it
min_points: 100              # cloth points a frame needs to say "hanging": at Table III's verdicts
                             # (results/table3-hsv.jsonl) the 99 garments on the peg showed 2 905 to
                             # 10 844, 79 of the 121 off it 0 (141 was the fewest seen hanging on the
                             # far side alone, results/checks/README.md)
on_table:                    # cloth lying on the table around the rod's footprint: a garment caught on the
                             # rod by a corner, most of it on the table, is not hanging
  clearance: 0.015           # metres above the table top that are still the table (depth noise)
  height: 0.05               # cloth up to this high above the top lies on it
  reach: 0.40                # metres from the rod's footprint, horizontally (a garment's length and more)
  max_share: 0.5             # more than half the cloth seen lies on the table: not hanging. At Table
                             # III's verdicts the hung garments showed 3-28 %; three "caught" with 100-350
                             # points around the rod showed 86-97 % (results/checks/README.md)
