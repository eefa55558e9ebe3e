# Simulated gripper: start at a random offset, re-grasp with a small error.
name: sim
initial_offset: {x_mm: 5.0, z_mm: 5.0, theta_deg: 3.0}   # uniform half-ranges (the paper: +-5 mm)
fixed_offset: null                                        # or {x_mm: .., z_mm: .., theta_deg: ..}
regrasp_noise: {x_mm: 0.05, z_mm: 0.05, theta_deg: 0.2}   # Gaussian std per re-grasp
press_depth_mm: [0.45, 0.55]                              # uniform per grasp
width_mm: null                                            # nominal opening; null = the object's thickness_mm
width_std_mm: 0.05                                        # per-grasp variation of the opening
slip: null                                                # {probability: .., mean_mm: .., std_mm: .., theta_std_deg: ..}
