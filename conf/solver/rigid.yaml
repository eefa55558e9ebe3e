# Least-squares 2-D rigid fit, K >= 2, never a reflection.
name: rigid
weighted: false
