# The peg garments are hung on (robot base frame, metres, z up): a square post standing on the
# table and a square rod along +x from its top. The simulated cell builds it (config/sim.yaml)
# and the hang check (config/hang_check.yaml) looks for cloth around it.
post: [-0.30, 0.32]          # the post's foot, [x, y]
height: 0.40                 # the rod's axis above the table top (safety.yaml's table_z)
rod_length: 0.50             # ends at x 0.20, clear of the garments the cr scenes drop (x ~0.55)
radius: 0.035                # half the bars' width: a 4 cm rod let draped shirts slide off
friction: 1.5                # the simulated contact's; a real rod's is what it is
