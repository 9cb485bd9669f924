"""Training and export of garmentflow's region segmenter (paper Sec. III-A)."""
