# Robust rigid fit over K >= 2 pairs (2-point hypotheses, inliers, refit).
name: ransac
inlier_mm: 0.4
min_inliers: 2
weighted: true
max_rotation_deg: 10   # prior: a grasp turns the object by at most this; wider hypotheses are discarded (null = none)
