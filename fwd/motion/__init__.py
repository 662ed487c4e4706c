"""Full-body motion: skeleton, BVH, canonical clips, path editing (section 4.3)."""
