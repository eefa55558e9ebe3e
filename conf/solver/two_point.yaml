# The paper's two-keypoint estimate (K = 2).
name: two_point
